r"""``eunha analyse ks | phase | map SNAPSHOT``: Kennicutt-Schmidt relation, n_H-T phase diagram and SPH-kernel
projected maps of a disc-galaxy snapshot (the computations are in :mod:`eunha.analysis.disc_analysis`).

    eunha analyse ks SNAPSHOT [--patch-kpc 0.75] [--annuli-kpc E0 E1 ... | --annulus-width 0.5]
                     [--radius-kpc 15] [--height-kpc H] [--age-Myr 20] [--sfr-from stars|gas]
                     [--gas-threshold 0] [--centre auto|com|X Y Z] [--align] [--plot PNG] [--output TXT]
    eunha analyse phase SNAPSHOT [--bins 100] [--nH-range LO HI] [--T-range LO HI] [--mu MU]
                        [--tables-dir DIR] [--no-equilibrium] [--plot PNG] [--output TXT]
    eunha analyse map SNAPSHOT [--quantity surface_density|temperature] [--projection face-on|edge-on|both]
                      [--width-kpc 30] [--pixels 256] [--species gas|stars] [--star-neighbours 32]
                      [--centre ...] [--align] [--mu MU] [--tables-dir DIR] [--plot PNG] [--output NPZ|TXT]

Units.  Every quantity is converted to physical cgs with the snapshot's ``/Units`` (``UnitLength_in_cm``,
``UnitMass_in_g``, ``UnitVelocity_in_cm_per_s``; time unit = length / velocity), the datasets' ``a-scale
exponent`` in cosmological snapshots (comoving Coordinates, SmoothingLength and Density) and 1/h where the
units are h-scaled (``/Units`` ``h-scaled units``), then reported in kpc (lengths), Msun (masses), Msun pc^-2
(Sigma_gas, surface-density maps), Msun yr^-1 kpc^-2 (Sigma_SFR), cm^-3 (n_H) and K.

Centre (``--centre``): ``auto`` (default), the shrinking-sphere centre of gas and stars together
(:func:`~eunha.analysis.disc_analysis.shrinking_sphere_centre`; robust to a distant clump or outflow, where the
centre of mass is not); ``com``, the centre of mass of gas and stars; or three numbers in the snapshot's length
unit, as its Coordinates.  Face-on is along the z axis, or along the gas's angular momentum about the centre
with ``--align``; edge-on views the disc along the (rotated) y axis, so the map's axes are x and z.

Star formation rate (``ks --sfr-from``): ``stars`` (default) is the mass of the stars younger than ``--age-Myr``
(20 Myr) over that age; the mass is ``InitialMass`` where the snapshot has it (the mass at birth, before
feedback returns mass) and ``Masses`` otherwise.  Ages are ``Header Time - BirthTime`` in internal time units
(non-cosmological runs) or, in cosmological runs where BirthTime is a scale factor, t(a_now) - t(a_birth) of
the snapshot's cosmology (``/Header`` Omega0, OmegaLambda, HubbleParam; :class:`eunha.cosmology.Cosmology`).
``gas`` sums the gas's instantaneous ``StarFormationRate`` (mass per internal time unit, physical).

Temperature (``phase``, ``map --quantity temperature``): with ``--mu`` given, T = (gamma - 1) mu m_H u / k_B
with that mu.  Otherwise, when the run's ``Cooling:model`` is ``cloudy_tables`` and its tables are found
(``Cooling:tables_dir`` of the run, ``--tables-dir``, ``$EUNHA_DATA_DIR``, the user data directory), the
cooling model's own T(u) (mu from the ionisation state of the tables at the particle's n_H, the snapshot's
redshift and UV exposure; :mod:`eunha.cooling.cloudy`); else mu = 0.59 (fully ionised primordial gas; the
disc initial conditions set u from T with 0.59; use ``--mu 1.22`` for neutral gas).  The table header says which.
The run's parameters are read from the snapshot's ``/Parameters`` group, or from ``used_parameters.yml``
beside the snapshot where a key is missing there.  gamma is the run's ``Hydro:gamma`` (default 5/3).

Smoothing lengths of stars (``map --species stars``): stars have none in the snapshot; each gets the distance
to its ``--star-neighbours``-th nearest star (32 by default, itself included: the convention of the gas's
SmoothingLength), a kNN-adaptive h.

Bad input (a missing file, a snapshot without gas, ``ks --sfr-from stars`` without star particles or
BirthTime, ``--sfr-from gas`` without StarFormationRate, a non-3D snapshot) is a ValueError with one line
naming the file (the CLI prints it and exits with status 2).
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
from pathlib import Path

import h5py
import numpy as np

from ..constants import HUBBLE_100_PER_S, KPC_CM, SOLAR_MASS_G, YEAR_S
from . import disc_analysis as da

__all__ = [
    "DEFAULT_MU",
    "DiscSnapshot",
    "add_ks_arguments",
    "add_map_arguments",
    "add_phase_arguments",
    "ks_command",
    "ks_measure",
    "map_command",
    "map_measure",
    "phase_command",
    "phase_measure",
]

log = logging.getLogger(__name__)

#: molecular weight of the temperatures when the cooling tables do not give one: fully ionised primordial gas
DEFAULT_MU = 0.59
#: hydrogen mass fraction for n_H when the run has no cloudy_tables cooling (the ``none`` model's value)
DEFAULT_X = 0.76

#: (length, mass, time) exponents and the cosmological a-exponent of the datasets used (defaults where the
#: dataset has no unit attributes)
_UNITS = {
    "Coordinates": ((1, 0, 0), 1.0),
    "Velocities": ((1, 0, -1), 0.5),
    "Masses": ((0, 1, 0), 0.0),
    "InitialMass": ((0, 1, 0), 0.0),
    "SmoothingLength": ((1, 0, 0), 1.0),
    "Density": ((-3, 1, 0), -3.0),
    "InternalEnergy": ((2, 0, -2), 0.0),
    "StarFormationRate": ((0, 1, -1), 0.0),
}


# --------------------------------------------------------------------------------------------- reading


class DiscSnapshot:
    """One snapshot's gas and stars in physical kpc, Msun, cgs (module docstring for the conventions).

    Attributes: ``path``, ``header``, ``parameters`` (flattened ``Section:key``), ``time`` (Header Time),
    ``redshift`` (0 unless cosmological), ``a``, ``cosmological``; ``gas`` and ``stars`` dictionaries (or None
    when absent) with ``pos`` [kpc] (N, 3), ``mass`` [Msun], and for gas ``h`` [kpc], ``rho`` [g cm^-3],
    ``u`` [erg g^-1], optionally ``sfr`` [Msun yr^-1] and ``Z`` (metal mass fraction), ``vel`` [km/s]; for stars
    optionally ``birth`` (BirthTime as stored), ``initial_mass`` [Msun].
    """

    def __init__(self, path):
        from ..io.snapshot import SnapshotError, read_snapshot

        self.path = Path(path)
        try:
            snap = read_snapshot(self.path)
        except SnapshotError as exc:
            raise ValueError(str(exc)) from None
        p = self.path
        self.header = snap.get("header", {})
        if "Time" not in self.header:
            raise ValueError(f"{p}: not a snapshot (no /Header Time)")
        units = snap.get("units", {})
        try:
            self.L_cm = float(units["UnitLength_in_cm"])
            self.M_g = float(units["UnitMass_in_g"])
            self.V_cms = float(units["UnitVelocity_in_cm_per_s"])
        except KeyError:
            raise ValueError(f"{p}: no /Units group with UnitLength_in_cm, UnitMass_in_g and UnitVelocity_in_cm_per_s"
                             ) from None
        self.t_s = self.L_cm / self.V_cms
        dim = int(np.asarray(self.header.get("Dimension", 3)).ravel()[0])
        if dim != 3:
            raise ValueError(f"{p}: Header Dimension = {dim}: the disc analyses need a 3D snapshot")
        cosmo = snap.get("cosmology", {})
        self.cosmological = bool(int(cosmo.get("Cosmological run", 0)))
        self.time = float(self.header["Time"])
        self.a = self.time if self.cosmological else 1.0
        self.redshift = max(1.0 / self.a - 1.0, 0.0) if self.cosmological else 0.0
        self.hubble = float(self.header.get("HubbleParam", cosmo.get("h", 1.0)) or 1.0)
        self.h_scaled = bool(int(units.get("h-scaled units", 0))) and self.cosmological
        self.parameters = dict(snap.get("parameters", {}))
        self._yaml = None
        exps = self._exponents(snap["files"][0])
        self.gas = self._group(snap, 0, exps)
        self.stars = self._group(snap, 4, exps)
        if self.gas is not None:
            pos = self.gas["pos"]
            if pos.ndim != 2 or pos.shape[1] != 3:
                raise ValueError(f"{p}: PartType0/Coordinates must have shape (N, 3), got {pos.shape}")

    def _exponents(self, first) -> dict:
        """{(ptype, name): a-scale exponent} from the datasets' attributes (file 0)."""
        out = {}
        with h5py.File(first, "r") as f:
            for t in (0, 4):
                g = f.get(f"PartType{t}")
                if g is None:
                    continue
                for name in _UNITS:
                    if name in g and "a-scale exponent" in g[name].attrs:
                        out[t, name] = float(np.asarray(g[name].attrs["a-scale exponent"]).ravel()[0])
        return out

    def _factor(self, ptype, name, exps) -> float:
        """Stored value -> physical cgs: U_L^eL U_M^eM U_t^et a^(a-exp) h^-(eL + eM + et) (h-scaled units)."""
        (eL, eM, et), a_default = _UNITS[name]
        f = self.L_cm**eL * self.M_g**eM * self.t_s**et
        if self.cosmological:
            f *= self.a ** exps.get((ptype, name), a_default)
            if self.h_scaled:
                f *= self.hubble ** (-(eL + eM + et))
        return f

    def _group(self, snap, ptype, exps):
        g = snap.get(f"PartType{ptype}")
        if not g or "Coordinates" not in g or len(g["Coordinates"]) == 0:
            return None
        n = len(g["Coordinates"])
        if "Masses" not in g:
            table = np.asarray(self.header.get("MassTable", np.zeros(6)), dtype=np.float64).ravel()
            if not (ptype < table.size and table[ptype] > 0):
                raise ValueError(f"{self.path}: PartType{ptype} has no Masses dataset and no MassTable entry")
            g = dict(g, Masses=np.full(n, table[ptype]))
        L = self._factor(ptype, "Coordinates", exps) / KPC_CM
        out = {"pos": np.asarray(g["Coordinates"], dtype=np.float64) * L,
               "mass": np.asarray(g["Masses"], dtype=np.float64).ravel() * self._factor(ptype, "Masses", exps)
               / SOLAR_MASS_G}
        if "Velocities" in g:
            out["vel"] = np.asarray(g["Velocities"], dtype=np.float64) * self._factor(ptype, "Velocities", exps) / 1e5
        conv = {"SmoothingLength": ("h", KPC_CM), "Density": ("rho", 1.0), "InternalEnergy": ("u", 1.0),
                "StarFormationRate": ("sfr", SOLAR_MASS_G / YEAR_S), "InitialMass": ("initial_mass", SOLAR_MASS_G)}
        for name, (key, unit) in conv.items():
            if name in g:
                out[key] = np.asarray(g[name], dtype=np.float64).ravel() * (self._factor(ptype, name, exps) / unit)
        if "Metallicity" in g:
            out["Z"] = np.asarray(g["Metallicity"], dtype=np.float64).ravel()
        if "BirthTime" in g:
            out["birth"] = np.asarray(g["BirthTime"], dtype=np.float64).ravel()
        for k, v in out.items():
            if len(v) != n:
                raise ValueError(f"{self.path}: PartType{ptype} dataset for {k} has {len(v)} entries for {n} particles")
        return out

    # -- run parameters

    def parameter(self, key: str, default=None):
        """The run's ``Section:key`` from /Parameters, else from ``used_parameters.yml`` beside the snapshot,
        else ``default`` ("None" and null read as None)."""
        if key in self.parameters:
            v = self.parameters[key]
        else:
            if self._yaml is None:
                self._yaml = {}
                yml = self.path.parent / "used_parameters.yml"
                if yml.is_file():
                    import yaml

                    try:
                        self._yaml = yaml.safe_load(yml.read_text()) or {}
                    except (OSError, yaml.YAMLError) as exc:
                        log.warning("%s: unreadable (%s); using defaults", yml, exc)
            section, _, name = key.partition(":")
            v = (self._yaml.get(section) or {}).get(name, default) if isinstance(self._yaml, dict) else default
        if isinstance(v, str) and v.strip() in ("None", "null", ""):
            return None
        return v

    def require_gas(self) -> dict:
        if self.gas is None:
            raise ValueError(f"{self.path}: the snapshot holds no gas (PartType0)")
        return self.gas

    # -- derived

    def star_ages_yr(self) -> np.ndarray:
        """Ages [yr] of the stars (module docstring)."""
        st = self.stars
        if st is None:
            raise ValueError(f"{self.path}: --sfr-from stars needs star particles (PartType4) and the snapshot has "
                             "none (use --sfr-from gas)")
        if "birth" not in st:
            raise ValueError(f"{self.path}: --sfr-from stars needs the stars' BirthTime dataset, which PartType4 "
                             "lacks (use --sfr-from gas)")
        if not self.cosmological:
            return (self.time - st["birth"]) * self.t_s / YEAR_S
        from ..cosmology import Cosmology

        try:
            c = Cosmology(Omega_m=float(self.header["Omega0"]), Omega_lambda=float(self.header["OmegaLambda"]),
                          h=self.hubble, Omega_b=float(self.header.get("OmegaBaryon", 0.0)))
        except (KeyError, ValueError) as exc:
            raise ValueError(f"{self.path}: cosmological BirthTime (scale factors) needs the Header's Omega0, "
                             f"OmegaLambda and HubbleParam for the ages: {exc}") from None
        birth = st["birth"]
        if np.any(birth <= 0) or np.any(birth > self.a * (1 + 1e-12)):
            raise ValueError(f"{self.path}: BirthTime holds scale factors outside (0, a = {self.a:g}]")
        t_now = float(c.cosmic_time(self.a))
        t_birth = np.asarray(c.cosmic_time(birth), dtype=np.float64)
        return (t_now - t_birth) / (self.hubble * HUBBLE_100_PER_S) / YEAR_S

    def cooling_setup(self, tables_dir=None):
        """(tables or None, dict of the run's cooling parameters, why): the CLOUDY tables when the run uses
        cloudy_tables (or always, for the equilibrium curve, with ``always``)."""
        from ..cooling.tables import CoolingTableError, CoolingTables

        cp = {
            "model": self.parameter("Cooling:model", "none") or "none",
            "tables_dir": tables_dir or self.parameter("Cooling:tables_dir", None),
            "X": float(self.parameter("Cooling:hydrogen_mass_fraction", 0.716) or 0.716),
            "Z_sun": float(self.parameter("Cooling:solar_metallicity", 0.01295) or 0.01295),
            "z_re": float(self.parameter("Cooling:z_reionisation", 8.9) or 8.9),
            "threshold": self.parameter("Cooling:self_shielding_nH_cm3", 0.014),
            "T_floor": float(self.parameter("Cooling:temperature_floor_K", 10.0) or 10.0),
        }
        if cp["threshold"] is not None:
            cp["threshold"] = float(cp["threshold"])
        try:
            tables = CoolingTables.load(cp["tables_dir"], hydrogen_mass_fraction=cp["X"],
                                        solar_metallicity=cp["Z_sun"])
            why = f"tables {tables.uvb_path.parent}"
        except CoolingTableError as exc:
            tables, why = None, str(exc)
        return tables, cp, why

    def gamma(self) -> float:
        return float(self.parameter("Hydro:gamma", 5.0 / 3.0) or 5.0 / 3.0)

    def gas_state(self, mu=None, tables_dir=None) -> dict:
        """n_H [cm^-3], T [K] of the gas and how T was found (module docstring)."""
        gas = self.require_gas()
        for k, name in (("rho", "Density"), ("u", "InternalEnergy")):
            if k not in gas:
                raise ValueError(f"{self.path}: PartType0 has no {name} dataset")
        gamma = self.gamma()
        tables, cp, why = self.cooling_setup(tables_dir)
        cloudy = cp["model"] == "cloudy_tables"
        X = cp["X"] if cloudy else DEFAULT_X
        n_H = da.hydrogen_density(gas["rho"], X)
        if mu is not None:
            T = da.temperature_from_u(gas["u"], float(mu), gamma)
            source = f"T from u with mu = {float(mu):g} (--mu)"
        elif cloudy and tables is not None:
            from ..cooling.cloudy import _temperatures
            from ..cooling.tables import uv_exposed

            z = self.redshift
            exposed = np.ascontiguousarray(np.broadcast_to(uv_exposed(n_H, z, cp["z_re"], cp["threshold"]),
                                                           n_H.shape), dtype=np.bool_)
            T_lo = max(cp["T_floor"], float(tables.T_min))
            T, _ = _temperatures(tuple(tables.table_arrays()), np.log10(np.maximum(n_H, 1e-300)),
                                 np.ascontiguousarray(gas["u"]), float(z), exposed, tables.hydrogen_mass_fraction,
                                 gamma, T_lo, float(tables.T_max))
            source = f"T from u with the cooling tables' mu (cloudy_tables, {why}, z = {z:.4g})"
        else:
            T = da.temperature_from_u(gas["u"], DEFAULT_MU, gamma)
            reason = "the run's cooling model is " + cp["model"] if not cloudy else f"no tables: {why}"
            source = f"T from u with mu = {DEFAULT_MU:g} (fully ionised; {reason})"
        return {"n_H": n_H, "T": np.asarray(T, dtype=np.float64), "X": X, "source": source, "tables": tables,
                "cooling": cp, "gamma": gamma}

    def centre(self, spec) -> np.ndarray:
        """The centre [kpc] from ``--centre`` (module docstring)."""
        parts = [g for g in (self.gas, self.stars) if g is not None]
        if not parts:
            raise ValueError(f"{self.path}: the snapshot holds neither gas nor stars")
        if spec is None or list(spec) in (["auto"], []):
            pos = np.concatenate([g["pos"] for g in parts])
            mass = np.concatenate([g["mass"] for g in parts])
            return da.shrinking_sphere_centre(pos, mass)
        spec = list(spec)
        if spec == ["com"]:
            pos = np.concatenate([g["pos"] for g in parts])
            mass = np.concatenate([g["mass"] for g in parts])
            return np.average(pos, axis=0, weights=mass)
        if len(spec) != 3:
            raise ValueError(f"--centre takes auto, com or three coordinates, got {' '.join(map(str, spec))}")
        try:
            c = np.array([float(v) for v in spec])
        except ValueError:
            raise ValueError(f"--centre takes auto, com or three numbers, got {' '.join(map(str, spec))}") from None
        return c * self.L_cm * self.a / (self.hubble if self.h_scaled else 1.0) / KPC_CM

    def frame(self, spec, align: bool):
        """(centre [kpc], rotation R) with face-on along z of ``pos @ R.T``."""
        c = self.centre(spec)
        R = np.eye(3)
        if align:
            gas = self.require_gas()
            if "vel" not in gas:
                raise ValueError(f"{self.path}: --align needs the gas Velocities")
            axis = da.angular_momentum_axis(gas["pos"] - c, gas["vel"] - np.average(gas["vel"], axis=0,
                                                                                     weights=gas["mass"]), gas["mass"])
            R = da.rotation_to_z(axis)
        return c, R


