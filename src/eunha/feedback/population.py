r"""The simple stellar population behind SN II feedback (paper sections 5.2-5.3; Okamoto et al. 2008).

A star particle is a simple stellar population (SSP): one age, one initial metallicity Z (metal mass fraction),
stars drawn from an initial mass function (IMF).  Everything here is **per unit initial stellar mass**
(Msun^-1 for numbers, Msun/Msun for masses, erg/Msun for energies); multiply by the particle's initial mass
in Msun.  Ages are in Myr.  All functions are numpy-vectorised over arrays of ages and metallicities (they
broadcast against each other); none loops over particles in Python.

Pieces
------
* :class:`KroupaIMF`: Kroupa (2001), :math:`\phi(m) \propto m^{-1.3}` below 0.5 Msun and :math:`m^{-2.3}` above,
  continuous, normalised to :math:`\int m\,\phi\,dm = 1` Msun over [m_min, m_max].
* :class:`Lifetimes`: main-sequence lifetimes t(M, Z) from ``lifetimes/tms_hpt2000_raiteri1996.csv``
  (Hurley, Pols & Tout 2000, or Raiteri, Villata & Navarro 1996), and the turn-off mass, its inverse.
* :class:`Yields`: Woosley & Weaver (1995) total SN II ejecta from ``yields/ww95_elements.csv``.
* :class:`SNIIPopulation`: number, energy, ejected mass and ejected metal mass of the SN II still to come
  from a population of a given age and metallicity.

The SN II of a population are the stars with :math:`m_{lo} \le m \le m_{hi}` (8-100 Msun by default); a star of
mass m explodes at the end of its lifetime :math:`t(m, Z)` (no delay), so at age :math:`t` the stars above the
turn-off mass :math:`m_t(t, Z)`, :math:`t(m_t, Z) = t`, have exploded and those in
:math:`[m_{lo}, \min(m_{hi}, m_t)]` are still to come.

Data files are found with :func:`eunha.data_files.find_data_file` (names :data:`YIELDS_FILE`,
:data:`LIFETIMES_FILE`, subdirectories :data:`YIELDS_SUBDIR`, :data:`LIFETIMES_SUBDIR`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = [
    "LIFETIMES_FILE",
    "LIFETIMES_SUBDIR",
    "YIELDS_FILE",
    "YIELDS_SUBDIR",
    "KroupaIMF",
    "Lifetimes",
    "SNIIPopulation",
    "Yields",
]

#: default data files and their subdirectories in a data tree (:func:`eunha.data_files.find_data_file`)
YIELDS_FILE, YIELDS_SUBDIR = "ww95_elements.csv", "yields"
LIFETIMES_FILE, LIFETIMES_SUBDIR = "tms_hpt2000_raiteri1996.csv", "lifetimes"

#: Kroupa (2001) segments: break mass [Msun] and the slopes alpha of dN/dm ~ m^-alpha below and above it
KROUPA_BREAK, KROUPA_ALPHA_LOW, KROUPA_ALPHA_HIGH = 0.5, 1.3, 2.3


# ------------------------------------------------------------------------------------------------ IMF


def _power_integral(lo, hi, p):
    r""":math:`\int_{lo}^{hi} m^{p-1} dm = (hi^p - lo^p)/p` (p != 0), elementwise."""
    return (np.power(hi, p) - np.power(lo, p)) / p


class KroupaIMF:
    r"""Kroupa (2001) IMF, per unit stellar mass formed.

    .. math::

        \phi(m) = \frac{dN}{dm} = A \begin{cases} m^{-1.3} & m < 0.5 \\ 0.5\, m^{-2.3} & m \ge 0.5 \end{cases}
        \qquad m_{min} \le m \le m_{max},

    continuous at 0.5 Msun (the factor 0.5 = 0.5^{-1.3}/0.5^{-2.3}) and zero outside [m_min, m_max]; A is set by
    :math:`\int_{m_{min}}^{m_{max}} m\,\phi(m)\,dm = 1` Msun, so :math:`\phi` is in stars Msun^-1 per Msun
    formed.  :meth:`number` and :meth:`mass` are the analytic integrals of the two power laws.

    Parameters
    ----------
    m_min, m_max : mass limits [Msun], 0 < m_min < m_max (either may lie on either side of the break).
    """

    def __init__(self, m_min: float = 0.1, m_max: float = 100.0):
        m_min, m_max = float(m_min), float(m_max)
        if not (np.isfinite(m_min) and m_min > 0):
            raise ValueError(f"KroupaIMF: m_min = {m_min} Msun must be finite and > 0")
        if not (np.isfinite(m_max) and m_max > m_min):
            raise ValueError(f"KroupaIMF: m_max = {m_max} Msun must be finite and > m_min = {m_min} Msun")
        self.m_min, self.m_max = m_min, m_max
        # segments (lo, hi, coefficient before A, alpha) clipped to [m_min, m_max]
        segs = []
        for lo, hi, c, alpha in ((0.0, KROUPA_BREAK, 1.0, KROUPA_ALPHA_LOW),
                                 (KROUPA_BREAK, np.inf, KROUPA_BREAK ** (KROUPA_ALPHA_HIGH - KROUPA_ALPHA_LOW),
                                  KROUPA_ALPHA_HIGH)):
            lo, hi = max(lo, m_min), min(hi, m_max)
            if hi > lo:
                segs.append((lo, hi, c, alpha))
        self._segments = segs
        self._norm = 1.0
        self._norm = 1.0 / float(self.mass(m_min, m_max))

    def __repr__(self) -> str:
        return f"KroupaIMF(m_min={self.m_min}, m_max={self.m_max})"

    def _integral(self, m_lo, m_hi, moment: int):
        r""":math:`\int m^{moment} \phi\,dm` over [m_lo, m_hi] clipped to [m_min, m_max]; 0 where m_hi <= m_lo."""
        lo = np.clip(np.asarray(m_lo, dtype=np.float64), self.m_min, self.m_max)
        hi = np.clip(np.asarray(m_hi, dtype=np.float64), self.m_min, self.m_max)
        hi = np.maximum(hi, lo)
        out = np.zeros(np.broadcast(lo, hi).shape)
        for s_lo, s_hi, c, alpha in self._segments:
            a, b = np.clip(lo, s_lo, s_hi), np.clip(hi, s_lo, s_hi)
            out = out + c * _power_integral(a, b, moment + 1.0 - alpha)
        out = self._norm * out
        return out if out.ndim else float(out)

    def number(self, m_lo, m_hi):
        r"""Stars per Msun formed with :math:`m_{lo} \le m \le m_{hi}`: :math:`\int_{m_{lo}}^{m_{hi}} \phi\,dm`
        [Msun^-1].  The limits are clipped to [m_min, m_max]; an empty interval (m_hi <= m_lo) gives 0.
        Vectorised: the limits broadcast."""
        return self._integral(m_lo, m_hi, 0)

    def mass(self, m_lo, m_hi):
        r"""Mass per Msun formed in stars with :math:`m_{lo} \le m \le m_{hi}`:
        :math:`\int_{m_{lo}}^{m_{hi}} m\,\phi\,dm` [Msun/Msun]; clipped and vectorised as :meth:`number`."""
        return self._integral(m_lo, m_hi, 1)

    def phi(self, m):
        r""":math:`\phi(m) = dN/dm` [Msun^-2: stars per Msun of star mass per Msun formed]; 0 outside
        [m_min, m_max]."""
        m = np.asarray(m, dtype=np.float64)
        out = np.zeros(m.shape)
        for s_lo, s_hi, c, alpha in self._segments:
            upper = (m < s_hi) if s_hi < self.m_max else (m <= s_hi)
            sel = (m >= s_lo) & upper
            out = np.where(sel, c * np.power(np.where(sel, m, 1.0), -alpha), out)
        out = self._norm * out
        return out if out.ndim else float(out)


# ------------------------------------------------------------------------------------------ CSV reading


def _read_table(path, columns, kind: str):
    """Read the comma-separated table ``path`` ('#' comment lines and blank lines skipped; the first other line
    is the header).  Returns ``({column: float array}, line numbers)`` for the named ``columns``; every cell of
    those columns must be a finite number.  Errors are ValueErrors naming the file, the 1-based line number and
    the column; a missing file is a FileNotFoundError."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise FileNotFoundError(f"{kind} file {path} not found") from None
    header, header_line, rows, lines = None, 0, [], []
    for n, raw in enumerate(text.splitlines(), start=1):
        s = raw.strip()
        if not s or s.startswith("#"):
            continue
        fields = [f.strip() for f in s.split(",")]
        if header is None:
            header, header_line = fields, n
            continue
        if len(fields) != len(header):
            raise ValueError(f"{kind} file {path}, row {n}: {len(fields)} cells, the header (row {header_line}) "
                             f"has {len(header)}")
        rows.append(fields)
        lines.append(n)
    if header is None:
        raise ValueError(f"{kind} file {path}: no header row (only comments or empty)")
    for c in columns:
        if c not in header:
            raise ValueError(f"{kind} file {path}, row {header_line} (header): no column {c!r} "
                             f"(columns: {', '.join(header)})")
    if not rows:
        raise ValueError(f"{kind} file {path}: no data rows after the header (row {header_line})")
    out = {}
    for c in columns:
        j = header.index(c)
        vals = np.empty(len(rows))
        for i, (fields, n) in enumerate(zip(rows, lines)):
            try:
                v = float(fields[j])
            except ValueError:
                raise ValueError(f"{kind} file {path}, row {n}, column {c!r}: {fields[j]!r} is not a number") \
                    from None
            if not np.isfinite(v):
                raise ValueError(f"{kind} file {path}, row {n}, column {c!r}: {fields[j]!r} is not finite")
            vals[i] = v
        out[c] = vals
    return out, np.asarray(lines)


