"""Built-in problem ``gresho``: the Gresho-Chan (1990) triangular vortex, a standard test of viscosity switches.

A 2D periodic unit square of uniform density rho_0 = 1 in which a vortex centred at (1/2, 1/2) is held in
equilibrium by its pressure gradient (Liska & Wendroff 2003; Springel 2010; Hopkins 2015), gamma = 5/3:

    v_phi(r) = 5 r                  P(r) = P_0 + 12.5 r^2                                   r < 0.2
             = 2 - 5 r                     = P_0 + 12.5 r^2 + 4 - 20 r + 4 ln(5 r)          0.2 <= r < 0.4
             = 0                           = P_0 - 2 + 4 ln 2                                r >= 0.4

with P_0 = 5 (Mach number of the peak, v = 1, about 0.3).  The solution is stationary, so every change of the
azimuthal velocity profile is numerical: viscosity acting on the shear (without a switch), noise.  Particles
lie on a cell-centred square lattice of ``particles_per_side``^2 equal masses; each gets v_phi(r) and the
entropy A = P(r) / rho_0^gamma of its radius.  The measure (:mod:`eunha.analysis.gresho`) is the L1 error of the
binned azimuthal velocity against v_phi(r) for r < 0.5.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

import numpy as np
from pydantic import Field

from ..config.section import _Section
from .base import Problem

if TYPE_CHECKING:  # pragma: no cover
    from ..config.schema import Parameters
    from ..particles import ParticleSet

__all__ = ["GreshoICs", "make_gresho", "gresho_velocity", "gresho_pressure", "PROBLEM"]


class GreshoICs(_Section):
    """Built-in Gresho-Chan vortex in a 2D periodic unit square (module docstring)."""

    type: Literal["gresho"] = "gresho"
    particles_per_side: int = Field(64, ge=8, le=4096, description="Lattice particles per side of the unit square.")
    density: float = Field(1.0, gt=0, description="Uniform density rho_0.")
    pressure_offset: float = Field(5.0, gt=0, description="P_0 of the pressure profile (P_0 = 5: peak Mach ~0.3).")


def gresho_velocity(r):
    """Azimuthal velocity v_phi(r) of the vortex."""
    r = np.asarray(r, dtype=np.float64)
    return np.where(r < 0.2, 5.0 * r, np.where(r < 0.4, 2.0 - 5.0 * r, 0.0))


def gresho_pressure(r, p0: float = 5.0):
    """Pressure P(r) of the vortex (for rho_0 = 1; it scales with rho_0 as v_phi^2 does)."""
    r = np.asarray(r, dtype=np.float64)
    with np.errstate(divide="ignore"):
        mid = p0 + 12.5 * r**2 + 4.0 - 20.0 * r + 4.0 * np.log(np.maximum(5.0 * r, 1e-300))
    return np.where(r < 0.2, p0 + 12.5 * r**2, np.where(r < 0.4, mid, p0 - 2.0 + 4.0 * np.log(2.0)))


def make_gresho(params: Parameters) -> dict[str, ParticleSet]:
    from ..particles import ParticleSet

    ic: GreshoICs = params.InitialConditions
    gamma = params.Hydro.gamma
    n = int(ic.particles_per_side)
    grid = (np.arange(n) + 0.5) / n
    x, y = np.meshgrid(grid, grid, indexing="ij")
    pos = np.zeros((n * n, 3))
    pos[:, 0], pos[:, 1] = x.ravel(), y.ravel()
    dx, dy = pos[:, 0] - 0.5, pos[:, 1] - 0.5
    r = np.hypot(dx, dy)
    vphi = gresho_velocity(r)
    with np.errstate(invalid="ignore", divide="ignore"):
        ex, ey = np.where(r > 0, -dy / r, 0.0), np.where(r > 0, dx / r, 0.0)
    rho = ic.density
    vel = np.zeros_like(pos)
    vel[:, 0], vel[:, 1] = vphi * ex, vphi * ey
    # the pressure profile for rho_0: P = rho_0 (P(r; P_0 / rho_0))
    P = rho * gresho_pressure(r, ic.pressure_offset / rho)
    gas = ParticleSet.from_arrays("gas", pos=pos, vel=vel, mass=np.full(n * n, rho / (n * n)),
                                  ids=np.arange(1, n * n + 1, dtype=np.int64))
    gas.set("entropy", P / rho**gamma)
    return {"gas": gas}


def particle_counts(params: Parameters) -> dict[str, int]:
    return {"gas": params.InitialConditions.particles_per_side ** 2}


def check_parameters(params: Parameters) -> None:
    if params.Run.dimension != 2:
        raise ValueError("InitialConditions.type gresho is a 2D problem (Run.dimension: 2)")
    if not params.Run.periodic:
        raise ValueError("InitialConditions.type gresho needs Run.periodic = true")
    box = params.Run.box_vector()
    if abs(box[0] - 1.0) > 1e-12 or abs(box[1] - 1.0) > 1e-12:
        raise ValueError(f"InitialConditions.type gresho needs a unit square (Run.box_size 1), got {box[:2]}")


PROBLEM = Problem(
    name="gresho",
    parameters=GreshoICs,
    build=make_gresho,
    particle_counts=particle_counts,
    check_parameters=check_parameters,
)