# --------------------------------------------------------------------------------------------- outputs


def _check_targets(*targets) -> None:
    for target in targets:
        if target:
            folder = Path(target).resolve().parent
            if not folder.is_dir():
                raise ValueError(f"{target}: folder {folder} does not exist")


def _write_text(path, text: str) -> None:
    from ..io.atomic import atomic_file_write

    atomic_file_write(path, lambda tmp: tmp.write_text(text))


def _save_figure(fig, path) -> None:
    import matplotlib.pyplot as plt

    from ..io.atomic import atomic_file_write

    fmt = Path(path).suffix.lstrip(".").lower() or "png"
    try:
        atomic_file_write(path, lambda tmp: fig.savefig(tmp, dpi=130, format=fmt))
    finally:
        plt.close(fig)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _centre_arg(parser) -> None:
    parser.add_argument("--centre", nargs="+", default=["auto"], metavar="C",
                        help="auto (shrinking sphere of gas and stars, default), com (their centre of mass) or X Y Z "
                             "in the snapshot's length unit")
    parser.add_argument("--align", action="store_true",
                        help="face-on along the gas angular momentum (default: along the z axis)")


# --------------------------------------------------------------------------------------------- ks


def add_ks_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``eunha analyse ks``."""
    parser.add_argument("snapshot", help="HDF5 snapshot")
    parser.add_argument("--patch-kpc", type=float, default=0.75, help="side of the square patches [kpc] (0.75)")
    g = parser.add_mutually_exclusive_group()
    g.add_argument("--annuli-kpc", type=float, nargs="+", default=None, metavar="EDGE",
                   help="edges of the annuli [kpc], increasing")
    g.add_argument("--annulus-width", type=float, default=0.5, help="width of annuli from R = 0 [kpc] (0.5)")
    parser.add_argument("--radius-kpc", type=float, default=15.0,
                        help="patches cover |x|, |y| <= this and annuli end here [kpc] (15)")
    parser.add_argument("--height-kpc", type=float, default=None,
                        help="use only particles with |z| < this [kpc] (default: all along the line of sight)")
    parser.add_argument("--age-Myr", type=float, default=20.0, help="Sigma_SFR from stars younger than this (20)")
    parser.add_argument("--sfr-from", choices=["stars", "gas"], default="stars",
                        help="stars: young stars' mass / age (default); gas: the gas's StarFormationRate")
    parser.add_argument("--gas-threshold", type=float, default=0.0,
                        help="fit only points with Sigma_gas above this [Msun pc^-2] (0)")
    _centre_arg(parser)
    parser.add_argument("--plot", default=None, metavar="PNG", help="write the Sigma_SFR - Sigma_gas figure")
    parser.add_argument("--output", default=None, metavar="TXT", help="write the table here (else to stdout)")


def ks_measure(snap: DiscSnapshot, patch_kpc=0.75, annuli_kpc=None, annulus_width=0.5, radius_kpc=15.0,
               height_kpc=None, age_Myr=20.0, sfr_from="stars", gas_threshold=0.0, centre=None,
               align=False) -> dict:
    """Kennicutt-Schmidt measurement (module docstrings): ``{"patches": {...}, "annuli": {...}, "fit_patches",
    "fit_annuli", "centre", ...}``; each of patches/annuli holds arrays ``Sigma_gas`` [Msun pc^-2],
    ``Sigma_SFR`` [Msun yr^-1 kpc^-2], ``offset_dex``, ``N_gas``, ``N_sf`` (young stars or star-forming gas),
    ``M_gas`` [Msun], ``SFR`` [Msun/yr], ``area`` [kpc^2] and the geometry (patch centres x, y or R_in, R_out
    [kpc]).  Patches without gas are left out."""
    gas = snap.require_gas()
    if not patch_kpc > 0:
        raise ValueError(f"--patch-kpc must be positive, got {patch_kpc}")
    if not radius_kpc > 0:
        raise ValueError(f"--radius-kpc must be positive, got {radius_kpc}")
    if sfr_from == "stars":
        ages = snap.star_ages_yr()
        st = snap.stars
        m_birth = st.get("initial_mass", st["mass"])
        sf_pos, sf_rate = st["pos"], da.young_star_sfr(m_birth, ages, age_Myr * 1e6)
    elif sfr_from == "gas":
        if "sfr" not in gas:
            raise ValueError(f"{snap.path}: --sfr-from gas needs the gas dataset StarFormationRate (a run with star "
                             "formation); use --sfr-from stars")
        sf_pos, sf_rate = gas["pos"], gas["sfr"]
    else:
        raise ValueError(f"--sfr-from must be stars or gas, got {sfr_from}")
    c, R = snap.frame(centre, align)
    xg = (gas["pos"] - c) @ R.T
    xs = (sf_pos - c) @ R.T
    mg = gas["mass"]
    if height_kpc is not None:
        keep_g, keep_s = np.abs(xg[:, 2]) < height_kpc, np.abs(xs[:, 2]) < height_kpc
        xg, mg, xs, sf_rate = xg[keep_g], mg[keep_g], xs[keep_s], sf_rate[keep_s]
    sf_on = (sf_rate > 0).astype(np.float64)
    pc2_per_kpc2 = 1e6
    # patches
    edges = da.patch_edges(patch_kpc, radius_kpc)
    sg = da.patch_sums(xg[:, 0], xg[:, 1], np.stack([mg, np.ones_like(mg)]), edges)
    ss = da.patch_sums(xs[:, 0], xs[:, 1], np.stack([sf_rate, sf_on]), edges)
    area = patch_kpc**2
    mid = 0.5 * (edges[1:] + edges[:-1])
    X, Y = np.meshgrid(mid, mid, indexing="ij")
    has = sg[1] > 0
    patches = {"x": X[has], "y": Y[has], "area": np.full(int(has.sum()), area), "M_gas": sg[0][has],
               "N_gas": sg[1][has].astype(np.int64), "SFR": ss[0][has], "N_sf": ss[1][has].astype(np.int64)}
    # annuli
    if annuli_kpc is not None:
        a_edges = np.asarray(annuli_kpc, dtype=np.float64)
        if a_edges.size < 2 or np.any(np.diff(a_edges) <= 0) or a_edges[0] < 0:
            raise ValueError(f"--annuli-kpc needs at least two increasing edges >= 0, got {a_edges.tolist()}")
    else:
        if not annulus_width > 0:
            raise ValueError(f"--annulus-width must be positive, got {annulus_width}")
        n = max(math.ceil(radius_kpc / annulus_width - 1e-9), 1)
        a_edges = np.arange(n + 1) * annulus_width
    Rg, Rs = np.hypot(xg[:, 0], xg[:, 1]), np.hypot(xs[:, 0], xs[:, 1])
    ag = da.annulus_sums(Rg, np.stack([mg, np.ones_like(mg)]), a_edges)
    as_ = da.annulus_sums(Rs, np.stack([sf_rate, sf_on]), a_edges)
    annuli = {"R_in": a_edges[:-1], "R_out": a_edges[1:], "area": np.pi * (a_edges[1:] ** 2 - a_edges[:-1] ** 2),
              "M_gas": ag[0], "N_gas": ag[1].astype(np.int64), "SFR": as_[0], "N_sf": as_[1].astype(np.int64)}
    for d in (patches, annuli):
        d["Sigma_gas"] = d["M_gas"] / (d["area"] * pc2_per_kpc2)
        d["Sigma_SFR"] = d["SFR"] / d["area"]
        d["offset_dex"] = da.ks_offset_dex(d["Sigma_gas"], d["Sigma_SFR"])
    # patch means in 0.2 dex bins of Sigma_gas, zeros included: with few young star particles per patch single
    # patches scatter between 0 and one particle's Sigma_SFR, and only their mean measures the relation
    pg, ps_ = patches["Sigma_gas"], patches["Sigma_SFR"]
    bins = {"Sigma_gas": [], "Sigma_SFR": [], "N": []}
    if pg.size:
        lo = math.floor(np.log10(pg.min()) * 5) / 5
        for a0 in np.arange(lo, np.log10(pg.max()) + 0.2, 0.2):
            m = (pg >= 10**a0) & (pg < 10 ** (a0 + 0.2))
            if m.any():
                bins["Sigma_gas"].append(float(pg[m].mean()))
                bins["Sigma_SFR"].append(float(ps_[m].mean()))
                bins["N"].append(int(m.sum()))
    patch_bins = {k: np.asarray(v) for k, v in bins.items()}
    return {"patches": patches, "annuli": annuli, "centre": c, "rotation": R, "patch_bins": patch_bins,
            "fit_patches": da.fit_power_law(patches["Sigma_gas"], patches["Sigma_SFR"], gas_threshold),
            "fit_annuli": da.fit_power_law(annuli["Sigma_gas"][annuli["N_gas"] > 0],
                                           annuli["Sigma_SFR"][annuli["N_gas"] > 0], gas_threshold),
            "settings": {"patch_kpc": patch_kpc, "radius_kpc": radius_kpc, "height_kpc": height_kpc,
                         "age_Myr": age_Myr, "sfr_from": sfr_from, "gas_threshold": gas_threshold,
                         "align": bool(align)}}


KS_COLUMNS = ("kind", "x_kpc", "y_kpc", "R_in_kpc", "R_out_kpc", "area_kpc2", "N_gas", "M_gas_Msun", "N_sf",
              "SFR_Msun_yr", "Sigma_gas_Msun_pc2", "Sigma_SFR_Msun_yr_kpc2", "offset_K98_dex")


def _fit_line(name, f) -> str:
    return (f"# fit {name}: Sigma_SFR = 10^({f['log_amplitude']:.4f} +- {f['log_amplitude_err']:.4f}) "
            f"Sigma_gas^({f['slope']:.4f} +- {f['slope_err']:.4f}), scatter {f['scatter_dex']:.4f} dex, "
            f"{f['n_fit']} points fitted, {f['n_zero']} with Sigma_SFR = 0")


def format_ks_table(res: dict, source: str, snap: DiscSnapshot) -> str:
    s = res["settings"]
    c = res["centre"]
    sfr = (f"young stars (age < {s['age_Myr']:g} Myr): mass at birth / {s['age_Myr']:g} Myr"
           if s["sfr_from"] == "stars" else "the gas's instantaneous StarFormationRate")
    lines = [
        f"# Kennicutt-Schmidt relation of {source} (t = {snap.time:.6g} internal, z = {snap.redshift:.4g})",
        f"# face-on along {'the gas angular momentum' if s['align'] else 'z'}; centre {c[0]:.5f} {c[1]:.5f} "
        f"{c[2]:.5f} kpc; patches {s['patch_kpc']:g} kpc square within |x|,|y| <= {s['radius_kpc']:g} kpc; "
        + (f"|z| < {s['height_kpc']:g} kpc" if s["height_kpc"] is not None else "all heights"),
        f"# Sigma_SFR from {sfr}",
        ("# Kennicutt (1998): Sigma_SFR = 2.5e-4 Sigma_gas^1.4; offset_K98_dex = log10(Sigma_SFR / K98) (nan "
         "where Sigma_SFR = 0)"),
        f"# fits: least squares in log-log over Sigma_SFR > 0 and Sigma_gas > {s['gas_threshold']:g} Msun pc^-2",
        _fit_line("patches", res["fit_patches"]),
        _fit_line("annuli", res["fit_annuli"]),
        "# patch means in 0.2 dex bins of Sigma_gas, zeros included (<Sigma_gas> <Sigma_SFR> N): " + "; ".join(
            f"{g:.4g} {f:.4g} {n:d}" for g, f, n in zip(res["patch_bins"]["Sigma_gas"],
                                                       res["patch_bins"]["Sigma_SFR"], res["patch_bins"]["N"])),
        ("# kind: patch (x, y = its centre, R = nan) or annulus (R_in, R_out; x, y = nan); N_sf: young stars "
         "or gas with SFR > 0"),
        "# " + " ".join(KS_COLUMNS),
    ]
    for kind, d in (("patch", res["patches"]), ("annulus", res["annuli"])):
        n = d["Sigma_gas"].size
        nan = np.full(n, np.nan)
        cols = [d.get("x", nan), d.get("y", nan), d.get("R_in", nan), d.get("R_out", nan), d["area"]]
        for i in range(n):
            lines.append(
                f"{kind} {cols[0][i]:.5f} {cols[1][i]:.5f} {cols[2][i]:.5f} {cols[3][i]:.5f} {cols[4][i]:.6e} "
                f"{d['N_gas'][i]:d} {d['M_gas'][i]:.6e} {d['N_sf'][i]:d} {d['SFR'][i]:.6e} "
                f"{d['Sigma_gas'][i]:.6e} {d['Sigma_SFR'][i]:.6e} {d['offset_dex'][i]:.4f}")
    return "\n".join(lines) + "\n"


def _plot_ks(path, res, source) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.8))
    p, a = res["patches"], res["annuli"]
    pos_g = np.concatenate([p["Sigma_gas"], a["Sigma_gas"]])
    pos_g = pos_g[pos_g > 0]
    lo, hi = (pos_g.min() / 2, pos_g.max() * 2) if pos_g.size else (0.1, 1e3)
    g = np.geomspace(lo, hi, 100)
    k = da.kennicutt98(g)
    band = 10.0**da.KENNICUTT98_SCATTER_DEX
    ax.fill_between(g, k / band, k * band, color="0.85", label="Kennicutt (1998) $\\pm$0.3 dex")
    ax.loglog(g, k, "k-", lw=1)
    ok = p["Sigma_SFR"] > 0
    ax.loglog(p["Sigma_gas"][ok], p["Sigma_SFR"][ok], "o", ms=3, color="C0", alpha=0.6,
              label=f"{res['settings']['patch_kpc']:g} kpc patches ({int(ok.sum())}; {int((~ok).sum())} without SFR)")
    oka = a["Sigma_SFR"] > 0
    ax.loglog(a["Sigma_gas"][oka], a["Sigma_SFR"][oka], "s-", ms=4, color="C3", label="annuli")
    pb = res.get("patch_bins")
    if pb is not None and pb["Sigma_gas"].size:
        okb = pb["Sigma_SFR"] > 0
        ax.loglog(pb["Sigma_gas"][okb], pb["Sigma_SFR"][okb], "D-", ms=4, color="C2",
                  label="patch means per 0.2 dex of $\\Sigma_{\\rm gas}$ (zeros included)")
    for fit, col in ((res["fit_patches"], "C0"), (res["fit_annuli"], "C3")):
        if math.isfinite(fit["slope"]):
            ax.loglog(g, 10.0 ** fit["log_amplitude"] * g ** fit["slope"], "--", color=col, lw=1,
                      label=f"fit: N = {fit['slope']:.2f} $\\pm$ {fit['slope_err']:.2f}")
    ax.set_xlabel(r"$\Sigma_{\rm gas}$ [M$_\odot$ pc$^{-2}$]")
    ax.set_ylabel(r"$\Sigma_{\rm SFR}$ [M$_\odot$ yr$^{-1}$ kpc$^{-2}$]")
    ax.set_title(Path(source).name, fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    _save_figure(fig, path)


def ks_command(args: argparse.Namespace) -> int:
    """Run ``eunha analyse ks``: the table to --output (or stdout), the figure to --plot.  Returns 0."""
    _check_targets(args.plot, args.output)
    snap = DiscSnapshot(args.snapshot)
    res = ks_measure(snap, args.patch_kpc, args.annuli_kpc, args.annulus_width, args.radius_kpc, args.height_kpc,
                     args.age_Myr, args.sfr_from, args.gas_threshold, args.centre, args.align)
    table = format_ks_table(res, str(args.snapshot), snap)
    if args.output:
        _write_text(args.output, table)
        for name in ("patches", "annuli"):
            log.info("ks %s", _fit_line(name, res[f"fit_{name}"])[2:])
    else:
        sys.stdout.write(table)
    if args.plot:
        _plot_ks(args.plot, res, str(args.snapshot))
    return 0


# --------------------------------------------------------------------------------------------- phase


def add_phase_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``eunha analyse phase``."""
    parser.add_argument("snapshot", help="HDF5 snapshot")
    parser.add_argument("--bins", type=int, nargs="+", default=[100], metavar="N",
                        help="bins in log n_H and log T (one number for both, or two) (100)")
    parser.add_argument("--nH-range", type=float, nargs=2, default=None, metavar=("LO", "HI"),
                        help="log10 n_H [cm^-3] range (default: the data's)")
    parser.add_argument("--T-range", type=float, nargs=2, default=None, metavar=("LO", "HI"),
                        help="log10 T [K] range (default: the data's)")
    _temperature_args(parser)
    parser.add_argument("--no-equilibrium", action="store_true", help="do not draw the tables' T_eq(n_H)")
    parser.add_argument("--plot", default=None, metavar="PNG", help="write the phase-diagram figure")
    parser.add_argument("--output", default=None, metavar="TXT", help="write the table here (else to stdout)")


