"""Built-in Kelvin-Helmholtz shear layers (paper section 6.2, eq. 35, Figure 3; McNally, Lyra & Passy 2012).

Two set-ups (``InitialConditions: {type: kelvin_helmholtz, setup: mcnally | paper}``), in 2D or 3D (``Run.dimension``;
in 3D the set-up is extruded along z), both periodic with a dense band ``1/4 <= Y < 3/4`` (``Y = y / L_y``)
between two light half-bands:

``mcnally`` (McNally, Lyra & Passy 2012, ApJS 201, 18, eq. 1), in the unit square (cube):
    rho(Y) = rho1 - rho_m e^{(Y-1/4)/L}   for 0   <= Y < 1/4,
             rho2 + rho_m e^{(1/4-Y)/L}   for 1/4 <= Y < 1/2,
             rho2 + rho_m e^{(Y-3/4)/L}   for 1/2 <= Y < 3/4,
             rho1 - rho_m e^{(3/4-Y)/L}   for 3/4 <= Y < 1,
    rho_m = (rho1 - rho2)/2, and v_x(Y) the same with (U1, U2, U_m = (U1 - U2)/2); rho1 = 1, rho2 = 2, L = 0.025,
    U1 = 0.5, U2 = -0.5, P = 2.5, gamma = 5/3, seed v_y = 0.01 sin(4 pi x).  McNally's convention, kept here: the
    light outer gas moves at U1 = +0.5 and the dense central band at U2 = -0.5 (v_x = 0 and rho = 1.5 at the
    interfaces Y = 1/4, 3/4).  Their comparison time is t = 2.

``paper`` (paper section 6.2): a periodic box of side L_box (1 kpc; internal units from ``Units``), the central
    region |Y - 1/2| < 1/4 at rho = 2 rho_c, T = 50 000 K and v_x = +0.5 V_s, the outer region at rho_c,
    T = 100 000 K (pressure equilibrium) and v_x = -0.5 V_s, rho_c = 7.22e7 Msun/kpc^3, V_s = 8.8 km/s, sharp
    interfaces, and the perturbation of eq. 35 (Springel 2010):
    v_y = w0 V_s sin(4 pi X) [exp(-(Y-1/4)^2/(2 sigma^2)) + exp(-(Y-3/4)^2/(2 sigma^2))], w0 = 0.1,
    sigma = 0.05/sqrt(2), X = x/L_box.  Assumed (the paper does not say): mean molecular weight mu = 0.59
    (ionised primordial gas; it sets only the sound speed, c_s = 34 km/s in the dense gas) and gamma = 5/3.
    The paper's Figure 3 shows t = 0.25, 0.75, 1.25 T_s with T_s = 55.52 Myr (:data:`PAPER_T_S_MYR`), which is
    L_box / (2 V_s) = 55.56 Myr (half the box crossed at the shear speed); the linear KH growth time
    (rho1 + rho2)/sqrt(rho1 rho2) lambda/|dv| of the lambda = L_box/2 mode is 2.12 T_s.

Particles (equal masses).  The dense and the light layer each hold a lattice (square in 2D, cubic in 3D) of its
own spacing, ``a_dense = 1 / n_dense`` (box units) and ``a_light = a_dense (rho_dense/rho_light)^(1/d)``, each
filling its layer: ``n_x = round(L_x / a)`` (``n_z`` likewise in 3D) particles per row, and rows stacked in y.  The
rows are placed by mass: with the column mass mu(y) = int_0^y rho dy' (per unit area), each row carries
``m n_x n_z / (L_x L_z)`` of it and sits at the centre of its mass interval, y = mu^{-1}(mu_row): the y spacing is
stretched so that the column mass per unit y follows rho(y) (McNally's smooth profile as well as the paper's
step).  The number of rows of each layer is the one closest to its mass at the nominal particle mass
rho_dense a_dense^d; the particle mass is then total mass / N, and the dense block is centred on Y = 1/2, so the
seams of the two lattices lie within half a row of Y = 1/4 and 3/4.

Thermal state: ``pressure_from: sph`` (default) sets u_i = P / ((gamma - 1) rho_SPH,i), with rho_SPH the
project's SPH density of the initial particles (:class:`eunha.hydro.entropy_sph.scheme.EntropySPH`, the run's
``Hydro.n_ngb``), so that the SPH pressure is uniform at t = 0 to round-off; ``analytic`` uses rho(y_i) (the
set-up of a grid code; SPH then starts with a pressure blip at the seams).  Velocities are the analytic profiles
at the particle positions (exact).

Measured realisation of the density (SPH density / rho(y_i) - 1, 2D, cubic spline, tests/unit/test_kelvin_helmholtz.py):
``mcnally`` with Hydro.n_ngb = 20: n_dense = 64: max |error| 0.73% for particles farther than 0.05 (2 L) from the
interfaces Y = 1/4, 3/4, 1.75% everywhere (at the interfaces, where the SPH kernel smooths the steep part of the
profile); n_dense = 128: 0.35% beyond 0.05, 0.78% beyond 0.02, 1.14% everywhere; on the plateaus the lattice
bias of the estimate is +0.15%.  With n_ngb = 32 the smoothing is wider: 1.6% / 3.6% (64), 0.77% / 1.2% (128).
``paper`` (a step; n_ngb = 20): 0.16% farther than 0.05 from the steps at n_dense = 64 and 128 (0.98% / 0.16%
beyond 0.02); within ~ 2 h of a step the SPH density is the smoothed step (up to 25% off the step function).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Literal

import numpy as np
from pydantic import Field

from ..config.section import _Section
from .base import Problem

if TYPE_CHECKING:  # pragma: no cover
    from ..config.schema import Parameters
    from ..particles import ParticleSet

__all__ = [
    "PAPER_T_S_MYR",
    "PROBLEM",
    "KHProfile",
    "KelvinHelmholtzICs",
    "lattice_layout",
    "make_kelvin_helmholtz",
    "paper_time_scale",
    "profile",
]

#: T_s of the paper's Figure 3 (Myr); L_box / (2 V_s) = 55.56 Myr for 1 kpc and 8.8 km/s
PAPER_T_S_MYR = 55.52


class KelvinHelmholtzICs(_Section):
    """Built-in Kelvin-Helmholtz shear layers (paper section 6.2 or McNally et al. 2012), 2D or 3D, periodic.

    Equal-mass particles on two lattices (dense and light layer, spacing ratio (rho_dense/rho_light)^(1/d)) whose
    rows are stretched in y to follow the density profile.  ``setup: mcnally`` uses rho1, rho2, U1, U2,
    smoothing_length, pressure, seed_amplitude (box units); ``setup: paper`` uses the fields ending in the
    physical units they are given in, converted with ``Units``.
    """

    type: Literal["kelvin_helmholtz"] = "kelvin_helmholtz"
    setup: Literal["mcnally", "paper"] = Field(
        "mcnally", description="mcnally: McNally et al. (2012) smooth profile in the unit box; paper: the paper's "
        "section 6.2 (eq. 35) in a box of L_box (kpc, Msun, km/s via Units).")
    n_dense: int = Field(128, ge=8, le=4096, description="Particles per box length in the dense layer (128: "
                         "128^2 per box area of dense gas in 2D).")
    pressure_from: Literal["sph", "analytic"] = Field(
        "sph", description="sph: u from the SPH density of the initial particles (uniform SPH pressure at t = 0); "
        "analytic: u from the analytic rho(y).")
    # mcnally
    rho1: float = Field(1.0, gt=0, description="mcnally: density of the outer (light) gas.")
    rho2: float = Field(2.0, gt=0, description="mcnally: density of the central (dense) band.")
    U1: float = Field(0.5, description="mcnally: x-velocity of the outer gas.")
    U2: float = Field(-0.5, description="mcnally: x-velocity of the central band.")
    smoothing_length: float = Field(0.025, gt=0, le=0.1, description="mcnally: L of the exponential profiles.")
    pressure: float = Field(2.5, gt=0, description="mcnally: uniform pressure.")
    seed_amplitude: float = Field(0.01, ge=0, description="mcnally: v_y = seed_amplitude sin(4 pi x).")
    # paper
    density_Msun_kpc3: float = Field(7.22e7, gt=0, description="paper: rho_c of the outer gas (Msun/kpc^3); the "
                                     "central region has density_ratio rho_c.")
    density_ratio: float = Field(2.0, gt=1, description="paper: central / outer density.")
    shear_velocity_km_s: float = Field(8.8, gt=0, description="paper: V_s (km/s); v_x = +0.5 V_s in the central "
                                       "region, -0.5 V_s outside.")
    temperature_dense_K: float = Field(5.0e4, gt=0, description="paper: temperature of the central region (K); "
                                       "the outer gas is density_ratio times hotter.")
    mean_molecular_weight: float = Field(0.59, gt=0, description="paper: mu for the temperatures (not given by "
                                         "the paper; 0.59: ionised primordial gas).")
    w0: float = Field(0.1, ge=0, description="paper: omega_0 of eq. 35 (v_y amplitude / V_s).")
    sigma: float = Field(0.05 / math.sqrt(2.0), gt=0, description="paper: sigma of eq. 35 (box units).")


class KHProfile:
    """The analytic set-up in box units Y = y / L_y: density, x-velocity, seed v_y and pressure (internal units)."""

    def __init__(self, ic: KelvinHelmholtzICs, params: Parameters):
        from ..constants import (
            KM_CM,
            KPC_CM,
            SOLAR_MASS_G,
            specific_energy_from_temperature,
            unit_triplet,
        )

        self.setup = ic.setup
        self.gamma = float(params.Hydro.gamma)
        self.box = np.asarray(params.Run.box_vector(), dtype=np.float64)
        if ic.setup == "mcnally":
            self.rho_light, self.rho_dense = float(ic.rho1), float(ic.rho2)
            self.v_light, self.v_dense = float(ic.U1), float(ic.U2)
            self.L = float(ic.smoothing_length)
            self.P = float(ic.pressure)
            self.seed = float(ic.seed_amplitude)
            self.V_s = abs(self.v_light - self.v_dense)
        else:
            length, mass, velocity = unit_triplet(params.Units)
            rho_c = ic.density_Msun_kpc3 * SOLAR_MASS_G / KPC_CM**3 * length**3 / mass
            self.V_s = ic.shear_velocity_km_s * KM_CM / velocity
            self.rho_light, self.rho_dense = rho_c, ic.density_ratio * rho_c
            self.v_light, self.v_dense = -0.5 * self.V_s, 0.5 * self.V_s
            u_dense = specific_energy_from_temperature(ic.temperature_dense_K, ic.mean_molecular_weight, self.gamma,
                                                       params.Units)
            self.P = (self.gamma - 1.0) * self.rho_dense * u_dense
            self.seed = ic.w0 * self.V_s
            self.sigma = float(ic.sigma)

    # -- the profiles --------------------------------------------------------------------------------------
    def _mcnally(self, Y, a1, a2):
        am = 0.5 * (a1 - a2)
        L = self.L
        Y = np.mod(Y, 1.0)
        return np.select(
            [Y < 0.25, Y < 0.5, Y < 0.75],
            [a1 - am * np.exp((Y - 0.25) / L), a2 + am * np.exp((0.25 - Y) / L), a2 + am * np.exp((Y - 0.75) / L)],
            a1 - am * np.exp((0.75 - Y) / L))

    def dense(self, Y):
        """True inside the dense band 1/4 <= Y < 3/4."""
        Y = np.mod(Y, 1.0)
        return (Y >= 0.25) & (Y < 0.75)

    def density(self, Y):
        if self.setup == "mcnally":
            return self._mcnally(Y, self.rho_light, self.rho_dense)
        return np.where(self.dense(Y), self.rho_dense, self.rho_light)

    def vx(self, Y):
        if self.setup == "mcnally":
            return self._mcnally(Y, self.v_light, self.v_dense)
        return np.where(self.dense(Y), self.v_dense, self.v_light)

    def vy(self, X, Y):
        if self.setup == "mcnally":
            return self.seed * np.sin(4.0 * np.pi * X)
        g = np.exp(-((Y - 0.25) ** 2) / (2 * self.sigma**2)) + np.exp(-((Y - 0.75) ** 2) / (2 * self.sigma**2))
        return self.seed * np.sin(4.0 * np.pi * X) * g

    # -- column mass -----------------------------------------------------------------------------------------
    def column_mass(self, Y):
        """mu(Y) = int_0^Y rho dY' (box units of Y; times L_y for the mass per unit area), exact."""
        Y = np.asarray(Y, dtype=np.float64)
        if self.setup == "paper":
            r1, r2 = self.rho_light, self.rho_dense
            return np.where(Y < 0.25, r1 * Y, np.where(Y < 0.75, 0.25 * r1 + r2 * (Y - 0.25),
                                                       0.25 * r1 + 0.5 * r2 + r1 * (Y - 0.75)))
        r1, r2, L = self.rho_light, self.rho_dense, self.L
        rm = 0.5 * (r1 - r2)
        e = math.exp(-0.25 / L)

        def a(y):  # int_0^y of rho1 - rm e^{(s-1/4)/L}
            return r1 * y - rm * L * (np.exp((y - 0.25) / L) - e)

        def b(y):  # int_{1/4}^y of rho2 + rm e^{(1/4-s)/L}
            return r2 * (y - 0.25) + rm * L * (1.0 - np.exp((0.25 - y) / L))

        def c(y):  # int_{1/2}^y of rho2 + rm e^{(s-3/4)/L}
            return r2 * (y - 0.5) + rm * L * (np.exp((y - 0.75) / L) - e)

        def d(y):  # int_{3/4}^y of rho1 - rm e^{(3/4-s)/L}
            return r1 * (y - 0.75) - rm * L * (1.0 - np.exp((0.75 - y) / L))

        A, B, C = a(0.25), b(0.5), c(0.75)
        return np.select([Y < 0.25, Y < 0.5, Y < 0.75], [a(Y), A + b(Y), A + B + c(Y)], A + B + C + d(Y))

    def inverse_column_mass(self, mu):
        """Y with column_mass(Y) = mu (0 <= mu < column_mass(1)): bisection to round-off (monotone, vectorised)."""
        mu = np.asarray(mu, dtype=np.float64)
        lo, hi = np.zeros_like(mu), np.ones_like(mu)
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            below = self.column_mass(mid) < mu
            lo = np.where(below, mid, lo)
            hi = np.where(below, hi, mid)
        return 0.5 * (lo + hi)


