r"""Cosmological initial conditions (paper section 6.5): Gaussian field, 2LPT, CDM + baryon species.

``InitialConditions: {type: cosmological, ...}`` (:class:`eunha.config.schema.CosmologicalICs`).  The
particles are set up at the scale factor ``a = TimeIntegration.time_begin`` of the comoving run.

Recipe
------
1. **Linear spectrum** (:mod:`eunha.ics.linear_power`): CAMB's total-matter ``P_m(k, z = 0)``
   normalised to ``Cosmology.sigma8``, and the CDM and baryon transfer ratios ``r_s = T_s / T_m`` at
   ``z_init = 1/a - 1`` (or a table, ``power_spectrum: file``).  *Back-scaling*: the species spectra at
   ``a`` are ``P_s(k, a) = P_m(k, 0) r_s(k)^2 [D1(a) / D1(1)]^2`` with the code's own growth factor
   (:meth:`eunha.cosmology.Cosmology.D1`, matter + Lambda), so that the particles, integrated with the
   same ``D1``, reach the CAMB amplitude at ``z = 0`` in the linear regime.
2. **Random field** (:mod:`eunha.ics.lpt`): one unit white-noise field from ``Run.seed`` (drawn on the
   ``N^3`` mesh, ``N = particles_per_side``), optionally with fixed amplitudes and flipped phases (Angulo &
   Pontzen 2016); ``delta_s = r_s A_m W`` for each species, so CDM and baryons share their phases
   (perfectly correlated, as in linear theory).  ``k = 0`` and the Nyquist planes are zero.
3. **Displacements** (convention of :mod:`eunha.cosmology`; ``D1, f1, D2 < 0, f2`` at ``a``)::

       x = q + D1 psi1 + D2 psi2,                psi1 = -grad phi1,  psi2 = grad phi2,
       p = a^2 dx/dt = a^2 H(a) (f1 D1 psi1 + f2 D2 psi2)     (the canonical momentum stored in ``vel``),

   with ``lap phi1 = delta_s`` (for ``D1 = 1``) and ``lap phi2 = mu2(phi1)``; ``lpt_order: 1`` drops the
   second term.  Each species' 2LPT term comes from its own first-order potential (the single-fluid
   result; the CDM-baryon cross terms of the two-fluid problem are neglected, consistent with growing
   both species with ``D1``).
4. **Pre-ICs**: ``lattice``: the *corner* lattice ``q = j L / N`` (the mesh nodes: the displacement is
   evaluated there exactly) for dark matter, and for gas the same lattice offset by half a cell in every
   direction, ``q = (j + 1/2) L / N`` (standard practice: no two particles coincide; the field is
   evaluated there exactly by a Fourier phase shift).  ``glass``: ``N^3`` positions from the glass file,
   tiled (:func:`eunha.ics.glass.glass_positions`), the gas copy shifted by ``(L / 2N)(1, 1, 1)``; the
   displacement fields are computed on a ``(2N)^3`` mesh (the ``N^3`` modes zero-padded) and interpolated
   to the glass positions with a cubic B-spline, deconvolved (Jenkins 2010; :mod:`eunha.ics.lpt`: 0.1 %
   rms displacement error in the tests).
5. **Masses**: ``rho_crit = 3 H0^2 / (8 pi G)`` in internal units; dark matter ``(Omega_m - Omega_b)
   rho_crit L^3 / N_dm`` with gas, ``Omega_m rho_crit L^3 / N_dm`` without; gas ``Omega_b rho_crit L^3 /
   N_gas``.
6. **Gas temperature** and entropy: ``T`` from CAMB's recombination history (Recfast) at ``z_init``, or
   ``gas_temperature_K``; ``mu = 1 / (X (1 + x_e) + Y/4)`` with ``X = 0.76`` (``x_e`` from Recfast; with a
   given temperature the gas is taken to be neutral, ``x_e = 0``).  Every gas particle gets the *same*
   entropic function::

       A = (gamma - 1) u / rho^(gamma - 1),     u = k_B T / ((gamma - 1) mu m_p),
       rho = Omega_b rho_crit / a^3  (mean physical density).

   A uniform ``A`` is exactly the paper's adiabatic temperature fluctuations (eq. 36),
   ``Delta ln T = (gamma - 1) Delta ln rho``, once the SPH density is computed: ``T ∝ P / rho = A
   rho^(gamma - 1)``.  (Writing a uniform internal energy instead would give the gas an isothermal start.)

Units: internal units of ``Units``; with ``Cosmology.h_scaled_units`` (default) lengths and masses carry
``1/h`` (e.g. Mpc/h and 1e10 Msun/h), ``H0 = 100`` km/s per length unit.  ``k`` of the CAMB tables (h/Mpc)
is converted with the length unit in Mpc/h.

Approximations: back-scaled total-matter amplitude (radiation, which the code's ``D1`` ignores unless
``Omega_r > 0``, changes the true ``D1(a_init)/D1(1)`` by ~1 % at ``z = 150``); both species grow from
``a_init`` with ``D1`` and move with ``f1`` (in reality the baryons are still catching up with the CDM at
``z ~ 100``, so their velocity growth rate is larger); mean gas temperature uniform (no temperature
fluctuations beyond the adiabatic ones of eq. 36).
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
import time
from pathlib import Path

import numpy as np

from ..config.schema import CosmologicalICs, Parameters
from ..constants import (
    BOLTZMANN_ERG_PER_K,
    MPC_CM,
    PROTON_MASS_G,
    gravitational_constant_internal,
)
from ..particles import ParticleSet
from . import lpt
from .linear_power import (
    LinearPower,
    camb_linear_power,
    linear_power_from_file,
    mean_molecular_weight,
    recombination_state,
)

__all__ = [
    "VELOCITY_CONVENTION",
    "VELOCITY_CONVENTION_GADGET",
    "add_ics_arguments",
    "critical_density_internal",
    "gas_entropy",
    "gas_temperature",
    "ics_command",
    "expected_matter_power",
    "initial_power_spectra",
    "linear_matter_density_k",
    "length_unit_mpc_over_h",
    "linear_power",
    "make_cosmological",
    "measure_power",
    "particle_masses",
    "write_initial_conditions",
]

logger = logging.getLogger(__name__)

#: Header attribute ``VelocityConvention`` of the IC files written here (default).
VELOCITY_CONVENTION = "eunha canonical momentum p = a^2 dx/dt"
#: ... and of files written with ``gadget_velocities=True``.
VELOCITY_CONVENTION_GADGET = "GADGET v_peculiar / sqrt(a) = p / a^(3/2)"
#: CAMB is asked for k up to this multiple of the largest mesh |k| (sqrt(3) k_Nyquist).
_KMAX_SAFETY = 1.25


def _cosmological_section(params: Parameters) -> CosmologicalICs:
    ic = params.InitialConditions
    if not isinstance(ic, CosmologicalICs):
        # a ValueError: make_initial_conditions turns it into an ICError
        raise ValueError(f"InitialConditions.type is {ic.type!r}, not 'cosmological'")  # noqa: TRY004
    if not params.Cosmology.enabled:
        raise ValueError("cosmological initial conditions need Cosmology.enabled = true")
    return ic


def length_unit_mpc_over_h(params: Parameters) -> float:
    """The internal length unit in Mpc/h: ``length_in_cm / Mpc`` (times ``h`` unless ``h_scaled_units``)."""
    ell = params.Units.length_in_cm / MPC_CM
    if not params.Cosmology.h_scaled_units:
        ell *= params.Cosmology.h
    return ell


def _box(params: Parameters) -> float:
    return float(params.Run.box_vector()[0])


def critical_density_internal(params: Parameters) -> float:
    """``rho_crit = 3 H0^2 / (8 pi G)`` in internal units (``h``-scaled when ``h_scaled_units``)."""
    cosmo = params.Cosmology.model()
    h0 = cosmo.H0_internal(params.Units, params.Cosmology.h_scaled_units)
    return 3.0 * h0 * h0 / (8.0 * math.pi * gravitational_constant_internal(params.Units))


def linear_power(params: Parameters) -> LinearPower:
    """The linear spectrum table of the run (CAMB, cached, or ``power_spectrum_file``)."""
    ic = _cosmological_section(params)
    cosmo = params.Cosmology.model()
    if ic.power_spectrum == "file":
        return linear_power_from_file(ic.power_spectrum_file, cosmo)
    a = params.TimeIntegration.time_begin
    kmax_int = math.sqrt(3.0) * math.pi * ic.particles_per_side / _box(params)
    kmax_h = _KMAX_SAFETY * kmax_int / length_unit_mpc_over_h(params)
    return camb_linear_power(cosmo, 1.0 / a - 1.0, kmax_h)


def _species_plan(ic: CosmologicalICs) -> list[tuple[str, str, float]]:
    """(particle kind, spectrum species, lattice shift in cells)."""
    if ic.gas:
        return [("dm", "cdm", 0.0), ("gas", "baryon", 0.5)]
    return [("dm", "matter", 0.0)]


def _sqrt_power(lp: LinearPower, species: str, ell: float):
    """``k_internal -> sqrt(P_m(k, 0)) r_s(k)`` in internal units (signed, for ``D1 = 1``)."""

    def amp(k_int):
        k_h = np.asarray(k_int) / ell
        return np.sqrt(lp.p_matter(k_h) / ell**3) * lp.ratio(species, k_h)

    return amp


def initial_power_spectra(params: Parameters) -> dict:
    """``{kind: P(k)}`` callables of the input spectra at ``a_init`` in internal units.

    ``P_s(k, a) = P_m(k, 0) r_s(k)^2 D1(a)^2`` (``D1(1) = 1``); keys ``"dm"`` and, with gas, ``"gas"``;
    ``k`` in radians per internal length.
    """
    ic = _cosmological_section(params)
    lp = linear_power(params)
    ell = length_unit_mpc_over_h(params)
    d1 = params.Cosmology.model().D1(params.TimeIntegration.time_begin)
    out = {}
    for kind, species, _ in _species_plan(ic):
        amp = _sqrt_power(lp, species, ell)
        out[kind] = (lambda k, amp=amp: (d1 * amp(k)) ** 2)
    return out


def _matter_sqrt_power(params: Parameters):
    """``k_internal -> sqrt(P_m(k, 0))`` of the total matter (with gas: mass-weighted CDM + baryon amplitudes)."""
    ic = _cosmological_section(params)
    lp = linear_power(params)
    ell = length_unit_mpc_over_h(params)
    cp = params.Cosmology
    f_b = cp.Omega_b / cp.Omega_m if ic.gas else 0.0
    weights = {"dm": 1.0 - f_b, "gas": f_b}
    amps = [(weights[kind], _sqrt_power(lp, species, ell)) for kind, species, _ in _species_plan(ic)]

    def amp(k_int):
        return sum(w * a(k_int) for w, a in amps)

    return amp


def linear_matter_density_k(params: Parameters, phase_flip: bool | None = None,
                            workers: int | None = None) -> np.ndarray:
    """The run's linear total-matter density at ``D1 = 1`` as rfftn coefficients ``DFT(delta) / N^3``.

    The same white noise and spectra as :func:`make_cosmological` (``V |delta_k|^2`` estimates ``P_m(k, 0)``);
    with gas, the mass-weighted sum of the CDM and baryon fields.  ``phase_flip`` (default: the run's
    setting) gives the field of either member of a pair.  Used by the perturbation-theory growth check
    (:mod:`eunha.analysis.perturbation`).
    """
    ic = _cosmological_section(params)
    flip = ic.phase_flip if phase_flip is None else bool(phase_flip)
    n = ic.particles_per_side
    white = lpt.white_noise_k(n, params.Run.seed, ic.fixed_amplitude, flip, workers, noise_mesh=ic.noise_mesh)
    return lpt.linear_density_k(white, _box(params), _matter_sqrt_power(params)) / float(n) ** 3


def expected_matter_power(params: Parameters, k_int) -> np.ndarray:
    """Ensemble-mean total-matter power of the run's initial conditions at ``a_init`` (internal units).

    ``P_m(k, a_init)`` of the field of :func:`linear_matter_density_k` scaled by ``D1(a_init)``;
    ``k_int`` in radians per internal length (> 0).
    """
    d1 = params.Cosmology.model().D1(params.TimeIntegration.time_begin)
    return (d1 * _matter_sqrt_power(params)(np.asarray(k_int, dtype=np.float64))) ** 2


def particle_masses(params: Parameters, n_particles: int | None = None) -> dict[str, float]:
    """Mass of one particle of each species (internal units) for ``n_particles`` per species (``N^3``)."""
    ic = _cosmological_section(params)
    npart = ic.particles_per_side**3 if n_particles is None else int(n_particles)
    cp = params.Cosmology
    vol = _box(params) ** 3
    rho_c = critical_density_internal(params)
    if ic.gas:
        return {"dm": (cp.Omega_m - cp.Omega_b) * rho_c * vol / npart,
                "gas": cp.Omega_b * rho_c * vol / npart}
    return {"dm": cp.Omega_m * rho_c * vol / npart}


def gas_temperature(params: Parameters) -> tuple[float, float, float]:
    """``(T [K], x_e, mu)`` of the gas at ``a_init``: Recfast (CAMB), or ``gas_temperature_K`` (neutral)."""
    ic = _cosmological_section(params)
    if ic.gas_temperature_K is not None:
        x_e = 0.0
        temp = float(ic.gas_temperature_K)
    else:
        z = 1.0 / params.TimeIntegration.time_begin - 1.0
        temp, x_e = recombination_state(params.Cosmology.model(), z)
    return temp, x_e, mean_molecular_weight(x_e)


def gas_entropy(params: Parameters) -> float:
    """Uniform entropic function ``A = (gamma - 1) u / rho^(gamma - 1)`` of the gas (internal units).

    ``u = k_B T / ((gamma - 1) mu m_p)`` and ``rho = Omega_b rho_crit / a^3`` (mean physical density);
    module docstring (eq. 36).
    """
    gamma = params.Hydro.gamma
    temp, _, mu = gas_temperature(params)
    v = params.Units.velocity_in_cm_per_s
    u = BOLTZMANN_ERG_PER_K * temp / ((gamma - 1.0) * mu * PROTON_MASS_G) / (v * v)
    a = params.TimeIntegration.time_begin
    rho = params.Cosmology.Omega_b * critical_density_internal(params) / a**3
    return (gamma - 1.0) * u / rho ** (gamma - 1.0)


def _pre_ics(params: Parameters, ic: CosmologicalICs) -> np.ndarray | None:
    """Glass positions (N^3, 3) in the box, or None for the lattice."""
    if ic.pre_ics == "lattice":
        return None
    from .glass import glass_positions

    unit = glass_positions(ic.glass_file, n_target_per_side=ic.particles_per_side)
    return unit * _box(params)


def make_cosmological(params: Parameters, workers: int | None = None) -> dict[str, ParticleSet]:
    """Build the cosmological initial conditions (module docstring).

    Parameters
    ----------
    params
        Parameters with ``InitialConditions.type: cosmological`` and ``Cosmology.enabled``.
    workers
        ``scipy.fft`` threads (default: numba's thread count); the result does not depend on it.

    Returns
    -------
    dict
        ``{"dm": ParticleSet}`` and, with ``gas: true``, ``"gas"`` (entropy set).  Positions comoving in
        ``[0, L)``, ``vel`` the canonical momentum ``p = a^2 dx/dt`` (internal units).  IDs: dark matter
        ``1 .. N^3``, gas ``N^3 + 1 .. 2 N^3``.
    """
    import numba

    t0 = time.perf_counter()
    ic = _cosmological_section(params)
    if workers is None:
        workers = numba.get_num_threads()
    cp = params.Cosmology
    if ic.gas and not cp.Omega_b > 0.0:
        raise ValueError("InitialConditions.gas needs Cosmology.Omega_b > 0")
    cosmo = cp.model()
    a = float(params.TimeIntegration.time_begin)
    g = cosmo.growth(a)
    hubble = cosmo.hubble_internal(a, params.Units, cp.h_scaled_units)
    vfac = a * a * hubble
    box = _box(params)
    n = ic.particles_per_side
    lp = linear_power(params)
    ell = length_unit_mpc_over_h(params)
    white = lpt.white_noise_k(n, params.Run.seed, ic.fixed_amplitude, ic.phase_flip, workers,
                               noise_mesh=ic.noise_mesh)
    glass = _pre_ics(params, ic)
    npart = n**3 if glass is None else glass.shape[0]
    masses = particle_masses(params, npart)
    out: dict[str, ParticleSet] = {}
    spacing = box / n
    for index, (kind, species, shift) in enumerate(_species_plan(ic)):
        delta_k = lpt.linear_density_k(white, box, _sqrt_power(lp, species, ell))
        q = None
        if glass is not None:
            q = glass + shift * spacing
            lpt.wrap_into_box(q, box)
        pos, vel, st = lpt.lpt_particles(
            delta_k, box, g.D1, g.f1, g.D2, g.f2, vfac, order=ic.lpt_order, q=q,
            shift=shift if q is None else 0.0, workers=workers,
        )
        del delta_k
        ids = np.arange(1, npart + 1, dtype=np.int64) + index * npart
        ps = ParticleSet.from_arrays(kind, pos=pos, vel=vel, mass=masses[kind], ids=ids)
        logger.info(
            "cosmological ICs %s (%s field): %d particles, mass %.6g; |D1 psi1| rms %.4g max %.4g, "
            "|D2 psi2| rms %.4g max %.4g (mean spacing %.4g)",
            kind, species, npart, masses[kind], st["rms_psi1"], st["max_psi1"], st["rms_psi2"],
            st["max_psi2"], spacing,
        )
        if st["max_psi1"] > spacing:
            logger.warning("cosmological ICs %s: largest displacement %.3g exceeds the mean spacing %.3g "
                           "(perturbation theory is stretched: start earlier)", kind, st["max_psi1"], spacing)
        out[kind] = ps
    if ic.gas:
        temp, x_e, mu = gas_temperature(params)
        entropy = gas_entropy(params)
        out["gas"].set("entropy", entropy)
        logger.info("cosmological ICs gas: T = %.2f K, x_e = %.3e, mu = %.4f, entropy A = %.6g",
                    temp, x_e, mu, entropy)
    logger.info(
        "cosmological ICs at a = %.6g (z = %.4g): D1 %.6g f1 %.5f D2 %.6g f2 %.5f, L = %g, N = %d^3, "
        "%s, %s pre-ICs, %.2f s",
        a, 1.0 / a - 1.0, g.D1, g.f1, g.D2, g.f2, box, n,
        "2LPT" if ic.lpt_order == 2 else "Zel'dovich", ic.pre_ics, time.perf_counter() - t0,
    )
    return out


# ---------------------------------------------------------------------- IC files
def _fixed_string(text: str):
    return np.bytes_(text.encode("ascii"))


def write_initial_conditions(params: Parameters, path, parts: dict[str, ParticleSet] | None = None,
                             gadget_velocities: bool = False) -> dict[str, ParticleSet]:
    """Write GADGET-style HDF5 initial conditions (readable by :mod:`eunha.ics.from_file`).

    ``/Header``: ``BoxSize``, ``Time`` (= a), ``Redshift``, ``NumPart_ThisFile``, ``NumPart_Total``,
    ``NumPart_Total_HighWord``, ``MassTable`` (the equal particle masses), ``NumFilesPerSnapshot`` (1),
    ``Omega0``, ``OmegaLambda``, ``OmegaBaryon``, ``HubbleParam``, ``Flag_DoublePrecision`` (1),
    ``VelocityConvention`` (:data:`VELOCITY_CONVENTION`), ``UnitLength_in_cm``, ``UnitMass_in_g``,
    ``UnitVelocity_in_cm_per_s``, ``Seed``.  ``/PartType0`` (gas) and ``/PartType1`` (dark matter):
    ``Coordinates``, ``Velocities``, ``Masses``, ``ParticleIDs`` and for gas ``Entropy`` (no
    ``InternalEnergy``: the reader would prefer it and turn a uniform ``u`` into a non-adiabatic entropy).
    All in internal units, float64.  Written atomically.  Builds the ICs with :func:`make_cosmological`
    unless ``parts`` is given; returns them.

    Velocities: by default the run's internal canonical momentum ``p = a^2 dx/dt`` (``VelocityConvention``
    = :data:`VELOCITY_CONVENTION`); with ``gadget_velocities=True`` GADGET's ``v_pec / sqrt(a) = p /
    a^(3/2)`` (:data:`VELOCITY_CONVENTION_GADGET`), the convention :mod:`eunha.ics.from_file` assumes for
    cosmological runs unless ``InitialConditions.gadget_velocities: false``.
    """
    from ..io.snapshot import atomic_h5_write

    if parts is None:
        parts = make_cosmological(params)
    cp = params.Cosmology
    a = float(params.TimeIntegration.time_begin)
    v_scale = a**-1.5 if gadget_velocities else 1.0
    npart = np.zeros(6, dtype=np.int64)
    mass_table = np.zeros(6, dtype=np.float64)
    types = {"gas": 0, "dm": 1}
    for kind, ps in parts.items():
        if kind not in types:
            raise ValueError(f"write_initial_conditions: unexpected particle kind {kind!r}")
        npart[types[kind]] = ps.n
        if ps.n and np.all(ps.mass == ps.mass[0]):
            mass_table[types[kind]] = float(ps.mass[0])

    def writer(f):
        hdr = f.create_group("Header")
        hdr.attrs["BoxSize"] = _box(params)
        hdr.attrs["Time"] = a
        hdr.attrs["Redshift"] = 1.0 / a - 1.0
        hdr.attrs["NumPart_ThisFile"] = npart.astype(np.int32) if npart.max() < 2**31 else npart
        hdr.attrs["NumPart_Total"] = (npart & 0xFFFFFFFF).astype(np.uint32)
        hdr.attrs["NumPart_Total_HighWord"] = (npart >> 32).astype(np.uint32)
        hdr.attrs["MassTable"] = mass_table
        hdr.attrs["NumFilesPerSnapshot"] = np.int32(1)
        hdr.attrs["Omega0"] = float(cp.Omega_m)
        hdr.attrs["OmegaLambda"] = float(cp.Omega_lambda)
        hdr.attrs["OmegaBaryon"] = float(cp.Omega_b)
        hdr.attrs["HubbleParam"] = float(cp.h)
        hdr.attrs["Flag_DoublePrecision"] = np.int32(1)
        hdr.attrs["VelocityConvention"] = _fixed_string(
            VELOCITY_CONVENTION_GADGET if gadget_velocities else VELOCITY_CONVENTION)
        hdr.attrs["UnitLength_in_cm"] = float(params.Units.length_in_cm)
        hdr.attrs["UnitMass_in_g"] = float(params.Units.mass_in_g)
        hdr.attrs["UnitVelocity_in_cm_per_s"] = float(params.Units.velocity_in_cm_per_s)
        hdr.attrs["Seed"] = np.int64(params.Run.seed)
        hdr.attrs["Code"] = _fixed_string("eunha ics")
        for kind in ("gas", "dm"):
            ps = parts.get(kind)
            if ps is None or ps.n == 0:
                continue
            g = f.create_group(f"PartType{types[kind]}")
            g.create_dataset("Coordinates", data=np.asarray(ps.pos, dtype=np.float64))
            vel = np.asarray(ps.vel, dtype=np.float64)
            g.create_dataset("Velocities", data=vel * v_scale if gadget_velocities else vel)
            g.create_dataset("Masses", data=np.asarray(ps.mass, dtype=np.float64))
            g.create_dataset("ParticleIDs", data=np.asarray(ps.ids, dtype=np.int64))
            if kind == "gas":
                g.create_dataset("Entropy", data=np.asarray(ps.entropy, dtype=np.float64))

    atomic_h5_write(path, writer)
    logger.info("wrote initial conditions %s (%s)", path,
                ", ".join(f"{k} {ps.n}" for k, ps in parts.items()))
    return parts


# ---------------------------------------------------------------------- measured spectra
def measure_power(params: Parameters, parts: dict[str, ParticleSet], n_grid: int | None = None,
                  assignment: str = "tsc") -> dict[str, dict]:
    """Measured ``P(k)`` of each species against the input spectrum at ``a_init``.

    Uses :func:`eunha.analysis.power_spectrum.power_spectrum` (interlaced, window-deconvolved, no shot
    noise subtracted: a displaced lattice has none) on a mesh of ``n_grid`` (default ``2 N``) cells, whose
    finer spacing keeps the lattice's own images at ``2 k_Ny(N)`` from aliasing onto ``k < k_Ny(N)``.
    ``P_input`` is the input spectrum averaged over the modes of each bin (what a fixed-amplitude field
    gives exactly); bins end at the particle Nyquist frequency ``pi N / L``.

    Returns ``{kind: {"k", "P", "P_input", "n_modes", "k_nyquist"}}`` (internal units).
    """
    from ..analysis.power_spectrum import bin_modes, power_spectrum

    ic = _cosmological_section(params)
    n = ic.particles_per_side
    ng = 2 * n if n_grid is None else int(n_grid)
    box = _box(params)
    spectra = initial_power_spectra(params)
    kny = math.pi * n / box
    kx, ky, kz = lpt.wave_vectors(ng, box)
    kmag = np.sqrt(kx[:, None, None] ** 2 + ky[None, :, None] ** 2 + kz[None, None, :] ** 2)
    kmag[0, 0, 0] = 2.0 * math.pi / box
    out = {}
    for kind, ps in parts.items():
        if kind not in spectra:
            continue
        res = power_spectrum(ps.pos, box, ng, ps.mass, assignment=assignment, interlace=True)
        pin = bin_modes(spectra[kind](kmag), box)
        nb = min(len(res["k"]), len(pin["k"]))
        keep = res["k"][:nb] <= kny
        out[kind] = {
            "k": res["k"][:nb][keep],
            "P": res["P"][:nb][keep],
            "P_input": pin["value"][:nb][keep],
            "n_modes": res["n_modes"][:nb][keep],
            "k_nyquist": kny,
        }
    return out


# ---------------------------------------------------------------------- command line
def _has_dest(parser: argparse.ArgumentParser, dest: str) -> bool:
    return any(action.dest == dest for action in parser._actions)


def add_ics_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``eunha ics PARAMS.yml [-o OUT.hdf5] [--plot PNG] [--gadget-velocities] [-P ...]``.

    ``params``, ``-P`` and ``--debug`` are added only if the parser does not have them already (so the
    caller's common arguments may be added before).
    """
    if not _has_dest(parser, "params"):
        parser.add_argument("params", help="YAML parameter file (any built-in InitialConditions.type)")
    if not _has_dest(parser, "overrides"):
        parser.add_argument("-P", dest="overrides", action="append", default=[], metavar="Section:key=value",
                            help="override one parameter (repeatable)")
    if not _has_dest(parser, "debug"):
        parser.add_argument("--debug", action="store_true", help="show Python tracebacks")
    parser.add_argument("-o", "--output", default=None,
                        help="IC file to write (default: <parameter file stem>_ics.hdf5 next to it)")
    parser.add_argument("--gadget-velocities", action="store_true",
                        help="store GADGET's v_peculiar / sqrt(a) instead of the canonical momentum "
                        "p = a^2 dx/dt")
    parser.add_argument("--plot", default=None, metavar="PNG",
                        help="also draw the measured P(k) of each species against the input spectrum")