def _temperature_args(parser) -> None:
    parser.add_argument("--mu", type=float, default=None,
                        help="mean molecular weight for T (default: the cooling tables' for cloudy_tables runs, "
                             f"else {DEFAULT_MU:g}; 1.22 for neutral gas)")
    parser.add_argument("--tables-dir", default=None,
                        help="directory of the CLOUDY tables (default: the run's Cooling:tables_dir, "
                             "$EUNHA_DATA_DIR, the user data directory)")


def equilibrium_curve(tables, cp, log_nH, redshift, Z_over_Zsun) -> list[tuple[float, list[float], bool]]:
    """[(log10 n_H, [T_eq ...] in K, UV-exposed)] at each ``log_nH`` inside the tables' range: the roots of the
    net rate (:meth:`eunha.cooling.tables.CoolingTables.equilibrium_temperatures`) with the run's exposure rule
    (:func:`eunha.cooling.tables.uv_exposed`)."""
    from ..cooling.tables import uv_exposed

    out = []
    for x in np.asarray(log_nH, dtype=np.float64):
        n = 10.0**x
        if not tables.nH_min <= n <= tables.nH_max:
            continue
        exposed = bool(np.asarray(uv_exposed(n, redshift, cp["z_re"], cp["threshold"])).ravel()[0])
        out.append((float(x), tables.equilibrium_temperatures(n, Z_over_Zsun, redshift, exposed), exposed))
    return out