def profile(params: Parameters) -> KHProfile:
    """The analytic profiles of a run's set-up."""
    return KHProfile(params.InitialConditions, params)


def lattice_layout(params: Parameters) -> dict:
    """Rows and lattice sizes of the two layers (no particle arrays): ``{"dense": (n_x, n_rows, n_z), "light":
    (...), "mass": m, "n": N}`` (box lengths from Run; n_z = 1 in 2D)."""
    ic: KelvinHelmholtzICs = params.InitialConditions
    ndim = params.Run.dimension
    prof = profile(params)
    box = prof.box
    a_dense = box[1] / ic.n_dense
    a_light = a_dense * (prof.rho_dense / prof.rho_light) ** (1.0 / ndim)
    m0 = prof.rho_dense * a_dense**ndim
    area = box[0] * (box[2] if ndim == 3 else 1.0)
    mu_tot = float(prof.column_mass(1.0)) * box[1]
    mu_dense = float(prof.column_mass(0.75) - prof.column_mass(0.25)) * box[1]
    layers = {}
    for name, a, mu_layer in (("dense", a_dense, mu_dense), ("light", a_light, mu_tot - mu_dense)):
        nx = max(1, round(box[0] / a))
        nz = max(1, round(box[2] / a)) if ndim == 3 else 1
        rows = max(1, round(mu_layer * area / (m0 * nx * nz)))
        layers[name] = (nx, rows, nz)
    n = sum(nx * rows * nz for nx, rows, nz in layers.values())
    layers["mass"] = mu_tot * area / n
    layers["n"] = n
    return layers