def _plot(path: str, measured: dict[str, dict], params: Parameters) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, (ax, axr) = plt.subplots(2, 1, sharex=True, figsize=(6, 6), gridspec_kw={"height_ratios": [3, 1]})
    for kind, m in measured.items():
        line = ax.loglog(m["k"], m["P"], "o", ms=3, label=f"{kind} measured")[0]
        ax.loglog(m["k"], m["P_input"], "-", color=line.get_color(), label=f"{kind} input")
        err = np.sqrt(2.0 / np.maximum(m["n_modes"], 1))
        axr.errorbar(m["k"], m["P"] / m["P_input"], yerr=err, fmt="o", ms=3, color=line.get_color())
    axr.axhline(1.0, color="k", lw=0.5)
    axr.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    axr.set_xlabel("k [rad / internal length]")
    ax.set_ylabel("P(k) [internal length^3]")
    axr.set_ylabel("measured / input")
    a = params.TimeIntegration.time_begin
    n = params.InitialConditions.particles_per_side
    ax.set_title(f"{params.Run.name}: z = {1.0 / a - 1.0:.4g}, N = {n}^3")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def ics_command(args: argparse.Namespace) -> int:
    """``eunha ics``: build the cosmological ICs of a parameter file, write them, log P(k) vs the input (any other
    built-in problem: :func:`eunha.ics.problem_file.problem_ics_command`).

    Returns 0; bad input or an unwritable file raise ``ValueError`` with a one-line message naming the file
    (the command line turns it into ``eunha: error: ...`` and exit status 2).
    """
    from ..config import ConfigError, load_parameters
    from ..io.snapshot import SnapshotError

    def fail(msg: str):
        raise ValueError(" ".join(str(msg).splitlines()))

    if not logging.getLogger().handlers:
        logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stderr)
    try:
        params = load_parameters(args.params, getattr(args, "overrides", None) or [])
        if not isinstance(params.InitialConditions, CosmologicalICs):
            from .problem_file import problem_ics_command

            if args.plot or getattr(args, "gadget_velocities", False):
                fail(f"{args.params}: --plot and --gadget-velocities are for cosmological initial conditions "
                     f"(InitialConditions.type is {params.InitialConditions.type!r})")
            return problem_ics_command(args, params)
        _cosmological_section(params)
    except (ConfigError, ValueError) as exc:
        fail(f"{args.params}: {exc}" if not str(exc).startswith(str(args.params)) else str(exc))
    out = args.output or str(Path(args.params).with_name(Path(args.params).stem + "_ics.hdf5"))
    try:
        parts = make_cosmological(params)
        write_initial_conditions(params, out, parts, bool(getattr(args, "gadget_velocities", False)))
        measured = measure_power(params, parts)
    except (ValueError, OSError, SnapshotError) as exc:
        fail(f"{args.params}: {exc}")
    for kind, m in measured.items():
        logger.info("P(k) of %s at a = %g (measured / input, bins up to k_Ny = %.4g):", kind,
                    params.TimeIntegration.time_begin, m["k_nyquist"])
        logger.info("  %12s %12s %12s %8s %8s", "k", "P", "P_input", "ratio", "modes")
        for k, p, pin, nm in zip(m["k"], m["P"], m["P_input"], m["n_modes"], strict=True):
            logger.info("  %12.5g %12.5g %12.5g %8.4f %8d", k, p, pin, p / pin, nm)
    if args.plot:
        try:
            _plot(args.plot, measured, params)
        except (OSError, ImportError) as exc:
            fail(f"{args.plot}: cannot draw the figure: {exc}")
        logger.info("wrote %s", args.plot)
    return 0