def phase_measure(snap: DiscSnapshot, bins=(100,), nH_range=None, T_range=None, mu=None, tables_dir=None,
                  equilibrium=True) -> dict:
    """Mass-weighted histogram of (log10 n_H [cm^-3], log10 T [K]) of the gas [Msun per bin] and, with the
    tables found, T_eq(n_H) at the snapshot's redshift."""
    gas = snap.require_gas()
    st = snap.gas_state(mu, tables_dir)
    bins = list(bins) if np.ndim(bins) else [int(bins)]
    if len(bins) not in (1, 2) or min(bins) < 1:
        raise ValueError(f"--bins takes one or two positive numbers, got {bins}")
    bins = bins * 2 if len(bins) == 1 else bins
    ok = (st["n_H"] > 0) & (st["T"] > 0)
    if not np.all(ok):
        log.warning("%s: %d gas particles with n_H or T <= 0 left out", snap.path, int((~ok).sum()))
    x, y = np.log10(st["n_H"][ok]), np.log10(st["T"][ok])
    ranges = None
    if nH_range is not None or T_range is not None:
        auto = [(float(v.min()) - 1e-6, float(v.max()) + 1e-6) for v in (x, y)]
        ranges = [tuple(nH_range) if nH_range is not None else auto[0], tuple(T_range) if T_range is not None
                  else auto[1]]
    H, xe, ye = da.phase_histogram(x, y, gas["mass"][ok], bins, ranges)
    teq, teq_note = [], ""
    if equilibrium:
        tables, cp = st["tables"], st["cooling"]
        if tables is None:
            teq_note = "no T_eq curve: cooling tables not found"
        else:
            Zr = float(np.average(gas["Z"], weights=gas["mass"])) / cp["Z_sun"] if "Z" in gas else 0.0
            grid = np.linspace(xe[0], xe[-1], 61)
            teq = equilibrium_curve(tables, cp, grid, snap.redshift, Zr)
            teq_note = (f"T_eq(n_H): heating = cooling of the tables at z = {snap.redshift:.4g}, Z = {Zr:.4g} Z_sun "
                        f"(mass-weighted mean), UV exposure by the run's rule (z_re = {cp['z_re']:g}, shielding "
                        f"above n_H = {cp['threshold']} cm^-3)")
    return {"H": H, "nH_edges": xe, "T_edges": ye, "mass_total": float(gas["mass"].sum()),
            "mass_binned": float(H.sum()), "source": st["source"], "teq": teq, "teq_note": teq_note}


