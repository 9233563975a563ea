"""External (fixed, analytic) gravitational potentials, added to the self-gravity.

Each potential is a small frozen dataclass with ``accelerations(positions, G)`` and
``potential(positions, G)``; :data:`EXTERNAL_POTENTIALS` maps the ``type`` key of the parameter
file (``Gravity: {external: [{type: hernquist, mass: ..., scale_length: ...}]}``) to the class,
so adding a model is one class and one registry entry.  Positions are (N, 3) float64 in the
same (physical, for isolated runs) length units as the parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

__all__ = [
    "EXTERNAL_POTENTIALS",
    "Hernquist",
    "external_accelerations",
    "external_potential",
    "make_external",
]


@njit(cache=True, parallel=True)
def _hernquist_kernel(pos, cx, cy, cz, GM, a, acc, pot):
    for i in prange(pos.shape[0]):
        dx = pos[i, 0] - cx
        dy = pos[i, 1] - cy
        dz = pos[i, 2] - cz
        r = math.sqrt(dx * dx + dy * dy + dz * dz)
        ra = r + a
        pot[i] = -GM / ra
        if r > 0.0:
            f = -GM / (r * ra * ra)
            acc[i, 0] = f * dx
            acc[i, 1] = f * dy
            acc[i, 2] = f * dz
        else:
            acc[i, 0] = 0.0
            acc[i, 1] = 0.0
            acc[i, 2] = 0.0


@dataclass(frozen=True)
class Hernquist:
    """Hernquist (1990) sphere: ``rho = M a / (2 pi r (r + a)^3)``.

    ``Phi(r) = -G M / (r + a)``, ``a(x) = -G M (x - x_0) / (r (r + a)^2)``,
    ``M(<r) = M r^2 / (r + a)^2``.  At the centre the acceleration is set to zero.

    Parameters
    ----------
    mass : float
        Total mass ``M`` (internal mass units).
    scale_length : float
        Scale radius ``a`` (> 0, internal length units).
    center : tuple of 3 floats
        Position of the centre ``x_0``.
    """

    mass: float
    scale_length: float
    center: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        if not self.scale_length > 0:
            raise ValueError("Hernquist scale_length must be > 0")
        if self.mass < 0:
            raise ValueError("Hernquist mass must be >= 0")

    def _eval(self, positions, G):
        pos = np.ascontiguousarray(positions, dtype=np.float64)
        acc = np.empty_like(pos)
        pot = np.empty(pos.shape[0])
        c = np.asarray(self.center, dtype=np.float64)
        _hernquist_kernel(
            pos,
            float(c[0]),
            float(c[1]),
            float(c[2]),
            float(G * self.mass),
            float(self.scale_length),
            acc,
            pot,
        )
        return acc, pot

    def accelerations(self, positions, G=1.0):
        """(N, 3) accelerations ``-grad Phi``."""
        return self._eval(positions, G)[0]

    def potential(self, positions, G=1.0):
        """(N,) potential ``Phi``."""
        return self._eval(positions, G)[1]

    def enclosed_mass(self, r):
        """``M(<r) = M r^2 / (r + a)^2``."""
        r = np.asarray(r, dtype=np.float64)
        return self.mass * r * r / (r + self.scale_length) ** 2

    def density(self, r):
        """``rho(r) = M a / (2 pi r (r + a)^3)``."""
        r = np.asarray(r, dtype=np.float64)
        a = self.scale_length
        return self.mass * a / (2.0 * np.pi * r * (r + a) ** 3)


#: ``type`` name -> class; the class is built from the remaining keys of the entry.
EXTERNAL_POTENTIALS = {"hernquist": Hernquist}


def make_external(specs):
    """Build external potentials from parameter-file entries.

    Parameters
    ----------
    specs : iterable of dict or potential objects
        E.g. ``[{"type": "hernquist", "mass": 1.0, "scale_length": 0.1}]``.

    Returns
    -------
    list of potential objects
    """
    out = []
    for s in specs or ():
        if isinstance(s, dict):
            d = dict(s)
            kind = d.pop("type")
            try:
                cls = EXTERNAL_POTENTIALS[kind]
            except KeyError:
                raise ValueError(
                    f"unknown external potential {kind!r}; known: {sorted(EXTERNAL_POTENTIALS)}"
                ) from None
            if "center" in d:
                d["center"] = tuple(float(v) for v in d["center"])
            out.append(cls(**d))
        else:
            out.append(s)
    return out


def external_accelerations(positions, potentials, G=1.0):
    """Sum of the accelerations of several external potentials ((N, 3) float64)."""
    pos = np.ascontiguousarray(positions, dtype=np.float64)
    acc = np.zeros_like(pos)
    for p in make_external(potentials):
        acc += p.accelerations(pos, G)
    return acc


def external_potential(positions, potentials, G=1.0):
    """Sum of the potentials of several external potentials ((N,) float64)."""
    pos = np.ascontiguousarray(positions, dtype=np.float64)
    pot = np.zeros(pos.shape[0])
    for p in make_external(potentials):
        pot += p.potential(pos, G)
    return pot