def _lattice(params: Parameters, prof: KHProfile) -> np.ndarray:
    """Positions (N, 3): the dense rows first, then the light rows."""
    box = prof.box
    ndim = params.Run.dimension
    lay = lattice_layout(params)
    m = lay["mass"]
    area = box[0] * (box[2] if ndim == 3 else 1.0)
    mu_tot = float(prof.column_mass(1.0))  # box units of Y: mu per unit area / L_y
    out = []
    nxd, rows_d, nzd = lay["dense"]
    w_dense = rows_d * nxd * nzd * m / area / box[1]  # the dense block's share of mu (box units)
    mu_lo = float(prof.column_mass(0.5)) - 0.5 * w_dense
    for (nx, rows, nz), start, width in ((lay["dense"], mu_lo, w_dense),
                                         (lay["light"], mu_lo + w_dense, mu_tot - w_dense)):
        mu_rows = np.mod(start + (np.arange(rows) + 0.5) * (width / rows), mu_tot)
        Y = prof.inverse_column_mass(mu_rows)
        x = (np.arange(nx) + 0.5) / nx * box[0]
        z = (np.arange(nz) + 0.5) / nz * box[2] if ndim == 3 else np.zeros(1)
        gx, gy, gz = np.meshgrid(x, Y * box[1], z, indexing="ij")
        out.append(np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1))
    return np.concatenate(out)