def format_phase_table(res: dict, source: str, snap: DiscSnapshot) -> str:
    H, xe, ye = res["H"], res["nH_edges"], res["T_edges"]
    lines = [f"# n_H-T phase diagram of {source} (t = {snap.time:.6g} internal, z = {snap.redshift:.4g})",
             f"# {res['source']}; n_H = X rho / m_H",
             (f"# gas mass {res['mass_total']:.6e} Msun, in the bins {res['mass_binned']:.6e} Msun; "
              f"{H.shape[0]} x {H.shape[1]} bins of {xe[1] - xe[0]:.4g} x {ye[1] - ye[0]:.4g} dex"),
             f"# {res['teq_note']}" if res["teq_note"] else "# no T_eq curve (--no-equilibrium)"]
    for x, roots, exposed in res["teq"]:
        lines.append(f"# T_eq log_nH {x:.4f} {'exposed' if exposed else 'shielded'} log_T "
                     + (" ".join(f"{math.log10(t):.4f}" for t in roots) if roots else "none"))
    lines.append("# non-empty bins: log_nH_lo log_nH_hi log_T_lo log_T_hi mass_Msun mass_fraction")
    tot = H.sum()
    for i, j in zip(*np.nonzero(H > 0)):
        lines.append(f"{xe[i]:.5f} {xe[i + 1]:.5f} {ye[j]:.5f} {ye[j + 1]:.5f} {H[i, j]:.6e} {H[i, j] / tot:.6e}")
    return "\n".join(lines) + "\n"