def _grid(path, kind, a_name, a, b_name, b, lines):
    """Check that the rows form a full rectangular a x b grid with each pair once; returns (a values, b values,
    index array (i_a, i_b) per row)."""
    ua, ub = np.unique(a), np.unique(b)
    ia, ib = np.searchsorted(ua, a), np.searchsorted(ub, b)
    seen = np.full((ua.size, ub.size), -1)
    for k, (i, j) in enumerate(zip(ia, ib)):
        if seen[i, j] >= 0:
            raise ValueError(f"{kind} file {path}, row {lines[k]}, columns {a_name!r}/{b_name!r}: "
                             f"({a[k]:g}, {b[k]:g}) repeats row {lines[seen[i, j]]}")
        seen[i, j] = k
    if (seen < 0).any():
        i, j = np.argwhere(seen < 0)[0]
        raise ValueError(f"{kind} file {path}, columns {a_name!r}/{b_name!r}: not a rectangular grid of "
                         f"{ua.size} x {ub.size} values ({len(a)} rows); no row for ({ua[i]:g}, {ub[j]:g})")
    return ua, ub, ia, ib


def _bracket(x, nodes):
    """Index i and weight w of x in the sorted nodes (x clipped to the nodes): x = (1-w) nodes[i] + w nodes[i+1]."""
    x = np.clip(x, nodes[0], nodes[-1])
    i = np.clip(np.searchsorted(nodes, x, side="right") - 1, 0, nodes.size - 2)
    w = (x - nodes[i]) / (nodes[i + 1] - nodes[i])
    return i, w