def sph_density_of(params: Parameters, pos: np.ndarray, mass: np.ndarray) -> np.ndarray:
    """The SPH density of particles at ``pos`` with the run's Hydro.n_ngb and kernel (the entropy-SPH estimate,
    the one of the first step)."""
    from ..hydro.entropy_sph.scheme import EntropySPH

    n = len(mass)
    scheme = EntropySPH(params.Hydro, params.Run.dimension, params.Run.box_vector(), params.Run.periodic)
    scheme.build(pos)
    out = {k: np.empty(n) for k in ("h", "rho", "f_gradh", "div_v", "curl_v")}
    scheme.density(pos, np.zeros_like(pos), mass, np.arange(n, dtype=np.int64), out)
    return out["rho"]


def make_kelvin_helmholtz(params: Parameters) -> dict[str, ParticleSet]:
    from ..particles import ParticleSet

    ic: KelvinHelmholtzICs = params.InitialConditions
    prof = profile(params)
    pos = _lattice(params, prof)
    n = len(pos)
    mass = np.full(n, lattice_layout(params)["mass"])
    X, Y = pos[:, 0] / prof.box[0], pos[:, 1] / prof.box[1]
    vel = np.zeros_like(pos)
    vel[:, 0] = prof.vx(Y)
    vel[:, 1] = prof.vy(X, Y)
    rho = sph_density_of(params, pos, mass) if ic.pressure_from == "sph" else prof.density(Y)
    gas = ParticleSet.from_arrays("gas", pos=pos, vel=vel, mass=mass, ids=np.arange(1, n + 1, dtype=np.int64),
                                  rho=np.array(rho))
    # u -> entropy with the scheme's first density estimate (identical positions: the SPH density above)
    gas.pending_internal_energy = prof.P / ((prof.gamma - 1.0) * rho)
    return {"gas": gas}