def _plot_phase(path, res, source) -> None:
    from matplotlib.colors import LogNorm

    plt = _pyplot()
    H, xe, ye = res["H"], res["nH_edges"], res["T_edges"]
    fig, ax = plt.subplots(figsize=(6, 4.8))
    Hm = np.ma.masked_less_equal(H.T, 0)
    if Hm.count():
        im = ax.pcolormesh(xe, ye, Hm, norm=LogNorm(vmin=Hm.min(), vmax=Hm.max()), cmap="viridis")
        fig.colorbar(im, ax=ax, label=r"gas mass per bin [M$_\odot$]")
    pts = [(x, math.log10(t)) for x, roots, _ in res["teq"] for t in roots]
    if pts:
        px, py = zip(*pts)
        ax.plot(px, py, "r.", ms=4, label=r"$T_{\rm eq}$ (cooling tables)")
        ax.legend(fontsize=8, loc="upper right")
    ax.set_xlim(xe[0], xe[-1])
    ylo, yhi = ye[0], ye[-1]
    if pts:  # show the equilibrium curve too
        ylo, yhi = min(ylo, min(py) - 0.2), max(yhi, max(py) + 0.2)
    ax.set_ylim(ylo, yhi)
    ax.set_xlabel(r"log$_{10}$ n$_{\rm H}$ [cm$^{-3}$]")
    ax.set_ylabel(r"log$_{10}$ T [K]")
    ax.set_title(Path(source).name, fontsize=9)
    fig.tight_layout()
    _save_figure(fig, path)