# ------------------------------------------------------------------------------------------ lifetimes


@dataclass(frozen=True, eq=False)
class Lifetimes:
    r"""Main-sequence lifetimes t(M, Z) [Myr] on a tabulated (M, Z) grid.

    Interpolation: :math:`\log_{10} t` is bilinear in :math:`(\log_{10} M, \log_{10} Z)` on the table's grid.
    Metallicity: Z outside the table's range (1e-4 ... 0.03 for the HPT00/RVN96 file) is **clamped** to it (Z <= 0
    too).  Mass: a mass outside the table's range (0.8 ... 100 Msun) is a ValueError (no extrapolation).
    The lifetime must decrease strictly with mass at every tabulated Z (checked on loading), so it does for
    every Z in between and :meth:`turnoff_mass` is well defined.

    Attributes
    ----------
    masses, metallicities : the grid [Msun], [mass fraction], increasing.
    log_t : log10 of the lifetime [Myr], shape (n_M, n_Z).
    path, column : where it came from.
    """

    masses: np.ndarray
    metallicities: np.ndarray
    log_t: np.ndarray
    path: str = ""
    column: str = ""

    @classmethod
    def load(cls, path, column: str = "t_MS_HPT00_Myr") -> Lifetimes:
        """Read ``tms_hpt2000_raiteri1996.csv`` (columns ``M_Msun``, ``Z`` and the lifetime ``column`` [Myr]:
        ``t_MS_HPT00_Myr``, the default, HPT00 main sequence; ``t_RVN96_Myr``, RVN96 total; or any other lifetime
        column of the file).  Malformed files (missing column, non-numeric or non-finite cell, non-rectangular
        M x Z grid, non-positive lifetime, lifetime not decreasing with mass, M or Z <= 0) raise ValueError
        naming the file, the row (1-based line number) and the column."""
        kind = "lifetime"
        cols, lines = _read_table(path, ("M_Msun", "Z", column), kind)
        m, z, t = cols["M_Msun"], cols["Z"], cols[column]
        for name, v in (("M_Msun", m), ("Z", z), (column, t)):
            bad = np.flatnonzero(v <= 0)
            if bad.size:
                k = bad[0]
                raise ValueError(f"{kind} file {path}, row {lines[k]}, column {name!r}: {v[k]:g} is not > 0")
        um, uz, im, iz = _grid(path, kind, "M_Msun", m, "Z", z, lines)
        if um.size < 2 or uz.size < 2:
            raise ValueError(f"{kind} file {path}, columns 'M_Msun'/'Z': the grid needs at least 2 masses and 2 "
                             f"metallicities, has {um.size} x {uz.size}")
        log_t = np.empty((um.size, uz.size))
        log_t[im, iz] = np.log10(t)
        row = np.empty((um.size, uz.size), dtype=int)
        row[im, iz] = lines
        bad = np.argwhere(np.diff(log_t, axis=0) >= 0)
        if bad.size:
            i, j = bad[0]
            raise ValueError(f"{kind} file {path}, row {row[i + 1, j]}, column {column!r}: the lifetime of "
                             f"{um[i + 1]:g} Msun at Z = {uz[j]:g} is not shorter than that of {um[i]:g} Msun "
                             f"(row {row[i, j]})")
        return cls(um, uz, log_t, str(path), column)

    @property
    def mass_range(self) -> tuple[float, float]:
        """(smallest, largest) tabulated mass [Msun]."""
        return float(self.masses[0]), float(self.masses[-1])

    @property
    def metallicity_range(self) -> tuple[float, float]:
        """(smallest, largest) tabulated Z; Z outside is clamped to it."""
        return float(self.metallicities[0]), float(self.metallicities[-1])

    def _z_weights(self, Z):
        """Clamped Z -> (index, weight) in log10 Z."""
        lz = np.log10(np.clip(np.asarray(Z, dtype=np.float64), self.metallicities[0], self.metallicities[-1]))
        return _bracket(lz, np.log10(self.metallicities))

    def lifetime_Myr(self, m, Z):
        r"""Lifetime [Myr] of a star of mass ``m`` [Msun] and metallicity ``Z`` (arrays, broadcast):
        :math:`10^{\,\rm bilinear(\log_{10} M, \log_{10} Z)}`, Z clamped to the table.  ValueError for a mass
        outside the table."""
        m, Z = np.broadcast_arrays(np.asarray(m, dtype=np.float64), np.asarray(Z, dtype=np.float64))
        lo, hi = self.mass_range
        if m.size and not (np.all(m >= lo) and np.all(m <= hi)):
            raise ValueError(f"stellar mass {m[(m < lo) | (m > hi) | np.isnan(m)].flat[0]:g} Msun outside the "
                             f"lifetime table's range [{lo:g}, {hi:g}] Msun ({self.path})")
        i, u = _bracket(np.log10(m), np.log10(self.masses))
        j, w = self._z_weights(Z)
        g = self.log_t
        lt = ((1 - u) * ((1 - w) * g[i, j] + w * g[i, j + 1])
              + u * ((1 - w) * g[i + 1, j] + w * g[i + 1, j + 1]))
        out = np.power(10.0, lt)
        return out if out.ndim else float(out)

    def turnoff_mass(self, t_Myr, Z):
        r"""Turn-off mass [Msun]: the mass whose lifetime at metallicity ``Z`` is ``t_Myr`` (arrays, broadcast),
        the exact inverse of :meth:`lifetime_Myr`.

        Method: at fixed Z, :math:`\log_{10} t` is piecewise linear in :math:`\log_{10} M` with the table's
        mass nodes as breaks, :math:`h_i = (1-w)\,g_{i,j} + w\,g_{i,j+1}` at node i, strictly decreasing.  The
        segment with :math:`h_{i+1} < \log_{10} t \le h_i` is found by counting nodes (vectorised, one
        (n, n_M) array) and the linear piece is inverted exactly, so
        ``turnoff_mass(lifetime_Myr(m, Z), Z) == m`` to round-off, also between Z nodes.

        Outside the table: an age shorter than the lifetime of the most massive tabulated star (nothing has
        left the main sequence yet; also t <= 0) gives ``+inf``; an age longer than the lifetime of the least
        massive tabulated star gives that star's mass (the table's minimum, a bound: the true turn-off is
        lower).  Z is clamped to the table.
        """
        t, Z = np.broadcast_arrays(np.asarray(t_Myr, dtype=np.float64), np.asarray(Z, dtype=np.float64))
        shape = t.shape
        t, Z = t.ravel(), Z.ravel()
        j, w = self._z_weights(Z)
        h = (1 - w)[:, None] * self.log_t[:, j].T + w[:, None] * self.log_t[:, j + 1].T   # (n, n_M), decreasing
        with np.errstate(divide="ignore", invalid="ignore"):
            y = np.log10(t)
        nm = self.masses.size
        k = np.count_nonzero(h >= y[:, None], axis=1)          # nodes with lifetime >= t: segment k-1 .. k
        i = np.clip(k - 1, 0, nm - 2)
        rows = np.arange(t.size)
        h0, h1 = h[rows, i], h[rows, i + 1]
        lm = np.log10(self.masses)
        x = lm[i] + (y - h0) / (h1 - h0) * (lm[i + 1] - lm[i])
        out = np.power(10.0, x)
        out = np.where(k <= 0, self.masses[0], out)             # older than the longest lifetime
        out = np.where((k >= nm) & (y < h[:, -1]), np.inf, out)  # younger than the shortest lifetime
        out = np.where(y == h[:, -1], self.masses[-1], out)
        out = np.where(t <= 0, np.inf, out)
        out = np.where(np.isnan(t), np.nan, out).reshape(shape)
        return out if out.ndim else float(out)


