"""Checks of the collisionless examples: Plummer-sphere Lagrangian radii and the Kepler two-body orbit.

* :func:`lagrangian_radii`: radii enclosing given mass fractions about the centre of mass (of the dark matter).
  An equilibrium Plummer sphere keeps them constant (analytic r_f = a / sqrt(f^(-2/3) - 1)).
* :func:`kepler_state`: exact relative position of a Kepler orbit started at apocentre (Kepler's equation
  M = E - e sin E solved by Newton iteration), to compare with the two-body run.
"""

from __future__ import annotations

import numpy as np

from ..io.snapshot import read_snapshot

__all__ = ["lagrangian_radii", "plummer_lagrangian_radius", "kepler_state", "two_body_errors",
           "LAGRANGIAN_FRACTIONS"]

LAGRANGIAN_FRACTIONS = (0.1, 0.25, 0.5, 0.75, 0.9)


def lagrangian_radii(snapshot, fractions=LAGRANGIAN_FRACTIONS) -> tuple[float, np.ndarray]:
    """(time, radii enclosing ``fractions`` of the PartType1 mass about its centre of mass)."""
    snap = read_snapshot(snapshot)
    dm = snap["PartType1"]
    m = dm["Masses"]
    x = dm["Coordinates"]
    c = np.sum(m[:, None] * x, axis=0) / m.sum()
    r = np.sqrt(np.sum((x - c) ** 2, axis=1))
    order = np.argsort(r)
    cum = np.cumsum(m[order]) / m.sum()
    return float(snap["header"]["Time"]), np.interp(fractions, cum, r[order])


def plummer_lagrangian_radius(f, a: float = 1.0, max_radius: float = np.inf):
    """Analytic radius enclosing the mass fraction f of a Plummer sphere truncated at max_radius a."""
    f = np.asarray(f, dtype=float)
    m_max = 1.0 if not np.isfinite(max_radius) else max_radius**3 / (1 + max_radius**2) ** 1.5
    return a / np.sqrt((f * m_max) ** (-2.0 / 3.0) - 1.0)


def _kepler_E(M, e):
    E = M + e * np.sin(M) if e < 0.8 else np.pi * np.ones_like(M)
    for _ in range(50):
        E = E - (E - e * np.sin(E) - M) / (1 - e * np.cos(E))
    return E


def kepler_state(t: float, GM: float, a: float, e: float) -> tuple[np.ndarray, np.ndarray]:
    """Relative position and velocity at time t of the orbit that starts at apocentre on +x moving to +y."""
    n = np.sqrt(GM / a**3)
    M = n * t + np.pi  # mean anomaly: apocentre at t = 0
    E = float(_kepler_E(np.array([M]), e)[0])
    x_peri = a * (np.cos(E) - e)  # pericentre frame: pericentre on +x
    y_peri = a * np.sqrt(1 - e**2) * np.sin(E)
    edot = n / (1 - e * np.cos(E))
    vx_peri = -a * np.sin(E) * edot
    vy_peri = a * np.sqrt(1 - e**2) * np.cos(E) * edot
    # the run starts at apocentre on +x, i.e. the pericentre points to -x: rotate by pi
    return np.array([-x_peri, -y_peri, 0.0]), np.array([-vx_peri, -vy_peri, 0.0])


def two_body_errors(snapshot, G: float, m1: float, m2: float, a: float, e: float) -> dict:
    """Relative errors of separation vector, energy and angular momentum of a two-body snapshot."""
    snap = read_snapshot(snapshot)
    dm = snap["PartType1"]
    ids = dm["ParticleIDs"]
    x = dm["Coordinates"][np.argsort(ids)]
    v = dm["Velocities"][np.argsort(ids)]
    t = float(snap["header"]["Time"])
    r_rel = x[1] - x[0]
    v_rel = v[1] - v[0]
    GM = G * (m1 + m2)
    r_exact, v_exact = kepler_state(t, GM, a, e)
    energy = 0.5 * v_rel @ v_rel - GM / np.linalg.norm(r_rel)
    energy_exact = -GM / (2 * a)
    lz = r_rel[0] * v_rel[1] - r_rel[1] * v_rel[0]
    lz_exact = np.sqrt(GM * a * (1 - e**2))
    return {
        "time": t,
        "position_error": float(np.linalg.norm(r_rel - r_exact) / a),
        "energy_error": float(abs(energy - energy_exact) / abs(energy_exact)),
        "angular_momentum_error": float(abs(lz - lz_exact) / lz_exact),
        "orbits": float(t / (2 * np.pi / np.sqrt(GM / a**3))),
    }