def phase_command(args: argparse.Namespace) -> int:
    """Run ``eunha analyse phase``.  Returns 0."""
    _check_targets(args.plot, args.output)
    snap = DiscSnapshot(args.snapshot)
    res = phase_measure(snap, args.bins, args.nH_range, args.T_range, args.mu, args.tables_dir,
                        not args.no_equilibrium)
    table = format_phase_table(res, str(args.snapshot), snap)
    if args.output:
        _write_text(args.output, table)
        log.info("phase: %s; %s", res["source"], res["teq_note"])
    else:
        sys.stdout.write(table)
    if args.plot:
        _plot_phase(args.plot, res, str(args.snapshot))
    return 0


# --------------------------------------------------------------------------------------------- map


def add_map_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``eunha analyse map``."""
    parser.add_argument("snapshot", help="HDF5 snapshot")
    parser.add_argument("--quantity", choices=["surface_density", "temperature"], default="surface_density",
                        help="surface_density [Msun pc^-2] or density-weighted temperature [K] (gas only)")
    parser.add_argument("--projection", choices=["face-on", "edge-on", "both"], default="both")
    parser.add_argument("--width-kpc", type=float, default=30.0, help="side of the square map [kpc] (30)")
    parser.add_argument("--pixels", type=int, default=256, help="pixels per side (256)")
    parser.add_argument("--species", choices=["gas", "stars"], default="gas")
    parser.add_argument("--star-neighbours", type=int, default=32,
                        help="stars' h = distance to this nearest star, itself included (32)")
    _centre_arg(parser)
    _temperature_args(parser)
    parser.add_argument("--plot", default=None, metavar="PNG", help="write the map figure")
    parser.add_argument("--output", default=None, metavar="NPZ|TXT",
                        help="write the maps: .npz (arrays and metadata) or text (one block per projection)")


def star_smoothing_lengths(pos, k: int) -> np.ndarray:
    """Distance to the k-th nearest star (itself included) [same unit as pos]: the stars' kNN h."""
    from scipy.spatial import cKDTree

    n = pos.shape[0]
    k = int(min(max(k, 2), n))
    if n < 2:
        raise ValueError("a stellar map needs at least two star particles for their smoothing lengths")
    d, _ = cKDTree(pos).query(pos, k=k)
    return np.asarray(d[:, -1], dtype=np.float64)


