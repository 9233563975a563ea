"""Built-in collisionless test problems: an isolated Plummer sphere and the Kepler two-body problem.

Plummer sphere (Plummer 1911; sampling after Aarseth, Henon & Wielen 1974): density
rho(r) = 3 M / (4 pi a^3) (1 + r^2/a^2)^(-5/2), potential phi = -G M / sqrt(r^2 + a^2).  Radii from the inverse
of the cumulative mass M(r)/M = r^3 / (r^2 + a^2)^(3/2), truncated at ``max_radius`` a (the mass beyond is
dropped, so the total is still ``mass``); speeds from the isotropic distribution function f(E) ~ (-E)^(7/2) by
von Neumann rejection of q = v / v_esc with density q^2 (1 - q^2)^(7/2); isotropic directions.  The centre of
mass and its velocity are removed, and the speeds are rescaled to exact virial equilibrium 2K + W = 0 of the
realisation (W with the run's softening): a realisation of 10^4 particles is otherwise ~1.6% cold and its
outer Lagrangian radii contract by ~3% in 10 dynamical times.  All random numbers come from ``Run.seed``.

Two-body problem: relative orbit of semi-major axis a and eccentricity e, started at apocentre
r = a (1 + e) with speed sqrt(G M (1 - e) / (a (1 + e))) (vis-viva), centre of mass at the box centre and at rest.
"""

from __future__ import annotations

import numpy as np

from ...config.schema import Parameters, PlummerICs, TwoBodyICs
from ...constants import gravitational_constant_internal
from ...particles import ParticleSet

__all__ = ["make_plummer", "make_two_body", "gravitational_constant"]


def gravitational_constant(params: Parameters) -> float:
    """G of the run: ``Gravity.G`` if set, else the physical value in the run's internal units."""
    if params.Gravity.G is not None:
        return float(params.Gravity.G)
    return float(gravitational_constant_internal(params.Units))


def make_plummer(params: Parameters) -> dict[str, ParticleSet]:
    ic: PlummerICs = params.InitialConditions
    G = gravitational_constant(params)
    rng = np.random.default_rng(params.Run.seed)
    n = ic.particles
    a = ic.scale_radius
    m_max = ic.max_radius**3 / (1.0 + ic.max_radius**2) ** 1.5
    x = rng.uniform(0.0, m_max, n)
    r = a / np.sqrt(x ** (-2.0 / 3.0) - 1.0)
    # von Neumann rejection for q = v / v_esc, density ~ q^2 (1 - q^2)^3.5 (maximum 0.0923 at q = sqrt(2/9))
    q = np.empty(n)
    todo = np.arange(n)
    while todo.size:
        qq = rng.uniform(0.0, 1.0, todo.size)
        yy = rng.uniform(0.0, 0.1, todo.size)
        ok = yy < qq**2 * (1.0 - qq**2) ** 3.5
        q[todo[ok]] = qq[ok]
        todo = todo[~ok]
    v_esc = np.sqrt(2.0 * G * ic.mass / np.sqrt(r**2 + a**2))
    v = q * v_esc

    def directions(k):
        cos_t = rng.uniform(-1.0, 1.0, k)
        phi = rng.uniform(0.0, 2.0 * np.pi, k)
        sin_t = np.sqrt(1.0 - cos_t**2)
        return np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t], axis=1)

    pos = r[:, None] * directions(n)
    vel = v[:, None] * directions(n)
    pos -= pos.mean(axis=0)
    vel -= vel.mean(axis=0)
    mass = np.full(n, ic.mass / n)
    # A finite realisation is out of virial equilibrium by ~1/sqrt(N) (and by the truncation and the softening):
    # rescale the speeds so that 2K + W = 0 with W of this realisation and the run's softening.
    from ...gravity import potential

    w = 0.5 * float(np.sum(mass * potential(pos, mass, params.Gravity.softening, G=G)))
    k = 0.5 * float(np.sum(mass * np.sum(vel**2, axis=1)))
    vel *= np.sqrt(-w / (2.0 * k))
    if params.Run.periodic:
        pos += 0.5 * np.asarray(params.Run.box_vector())
    dm = ParticleSet.from_arrays("dm", pos=pos, vel=vel, mass=mass,
                                 ids=np.arange(1, n + 1, dtype=np.int64))
    return {"dm": dm}


def make_two_body(params: Parameters) -> dict[str, ParticleSet]:
    ic: TwoBodyICs = params.InitialConditions
    G = gravitational_constant(params)
    m1, m2 = ic.mass_1, ic.mass_2
    mt = m1 + m2
    r_apo = ic.semi_major_axis * (1.0 + ic.eccentricity)
    v_apo = np.sqrt(G * mt * (1.0 - ic.eccentricity) / (ic.semi_major_axis * (1.0 + ic.eccentricity)))
    rel_pos = np.array([r_apo, 0.0, 0.0])
    rel_vel = np.array([0.0, v_apo, 0.0])
    pos = np.array([-m2 / mt * rel_pos, m1 / mt * rel_pos])
    vel = np.array([-m2 / mt * rel_vel, m1 / mt * rel_vel])
    if params.Run.periodic:
        pos += 0.5 * np.asarray(params.Run.box_vector())
    dm = ParticleSet.from_arrays("dm", pos=pos, vel=vel, mass=np.array([m1, m2]), ids=np.array([1, 2]))
    return {"dm": dm}