# --------------------------------------------------------------------------------------------- yields


@dataclass(frozen=True, eq=False)
class Yields:
    r"""SN II total ejecta (Woosley & Weaver 1995, ``ww95_elements.csv``): per progenitor mass M and initial
    metallicity Z the total ejected mass ``M_ej_total`` and the ejected metal mass ``Metals`` [Msun].  These are
    TOTAL ejecta (the metals the star was born with are included), not net yields (yields/README.md).

    Interpolation: the ejected fractions :math:`f_{ej}(M) = M_{ej}/M` and :math:`f_Z(M) = M_Z/M`, with M the
    nominal WW95 mass (``M_nominal``, 11 ... 40 Msun), are linear in M between the WW95 masses and held at the
    end values outside them (8-11 Msun use the 11 Msun fractions, 40-100 Msun the 40 Msun ones); they are
    linear in Z between the tabulated metallicities (0, 1.9e-6, 1.9e-4, 1.9e-3, 0.019) and clamped outside
    [0, 0.019].  The ejected masses are :math:`f\,M`.

    Attributes
    ----------
    masses, metallicities : the grid (M_nominal [Msun], Z), increasing.
    f_ej, f_Z : ejected mass and metal fractions, shape (n_Z, n_M).
    path : where it came from.
    """

    masses: np.ndarray
    metallicities: np.ndarray
    f_ej: np.ndarray
    f_Z: np.ndarray
    path: str = ""

    @classmethod
    def load(cls, path) -> Yields:
        """Read ``ww95_elements.csv`` (columns ``Z``, ``M_nominal``, ``M_ej_total``, ``Metals``).  Malformed files
        (missing column, non-numeric or non-finite cell, non-rectangular Z x M grid, M_nominal <= 0,
        M_ej_total <= 0, Metals < 0 or above M_ej_total, Z < 0) raise ValueError naming the file, the row
        (1-based line number) and the column."""
        kind = "yield"
        cols, lines = _read_table(path, ("Z", "M_nominal", "M_ej_total", "Metals"), kind)
        z, m, ej, mz = cols["Z"], cols["M_nominal"], cols["M_ej_total"], cols["Metals"]
        for name, bad, what in (("Z", z < 0, "is negative"), ("M_nominal", m <= 0, "is not > 0"),
                                ("M_ej_total", ej <= 0, "is not > 0"), ("Metals", mz < 0, "is negative"),
                                ("Metals", mz > ej, "exceeds M_ej_total")):
            k = np.flatnonzero(bad)
            if k.size:
                k = k[0]
                raise ValueError(f"{kind} file {path}, row {lines[k]}, column {name!r}: {cols[name][k]:g} {what}")
        uz, um, iz, im = _grid(path, kind, "Z", z, "M_nominal", m, lines)
        f_ej = np.empty((uz.size, um.size))
        f_z = np.empty((uz.size, um.size))
        f_ej[iz, im] = ej / m
        f_z[iz, im] = mz / m
        return cls(um, uz, f_ej, f_z, str(path))

    @property
    def metallicity_range(self) -> tuple[float, float]:
        """(smallest, largest) tabulated Z; Z outside is clamped to it."""
        return float(self.metallicities[0]), float(self.metallicities[-1])

    def node_fractions(self, m):
        """(f_ej, f_Z) at masses ``m`` [Msun] for every tabulated metallicity: two arrays of shape
        (n_Z,) + m.shape (linear in M, constant outside the WW95 masses)."""
        m = np.asarray(m, dtype=np.float64)
        fe = np.stack([np.interp(m, self.masses, row) for row in self.f_ej])
        fz = np.stack([np.interp(m, self.masses, row) for row in self.f_Z])
        return fe, fz

    def fractions(self, m, Z):
        r"""Ejected mass fraction :math:`f_{ej}` and ejected metal fraction :math:`f_Z` [Msun/Msun of
        progenitor] at progenitor mass ``m`` [Msun] and metallicity ``Z`` (arrays, broadcast)."""
        m, Z = np.broadcast_arrays(np.asarray(m, dtype=np.float64), np.asarray(Z, dtype=np.float64))
        shape = m.shape
        m, Z = m.ravel(), Z.ravel()
        fe, fz = self.node_fractions(m)
        j, w = _bracket(Z, self.metallicities)
        rows = np.arange(m.size)
        out_e = (1 - w) * fe[j, rows] + w * fe[j + 1, rows]
        out_z = (1 - w) * fz[j, rows] + w * fz[j + 1, rows]
        return out_e.reshape(shape), out_z.reshape(shape)

    def ejected_mass(self, m, Z):
        """Total mass ejected by one SN II of progenitor mass ``m`` [Msun] at metallicity ``Z``: f_ej m [Msun]."""
        return self.fractions(m, Z)[0] * np.asarray(m, dtype=np.float64)

    def metal_mass(self, m, Z):
        """Metal mass ejected by one SN II of progenitor mass ``m`` [Msun] at metallicity ``Z``: f_Z m [Msun]."""
        return self.fractions(m, Z)[1] * np.asarray(m, dtype=np.float64)