def map_measure(snap: DiscSnapshot, quantity="surface_density", projection="both", width_kpc=30.0, pixels=256,
                species="gas", star_neighbours=32, centre=None, align=False, mu=None, tables_dir=None) -> dict:
    """SPH-kernel projected maps (module docstrings): ``{"maps": {"face-on": (nx, ny) array, ...}, "extent",
    "unit", ...}``; index [i, j] is x_i (first map axis), y_j or z_j (second)."""
    if not width_kpc > 0:
        raise ValueError(f"--width-kpc must be positive, got {width_kpc}")
    if int(pixels) < 1:
        raise ValueError(f"--pixels must be >= 1, got {pixels}")
    if species == "gas":
        part = snap.require_gas()
        if "h" not in part:
            raise ValueError(f"{snap.path}: PartType0 has no SmoothingLength dataset")
        h, h_note = part["h"], "gas SmoothingLength"
    elif species == "stars":
        if quantity == "temperature":
            raise ValueError("temperature maps are of the gas (--species gas)")
        part = snap.stars
        if part is None:
            raise ValueError(f"{snap.path}: the snapshot holds no star particles (PartType4)")
        h = star_smoothing_lengths(part["pos"], star_neighbours)
        h_note = f"stars: h = distance to the {star_neighbours}-th nearest star"
    else:
        raise ValueError(f"unknown species {species}")
    c, R = snap.frame(centre, align)
    x = (part["pos"] - c) @ R.T
    m = part["mass"]
    if quantity == "temperature":
        st = snap.gas_state(mu, tables_dir)
        weights = np.stack([m, m * st["T"]])
        unit, t_source = "K", st["source"]
    elif quantity == "surface_density":
        weights, unit, t_source = m, "Msun pc^-2", ""
    else:
        raise ValueError(f"unknown quantity {quantity}")
    half = 0.5 * width_kpc
    extent = (-half, half, -half, half)
    views = {"face-on": (0, 1), "edge-on": (0, 2)}
    chosen = list(views) if projection == "both" else [projection]
    maps, mass_in = {}, {}
    for v in chosen:
        i, j = views[v]
        out = da.sph_project(x[:, i], x[:, j], h, weights, extent, int(pixels))
        if quantity == "temperature":
            with np.errstate(invalid="ignore", divide="ignore"):
                maps[v] = np.where(out[0] > 0, out[1] / out[0], np.nan)
        else:
            maps[v] = out[0] / 1e6  # Msun kpc^-2 -> Msun pc^-2
        dA = (width_kpc / int(pixels)) ** 2
        mass_in[v] = float(out[0].sum() * dA)
    return {"maps": maps, "extent": extent, "unit": unit, "quantity": quantity, "species": species,
            "centre": c, "rotation": R, "h_note": h_note, "t_source": t_source, "mass_in_map": mass_in,
            "mass_total": float(m.sum()), "pixels": int(pixels), "width_kpc": float(width_kpc)}


def _write_map(path, res, source) -> None:
    out = Path(path)
    if out.suffix.lower() == ".npz":
        from ..io.atomic import atomic_file_write

        arrays = {k.replace("-", "_"): v for k, v in res["maps"].items()}
        atomic_file_write(out, lambda tmp: np.savez_compressed(
            tmp, **arrays, extent_kpc=np.asarray(res["extent"]), centre_kpc=res["centre"], rotation=res["rotation"],
            unit=res["unit"], quantity=res["quantity"], species=res["species"], source=str(source)), suffix=".npz")
        return
    lines = [f"# {res['quantity']} map of {res['species']} [{res['unit']}] from {source}",
             (f"# {res['pixels']} x {res['pixels']} pixels over {res['width_kpc']:g} kpc, centre "
              f"{' '.join(f'{v:.5f}' for v in res['centre'])} kpc; SPH cubic-spline projection ({res['h_note']})"),
             "# each block: row j = second axis (y face-on, z edge-on) from -width/2 up, column i = x; nan: no gas"]
    if res["t_source"]:
        lines.append(f"# {res['t_source']}; T = sum(m T W) / sum(m W)")
    for v, m in res["maps"].items():
        lines.append(f"# projection {v}")
        lines.extend(" ".join(f"{val:.6e}" for val in row) for row in m.T)
    _write_text(out, "\n".join(lines) + "\n")


def _plot_map(path, res, source) -> None:
    from matplotlib.colors import LogNorm

    plt = _pyplot()
    views = list(res["maps"])
    fig, axes = plt.subplots(1, len(views), figsize=(5.2 * len(views), 4.6), squeeze=False)
    lab = {"surface_density": r"$\Sigma$ [M$_\odot$ pc$^{-2}$]", "temperature": "T [K]"}[res["quantity"]]
    for ax, v in zip(axes[0], views):
        m = res["maps"][v]
        good = m[np.isfinite(m) & (m > 0)]
        norm = LogNorm(vmin=max(good.min(), good.max() * 1e-5), vmax=good.max()) if good.size else None
        im = ax.imshow(np.ma.masked_invalid(m.T), origin="lower", extent=res["extent"], norm=norm,
                       cmap="inferno" if res["quantity"] == "surface_density" else "coolwarm")
        fig.colorbar(im, ax=ax, label=lab)
        ax.set_xlabel("x [kpc]")
        ax.set_ylabel("y [kpc]" if v == "face-on" else "z [kpc]")
        ax.set_title(f"{res['species']} {v}", fontsize=9)
    fig.suptitle(Path(source).name, fontsize=9)
    fig.tight_layout()
    _save_figure(fig, path)


def map_command(args: argparse.Namespace) -> int:
    """Run ``eunha analyse map``: a one-line summary per projection on stdout, the maps to --output, the
    figure to --plot.  Returns 0."""
    _check_targets(args.plot, args.output)
    snap = DiscSnapshot(args.snapshot)
    res = map_measure(snap, args.quantity, args.projection, args.width_kpc, args.pixels, args.species,
                      args.star_neighbours, args.centre, args.align, args.mu, args.tables_dir)
    for v, m in res["maps"].items():
        good = m[np.isfinite(m)]
        log.info("%s %s %s: %dx%d pixels, %s %s; mass in map %.6e of %.6e Msun", res["species"], res["quantity"],
                 v, m.shape[0], m.shape[1], f"min {good.min():.4g} max {good.max():.4g}" if good.size else "empty",
                 res["unit"], res["mass_in_map"][v], res["mass_total"])
    if args.output:
        _write_map(args.output, res, args.snapshot)
    if args.plot:
        _plot_map(args.plot, res, str(args.snapshot))
    return 0