def particle_counts(params: Parameters) -> dict[str, int]:
    return {"gas": int(lattice_layout(params)["n"])}


def paper_time_scale(params: Parameters) -> float:
    """T_s of the paper's Figure 3 (55.52 Myr) in internal time units."""
    from ..constants import MYR_S, time_unit_s

    return PAPER_T_S_MYR * MYR_S / time_unit_s(params.Units)


def check_parameters(params: Parameters) -> None:
    ic: KelvinHelmholtzICs = params.InitialConditions
    if not params.Run.periodic:
        raise ValueError("InitialConditions.type kelvin_helmholtz needs Run.periodic = true")
    if params.Run.dimension not in (2, 3):
        raise ValueError("InitialConditions.type kelvin_helmholtz needs Run.dimension = 2 or 3")
    box = params.Run.box_vector()
    ndim = params.Run.dimension
    if ic.setup == "mcnally":
        if any(abs(b - 1.0) > 1e-12 for b in box[:2]) or (ndim == 3 and abs(box[2] - 1.0) > 1e-12):
            raise ValueError(f"InitialConditions.setup mcnally needs the unit box (Run.box_size 1.0, or [1, 1] in "
                             f"2D); got {box[:ndim]}")
    elif abs(box[0] - box[1]) > 1e-12 * box[1]:
        raise ValueError(f"InitialConditions.setup paper needs a square box in x and y (Run.box_size); got "
                         f"{box[:ndim]}")
    if params.Gravity.enabled:
        raise ValueError("InitialConditions.type kelvin_helmholtz is a pure hydro test: set Gravity.enabled false")


PROBLEM = Problem(
    name="kelvin_helmholtz",
    parameters=KelvinHelmholtzICs,
    build=make_kelvin_helmholtz,
    particle_counts=particle_counts,
    check_parameters=check_parameters,
)