# ------------------------------------------------------------------------------------------ population

#: Gauss-Legendre points and weights on [0, 1] for the per-cell integrals of the ejecta table
_GL_X, _GL_W = np.polynomial.legendre.leggauss(4)
_GL_X, _GL_W = 0.5 * (_GL_X + 1.0), 0.5 * _GL_W


class SNIIPopulation:
    r"""SN II of a simple stellar population, per unit initial stellar mass.

    Progenitors: :math:`m_{lo} \le m \le m_{hi}` [Msun] (8-100 by default), each exploding with
    ``energy_per_sn_erg`` at the end of its lifetime.  With the turn-off mass :math:`m_t(t, Z)`
    (:meth:`Lifetimes.turnoff_mass`) and :math:`m_u = \min(m_{hi}, m_t)`, what is still to come at age t is

    .. math::

        N_{rem}(t, Z) = \int_{m_{lo}}^{m_u} \phi\,dm, \qquad
        E_{rem} = N_{rem}\,E_{SN}, \qquad
        M_{ej,rem} = \int_{m_{lo}}^{m_u} f_{ej}(m, Z)\, m\,\phi\,dm, \qquad
        M_{Z,rem} = \int_{m_{lo}}^{m_u} f_Z(m, Z)\, m\,\phi\,dm

    (0 once :math:`m_t < m_{lo}`), in Msun^-1, erg Msun^-1 and Msun/Msun.  The first SN explodes at
    :math:`t(m_{hi}, Z)`, the last at :math:`t(m_{lo}, Z)`.  The lifetime table's Z is clamped to its range and
    the yields' Z to theirs, independently.

    Numbers are the IMF's analytic integrals.  Ejecta: per yield metallicity node k, the cumulative integral
    :math:`C_k(m) = \int_{m_{lo}}^{m} f_k\,m'\phi\,dm'` is tabulated on ``n_grid`` log-spaced masses in
    [m_lo, m_hi] merged with the WW95 masses and the IMF break inside it (so the integrand is smooth in every
    cell), each cell integrated with 4-point Gauss-Legendre; between the nodes C is the cubic Hermite
    interpolant with the exact derivative :math:`C' = f_k m \phi`.  The result is linear in Z between the
    nodes (as f is).

    Raises
    ------
    ValueError
        if not m_min <= m_lo < m_hi <= m_max of the IMF, if [m_lo, m_hi] is not inside the lifetime table's
        mass range, or if energy_per_sn_erg < 0 (messages start "SN II mass limits ..." for the limits).
    """

    def __init__(self, imf: KroupaIMF, lifetimes: Lifetimes, yields: Yields, m_lo: float = 8.0,
                 m_hi: float = 100.0, energy_per_sn_erg: float = 1e51, n_grid: int = 2000):
        m_lo, m_hi = float(m_lo), float(m_hi)
        lims = f"SN II mass limits [m_lo, m_hi] = [{m_lo:g}, {m_hi:g}] Msun"
        if not (np.isfinite(m_lo) and np.isfinite(m_hi) and m_lo < m_hi):
            raise ValueError(f"{lims}: need m_lo < m_hi")
        if m_lo < imf.m_min or m_hi > imf.m_max:
            culprit = f"m_lo < m_min = {imf.m_min:g}" if m_lo < imf.m_min else f"m_hi > m_max = {imf.m_max:g}"
            raise ValueError(f"{lims} outside the IMF's mass range [m_min, m_max] = [{imf.m_min:g}, "
                             f"{imf.m_max:g}] Msun ({culprit})")
        t_lo, t_hi = lifetimes.mass_range
        if m_lo < t_lo or m_hi > t_hi:
            culprit = f"m_lo < {t_lo:g}" if m_lo < t_lo else f"m_hi > {t_hi:g}"
            raise ValueError(f"{lims} outside the lifetime table's mass range [{t_lo:g}, {t_hi:g}] Msun "
                             f"({culprit}; {lifetimes.path or 'lifetime table'})")
        energy_per_sn_erg = float(energy_per_sn_erg)
        if not (np.isfinite(energy_per_sn_erg) and energy_per_sn_erg >= 0):
            raise ValueError(f"energy_per_sn_erg = {energy_per_sn_erg:g} must be finite and >= 0")
        if int(n_grid) < 2:
            raise ValueError(f"n_grid = {n_grid} must be >= 2")
        self.imf, self.lifetimes, self.yields = imf, lifetimes, yields
        self.m_lo, self.m_hi, self.energy_per_sn_erg = m_lo, m_hi, energy_per_sn_erg
        self.n_sn_total = float(imf.number(m_lo, m_hi))
        self._build_ejecta_table(int(n_grid))

    @classmethod
    def from_files(cls, yields_path, lifetimes_path, m_min: float = 0.1, m_max: float = 100.0,
                   m_lo: float = 8.0, m_hi: float = 100.0, lifetime_column: str = "t_MS_HPT00_Myr",
                   energy_per_sn_erg: float = 1e51, n_grid: int = 2000) -> SNIIPopulation:
        """The population with a :class:`KroupaIMF` (m_min, m_max), :meth:`Lifetimes.load` (lifetimes_path,
        lifetime_column) and :meth:`Yields.load` (yields_path)."""
        return cls(KroupaIMF(m_min, m_max), Lifetimes.load(lifetimes_path, lifetime_column),
                   Yields.load(yields_path), m_lo=m_lo, m_hi=m_hi, energy_per_sn_erg=energy_per_sn_erg,
                   n_grid=n_grid)

    def __repr__(self) -> str:
        return (f"SNIIPopulation({self.imf!r}, m_lo={self.m_lo}, m_hi={self.m_hi}, "
                f"energy_per_sn_erg={self.energy_per_sn_erg:g}, lifetimes={self.lifetimes.column}, "
                f"yields={self.yields.path})")

    # ---------------------------------------------------------------------------------------- set-up

    def _build_ejecta_table(self, n_grid: int) -> None:
        breaks = np.concatenate([self.yields.masses, [KROUPA_BREAK]])
        nodes = np.geomspace(self.m_lo, self.m_hi, n_grid)
        nodes = np.unique(np.concatenate([nodes, breaks[(breaks > self.m_lo) & (breaks < self.m_hi)]]))
        nodes[0], nodes[-1] = self.m_lo, self.m_hi
        a, b = nodes[:-1], nodes[1:]
        pts = a[:, None] + (b - a)[:, None] * _GL_X[None, :]                  # (cells, 4)
        fe, fz = self.yields.node_fractions(pts)                             # (n_Z, cells, 4)
        w = (b - a)[:, None] * _GL_W[None, :] * pts * self.imf.phi(pts)      # m phi dm at the points
        cells = np.stack([(fe * w).sum(axis=-1), (fz * w).sum(axis=-1)], axis=1)   # (n_Z, 2, cells)
        cum = np.concatenate([np.zeros(cells.shape[:2] + (1,)), np.cumsum(cells, axis=-1)], axis=-1)
        fe_n, fz_n = self.yields.node_fractions(nodes)
        mphi = nodes * self.imf.phi(nodes)
        # the derivative at the nodes is the integrand, C_k' = f_k m phi (phi(m_max) counts as inside)
        self._nodes = nodes
        self._cum = cum                                                     # (n_Z, 2, n_nodes)
        self._deriv = np.stack([fe_n * mphi, fz_n * mphi], axis=1)          # (n_Z, 2, n_nodes)

    # ---------------------------------------------------------------------------------------- queries

    def t_first_Myr(self, Z):
        """Age [Myr] of the first SN II: the lifetime of m_hi at metallicity Z."""
        return self.lifetimes.lifetime_Myr(self.m_hi, Z)

    def t_last_Myr(self, Z):
        """Age [Myr] of the last SN II: the lifetime of m_lo at metallicity Z."""
        return self.lifetimes.lifetime_Myr(self.m_lo, Z)

    def upper_mass(self, age_Myr, Z):
        r""":math:`m_u = \min(m_{hi}, m_t(age, Z))` [Msun], clipped below at m_lo (nothing left)."""
        mt = self.lifetimes.turnoff_mass(age_Myr, Z)
        return np.clip(mt, self.m_lo, self.m_hi)

    def n_sn_remaining(self, age_Myr, Z):
        r"""SN II still to explode after ``age_Myr`` [Myr], per Msun formed [Msun^-1]:
        :math:`\int_{m_{lo}}^{\min(m_{hi}, m_t)} \phi\,dm`; n_sn_total before t_first, 0 after t_last."""
        return self.imf.number(self.m_lo, self.upper_mass(age_Myr, Z))

    def energy_remaining_erg(self, age_Myr, Z):
        """SN II energy still to come [erg per Msun formed]: n_sn_remaining * energy_per_sn_erg."""
        return self.n_sn_remaining(age_Myr, Z) * self.energy_per_sn_erg

    def ejecta_remaining(self, age_Myr, Z):
        r"""(ejected mass, ejected metal mass) [Msun per Msun formed] of the SN II still to come after
        ``age_Myr`` at metallicity ``Z`` (arrays, broadcast):
        :math:`\int_{m_{lo}}^{m_u} (f_{ej}, f_Z)(m, Z)\,m\,\phi\,dm`."""
        age, Z = np.broadcast_arrays(np.asarray(age_Myr, dtype=np.float64), np.asarray(Z, dtype=np.float64))
        shape = age.shape
        age, Z = age.ravel(), Z.ravel()
        mu = self.upper_mass(age, Z)
        nodes = self._nodes
        i = np.clip(np.searchsorted(nodes, mu, side="right") - 1, 0, nodes.size - 2)
        h = nodes[i + 1] - nodes[i]
        s = (mu - nodes[i]) / h
        h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
        h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
        c0, c1 = self._cum[:, :, i], self._cum[:, :, i + 1]                   # (n_Z, 2, n)
        d0, d1 = self._deriv[:, :, i], self._deriv[:, :, i + 1]
        cum = h00 * c0 + h * h10 * d0 + h01 * c1 + h * h11 * d1              # (n_Z, 2, n)
        j, w = _bracket(Z, self.yields.metallicities)
        rows = np.arange(age.size)
        w = w[:, None]
        out = (1 - w) * cum[j, :, rows] + w * cum[j + 1, :, rows]           # (n, 2)
        ej, mz = out[:, 0].reshape(shape), out[:, 1].reshape(shape)
        if not ej.ndim:
            return float(ej), float(mz)
        return ej, mz
