"""Parameter-file schema: one pydantic model per YAML section.

Every default lives in these models and only there (the ``InitialConditions`` models live with their test
problems, one module per ``type`` in :mod:`eunha.problems`, and are re-exported here); ``eunha params
--template`` is generated from the models, so the template and the code cannot disagree.  Unknown keys are
errors (``extra="forbid"``), and every constraint that protects a run from nonsense (negative densities,
``gamma <= 1``, ``n_ngb < 2``, an end time before the start) is a field constraint, so it is reported before any
work is done.

Conventions (DESIGN.md): CamelCase sections, snake_case keys, values in internal units unless the key name
carries a unit.  Internal units are set by the ``Units`` section (cgs conversion factors).
"""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal, Union

from pydantic import Field, field_validator, model_validator

# The test problems' parameter models live with their problems (eunha.problems, one module per
# InitialConditions.type) and are re-exported here; the base class of all sections and the Units section live in
# eunha.config.section because the problem modules need them (they must not import this module).
from ..problems.cosmological import CosmologicalICs
from ..problems.file import FileICs
from ..problems.glass import GlassICs
from ..problems.plummer import PlummerICs
from ..problems.registry import PROBLEMS
from ..problems.riemann import FluidState, RiemannICs
from ..problems.sedov import SedovICs
from ..problems.two_body import TwoBodyICs
from ..problems.zeldovich import ZeldovichICs
from .section import UnitsSection, _finite, _Section

__all__ = [
    "Parameters",
    "RunSection",
    "UnitsSection",
    "HydroSection",
    "GravitySection",
    "TimeIntegrationSection",
    "OutputSection",
    "RiemannICs",
    "FileICs",
    "FluidState",
    "SedovICs",
    "PlummerICs",
    "TwoBodyICs",
    "ExternalPotential",
    "CosmologySection",
    "CosmologicalICs",
    "ZeldovichICs",
    "GlassICs",
    "RestartsSection",
    "CoolingSection",
    "StarFormationSection",
    "FeedbackSection",
]


class RunSection(_Section):
    """What is simulated: geometry of the computational domain and the random seed."""

    name: str = Field("eunha", description="Name of the run (used in logs and snapshot headers).")
    dimension: Literal[1, 2, 3] = Field(3, description="Number of spatial dimensions (1, 2 or 3).")
    box_size: float | list[float] = Field(
        1.0,
        description="Box side length (internal length units): a scalar for a cube, or a list of one length per "
        "used dimension ([Lx] in 1D, [Lx, Ly] in 2D) or of three lengths [Lx, Ly, Lz]. In 1D only Lx is used, "
        "in 2D only Lx and Ly; the unused lengths of a shorter list are set to Lx, as for a scalar.",
    )
    periodic: bool = Field(True, description="Periodic boundary conditions (minimum image).")
    seed: int = Field(42, ge=0, description="Seed of every random number stream of the run.")

    @field_validator("box_size")
    @classmethod
    def _check_box(cls, v):
        vals = [v] if isinstance(v, (int, float)) else list(v)
        if isinstance(v, list) and not v:
            raise ValueError("box_size must be a number or a list of 1, Run.dimension or 3 numbers, got []")
        for x in vals:
            _finite(x, "box_size")
            if x <= 0:
                raise ValueError(f"box_size must be positive, got {x}")
        return v

    @model_validator(mode="after")
    def _box_length(self):
        v = self.box_size
        if isinstance(v, list) and len(v) not in (1, self.dimension, 3):
            ks = [str(k) for k in sorted({1, self.dimension, 3})]
            allowed = ", ".join(ks[:-1]) + " or " + ks[-1]
            raise ValueError(
                f"Run.box_size {v} has {len(v)} lengths; with Run.dimension = {self.dimension} give a number or "
                f"a list of {allowed} numbers (one per used dimension, or [Lx, Ly, Lz])"
            )
        return self

    def box_vector(self) -> list[float]:
        """Box lengths as three floats (the unused ones of a shorter list set to Lx, as for a scalar)."""
        if isinstance(self.box_size, list):
            vals = [float(x) for x in self.box_size]
            return vals + [vals[0]] * (3 - len(vals))
        return [float(self.box_size)] * 3


def _initial_conditions_union():
    """``Annotated[Union[<parameter model of every registered problem>], Field(discriminator="type")]``."""
    return Annotated[Union[tuple(p.parameters for p in PROBLEMS.values())], Field(discriminator="type")]


#: the InitialConditions section: one of the registered problems' parameter models, selected by ``type``
InitialConditions = _initial_conditions_union()


def rebuild_initial_conditions() -> None:
    """Rebuild :data:`InitialConditions` and :class:`Parameters` from the problem registry.

    Called by :func:`eunha.problems.register_problem` / ``unregister_problem``.  pydantic keeps the field
    information of a built model, so the ``InitialConditions`` field is replaced before the forced rebuild
    (pydantic 2: ``model_fields`` is the class's field dict).
    """
    from pydantic.fields import FieldInfo

    global InitialConditions
    InitialConditions = _initial_conditions_union()
    Parameters.model_fields["InitialConditions"] = FieldInfo.from_annotation(InitialConditions)
    Parameters.model_rebuild(force=True)


class CosmologySection(_Section):
    """Expanding background (paper section 2): LCDM with optional curvature and radiation.

    With ``enabled: true`` the run integrates the comoving equations of motion (eunha.simulation): positions
    are comoving, velocities are the canonical momenta p = a^2 dx/dt, ``TimeIntegration.time_begin``,
    ``time_end``, ``max_step`` and ``Output.times`` are scale factors (max_step: in ln a), and the box must be a
    periodic cube.  Defaults: the paper's WMAP-5 cosmology.
    """

    enabled: bool = Field(False, description="Comoving integration in an expanding background.")
    Omega_m: float = Field(0.26, gt=0, le=10, description="Matter density parameter today (CDM + baryons).")
    Omega_lambda: float = Field(0.74, ge=-10, le=10, description="Cosmological-constant density parameter today.")
    Omega_b: float = Field(0.044, ge=0, le=10, description="Baryon density parameter today.")
    Omega_r: float = Field(0.0, ge=0, le=1, description="Radiation density parameter today.")
    h: float = Field(0.72, gt=0, le=10, description="H0 = 100 h km/s/Mpc.")
    sigma8: float = Field(0.76, gt=0, le=10, description="rms linear density in 8 Mpc/h spheres today.")
    n_s: float = Field(0.96, gt=0, le=10, description="Spectral index of the primordial power spectrum.")
    h_scaled_units: bool = Field(
        True,
        description="Units lengths and masses carry 1/h (GADGET's Mpc/h, 1e10 Msun/h): H0 = 100 in km/s per "
        "Units length; false: H0 = 100 h.",
    )

    @model_validator(mode="after")
    def _baryons(self):
        if self.Omega_b > self.Omega_m:
            raise ValueError(f"Omega_b ({self.Omega_b}) must not exceed Omega_m ({self.Omega_m})")
        return self

    def model(self):
        """The :class:`eunha.cosmology.Cosmology` these parameters describe."""
        from ..cosmology import Cosmology

        return Cosmology(Omega_m=self.Omega_m, Omega_lambda=self.Omega_lambda, h=self.h, Omega_b=self.Omega_b,
                         Omega_r=self.Omega_r, sigma8=self.sigma8, n_s=self.n_s)


class RestartsSection(_Section):
    """Restart files (eunha.io.restart): the complete state, to continue a run bit for bit (`eunha run --restart`)."""

    enabled: bool = Field(True, description="Write restart files.")
    interval_wall_minutes: float = Field(60.0, gt=0, description="Wall-clock minutes between restart files.")
    keep: int = Field(2, ge=1, le=1000, description="Number of restart files kept (oldest removed first).")
    directory: str | None = Field(None, description="Restart directory; default <output directory>/restart.")
    on_signal: bool = Field(
        True, description="On SIGTERM / SIGINT write a restart file and stop cleanly (batch wall-clock limits)."
    )
    last_good_copy: bool = Field(
        False, description="Keep an in-memory copy of the state at the last step where all particles were "
        "synchronised, written as a restart file if a NaN or inf stops the run. Costs one copy of every particle's "
        "restart fields (about 230 bytes per gas particle in an adiabatic SPH run); without it the run stops with "
        "the error and the periodic restart files stay as they were.")


def _registered(value: str, module: str) -> str:
    """``value`` must name a model of the registry ``<module>.MODELS`` (or ``SCHEMES`` for hydro)."""
    import importlib

    mod = importlib.import_module(f"eunha.{module}")
    registry = getattr(mod, "SCHEMES", None) if module == "hydro" else mod.MODELS
    if value not in registry:
        raise ValueError(f"{value!r} is not registered; known: {', '.join(sorted(registry))}")
    return value


class _ModelSection(_Section):
    """A subgrid family's section: ``model`` names an entry of the family's registry (``eunha.<family>.MODELS``)."""

    _family: ClassVar[str] = ""

    @field_validator("model", check_fields=False)
    @classmethod
    def _model(cls, v):
        return _registered(v, cls._family)


class CoolingSection(_ModelSection):
    """Radiative cooling and heating of the gas (eunha.cooling; paper section 5.1)."""

    _family = "cooling"
    model: str = Field(
        "none", description="Cooling model (eunha.cooling.MODELS); none: adiabatic gas; cloudy_tables: the paper's "
        "tabulated CLOUDY heating and cooling with a UV background from z_reionisation and self-shielding.",
    )
    tables_dir: str | None = Field(
        None, description="Directory of the Grackle-format CLOUDY tables; null: $EUNHA_DATA_DIR, then the user data "
        "directory (`eunha data fetch` downloads them there).",
    )
    hydrogen_mass_fraction: float = Field(
        0.716, gt=0, le=1, description="X of the gas composition the tables assume (n_He/n_H = 0.1): used for n_H "
        "and the molecular weight.",
    )
    solar_metallicity: float = Field(0.01295, gt=0, lt=1, description="Z_sun; metal rates scale with Z / Z_sun.")
    z_reionisation: float = Field(8.9, ge=0, description="Redshift of instantaneous reionisation (UV background on).")
    self_shielding_nH_cm3: float | None = Field(
        0.014, gt=0, description="Gas above this n_H (cm^-3) is shielded from the UV background; null: no shielding.",
    )
    integrator: Literal["table", "substeps", "exact"] = Field(
        "table", description="table: exact integration on a lattice (Townsend 2009): the time to cross each 0.02 "
        "dex cell in u tabulated per (n_H, Z) column, a step walks the cells for its dt and stops at an "
        "equilibrium (fast; T within 0.2% of the exact solution on the example boxes; the hydro du/dt acts before "
        "it, operator split: examples/cooling/README.md); substeps: the paper's eq. 34, T(t + dt) from `substeps` sub-steps "
        "of dt/substeps for each particle, with the hydro du/dt as a source; exact: converged quadrature (the "
        "reference).",
    )
    substeps: int = Field(100, ge=1, le=100000, description="Sub-steps of the paper's temperature update (eq. 34), "
                          "integrator substeps.")
    timestep_factor: float | None = Field(
        None, gt=0, description="Time-step limit dt <= timestep_factor * t_cool; null: none (the sub-cycled update "
        "stays stable for any step).",
    )
    temperature_floor_K: float = Field(10.0, gt=0, description="Temperature floor (K); the tables start at 10 K.")


class StarFormationSection(_ModelSection):
    """Star formation (eunha.star_formation; paper section 5.2)."""

    _family = "star_formation"
    model: str = Field(
        "none", description="Star formation model (eunha.star_formation.MODELS); none: no stars form; katz92: the "
        "paper's Katz (1992) recipe (eq. 30-32), which needs a cooling model and gas.",
    )
    density_threshold_nH_cm3: float | None = Field(
        0.1, gt=0, description="Gas forms stars only above this n_H = X rho / m_H (cm^-3, physical; X is "
        "Cooling.hydrogen_mass_fraction); null: no density criterion.",
    )
    overdensity_threshold: float | None = Field(
        57.5, gt=0, description="Cosmological runs: gas forms stars only above this multiple of the mean baryon "
        "density at that redshift; null: no overdensity criterion (ignored in non-cosmological runs).",
    )
    temperature_threshold_K: float | None = Field(
        1.0e4, gt=0, description="Gas forms stars only below this temperature (K, from the cooling model's "
        "molecular weight); null: no temperature criterion.",
    )
    converging_flow: bool = Field(True, description="Gas forms stars only where the velocity divergence is negative.")
    efficiency: float = Field(
        0.0333, gt=0, le=1, description="c* of P = 1 - exp(-c* dt / t_dyn), t_dyn = (G rho)^(-1/2) (paper eq. 30-32).",
    )
    seed: int = Field(1, ge=0, lt=2**31, description="Seed of the counter-based random stream (particle ID, step).")


class FeedbackSection(_ModelSection):
    """Stellar feedback (eunha.feedback; paper section 5.3)."""

    _family = "feedback"
    model: str = Field(
        "none", description="Feedback model (eunha.feedback.MODELS); none: no feedback; okamoto08: the paper's "
        "stochastic SN II feedback with metal enrichment (eq. 33), for star particles with a birth time and mass.",
    )
    data_dir: str | None = Field(
        None, description="Directory holding the yield (ww95_elements.csv) and lifetime "
        "(tms_hpt2000_raiteri1996.csv) tables, directly or in yields/ and lifetimes/; null: $EUNHA_DATA_DIR, then "
        "the user data directory.",
    )
    imf_min_mass: float = Field(0.1, gt=0, description="Lower mass limit of the Kroupa (2001) IMF (Msun).")
    imf_max_mass: float = Field(100.0, gt=0, description="Upper mass limit of the Kroupa (2001) IMF (Msun).")
    sn_min_mass: float = Field(8.0, gt=0, description="Least massive SN II progenitor (Msun).")
    sn_max_mass: float = Field(100.0, gt=0, description="Most massive SN II progenitor (Msun).")
    lifetimes: Literal["hpt2000", "raiteri1996"] = Field(
        "hpt2000", description="Stellar lifetimes: Hurley, Pols & Tout (2000) main sequence, or Raiteri et al. (1996).",
    )
    energy_per_sn_erg: float = Field(1.0e51, gt=0, description="Energy of one SN II (erg).")
    n_ngb: int = Field(
        32, ge=1, le=1024, description="Gas neighbours of a star that share its energy, metals and ejecta "
        "(SPH kernel weights over the n_ngb nearest).",
    )
    return_mass: bool = Field(True, description="Return the SN ejecta's mass from the star to the gas.")
    max_star_timestep_Myr: float | None = Field(
        1.0, gt=0, description="Largest step of a star particle while it still has SN II to come (resolves "
        "the explosion time, eq. 33); null: no limit.",
    )
    seed: int = Field(2, ge=0, lt=2**31, description="Seed of the counter-based random stream of the explosions.")


class HydroSection(_Section):
    """Hydrodynamics: entropy-conserving SPH (paper section 3, Springel & Hernquist 2002)."""

    enabled: bool = Field(True, description="Compute hydrodynamic forces on gas particles.")
    scheme: str = Field(
        "entropy_sph", description="Hydro scheme (eunha.hydro.SCHEMES); entropy_sph: the paper's entropy-conserving "
        "SPH; entropy_sph_ac: the same with artificial conduction (Price 2008) and a Cullen & Dehnen (2010) viscosity "
        "switch, so that contact discontinuities mix (eunha.hydro.entropy_sph_ac.scheme)."
    )
    kernel: Literal["cubic_spline", "wendland_c2"] = Field(
        "cubic_spline", description="Smoothing kernel: cubic_spline (Monaghan 1992, the paper's) or wendland_c2 "
        "(Dehnen & Aly 2012; give it about twice the neighbours, n_ngb ~ 100 in 3D).")
    gamma: float = Field(5.0 / 3.0, gt=1.0, le=10.0, description="Adiabatic index; must be > 1.")
    n_ngb: int = Field(
        32,
        ge=2,
        le=1024,
        description="Number of nearest neighbours, counting the particle itself; the smoothing length "
        "(kernel support radius) is the distance to the n_ngb-th nearest gas particle (paper section 3.3).",
    )
    alpha_viscosity: float = Field(
        1.0, ge=0.0, le=10.0, description="Artificial viscosity alpha (paper eq. 22); with entropy_sph_ac the "
        "maximum alpha_max of the viscosity switch.")
    balsara_switch: bool = Field(False, description="Multiply the viscosity by the Balsara (1995) shear limiter.")
    min_density: float = Field(
        0.0, ge=0.0, description="Floor on the SPH density (internal units); 0 disables the floor."
    )
    energy_correction: bool = Field(
        True,
        description="Make the entropy equation consistent with the nearest-neighbour smoothing length: adds "
        "-(gamma-1) A/rho (drho/dh) (dh/dt_kNN - h div v / ndim) to dA/dt, so total energy is conserved "
        "(eunha.hydro.entropy_sph.scheme); off = the paper's scheme, in which entropy changes only through viscosity "
        "(a random 3D particle set gains ~3% of its energy in 0.2 time units without it: benchmarks/defaults.py).",
    )
    conduction_alpha: float = Field(
        1.0, ge=0.0, le=10.0, description="entropy_sph_ac only: artificial conduction coefficient alpha_c of "
        "du/dt = sum_j m_j alpha_c (1 - max(alpha_i, alpha_j) / alpha_max) v_c (u_i - u_j) Fbar_ij / rho_ij, "
        "v_c = sqrt(|P_i - P_j| / rho_ij) (Price 2008; 1 as in PHANTOM; off where the viscosity switch is on, as in "
        "SPHENIX); 0 switches conduction off.",
    )
    viscosity_alpha_min: float = Field(
        0.5, ge=0.0, le=10.0, description="entropy_sph_ac only: floor alpha_min of the per-particle viscosity "
        "alpha_i of the Cullen & Dehnen (2010) switch (with viscosity_balsara the floor is removed in shear flows; "
        "keeps the 1D Riemann problems near the paper scheme's errors).",
    )
    viscosity_alpha_max: float | None = Field(
        2.0, ge=0.0, le=10.0, description="entropy_sph_ac only: maximum alpha_max of the viscosity switch (2 as in "
        "SPHENIX); null: alpha_viscosity.",
    )
    viscosity_balsara: bool = Field(
        True, description="entropy_sph_ac only: multiply the switched viscosity by the Balsara (1995) factor, as "
        "SPHENIX does (balsara_switch: true also turns it on).",
    )
    viscosity_decay_length: float = Field(
        0.1, ge=0.0, le=10.0, description="entropy_sph_ac only: decay length l of the viscosity switch, alpha_i "
        "decays to its local value on tau = h / (2 l v_sig) (h the support radius; 0.1: tau = 5 h / v_sig, near "
        "SWIFT SPHENIX's 4 h / v_sig); 0: no decay.",
    )

    @field_validator("gamma", "alpha_viscosity", "min_density", "conduction_alpha", "viscosity_alpha_min",
                     "viscosity_decay_length")
    @classmethod
    def _fin(cls, v, info):
        return _finite(v, info.field_name)

    @field_validator("viscosity_alpha_max")
    @classmethod
    def _fin_opt(cls, v, info):
        return v if v is None else _finite(v, info.field_name)

    @field_validator("scheme")
    @classmethod
    def _scheme(cls, v):
        return _registered(v, "hydro")


class ExternalPotential(_Section):
    """One external potential term (``Gravity.external`` list)."""

    type: Literal["hernquist"] = Field(..., description="Kind of potential (eunha.gravity.EXTERNAL_POTENTIALS).")
    mass: float = Field(..., gt=0, description="Total mass (internal units).")
    scale_length: float = Field(..., gt=0, description="Hernquist scale length a (internal units).")
    centre: list[float] = Field(default_factory=lambda: [0.0, 0.0, 0.0], description="Centre [x, y, z].")

    @field_validator("centre")
    @classmethod
    def _c(cls, v):
        if len(v) != 3:
            raise ValueError("centre must have three components")
        for x in v:
            _finite(x, "centre")
        return v


class GravitySection(_Section):
    """Self-gravity: tree for isolated boxes, TreePM for periodic cubes (eunha.gravity), plus external terms."""

    enabled: bool = Field(False, description="Compute self-gravity for all particle types.")
    G: float | None = Field(
        None, gt=0, description="Gravitational constant in internal units; null: the physical value for Units."
    )
    softening: float = Field(
        0.0, ge=0, description="Plummer-equivalent softening eps (internal length units; spline support 2.8 eps)."
    )
    theta: float = Field(0.5, gt=0, le=1.5, description="Barnes-Hut opening angle.")
    criterion: Literal["geometric", "relative"] = Field("geometric", description="Tree opening criterion.")
    pm_grid: int | None = Field(None, ge=8, le=4096, description="PM mesh cells per side (periodic); null: auto.")
    pm_smoothing_cells: float = Field(
        1.25, ge=0.5, le=8.0,
        description="TreePM split scale r_s in PM cells (GADGET's ASMTH); larger is more accurate and slower.",
    )
    long_range_step: bool = Field(
        True,
        description="TreePM: the long-range PM force is computed and kicked only on the largest step (every "
        "TimeIntegration.max_step, all particles synchronised), the short-range tree force on each particle's own "
        "step (GADGET-2); false: PM for the active particles at every step.",
    )
    pm_cutoff: float = Field(
        4.5, ge=2.0, le=10.0,
        description="Short-range cut-off r_cut in units of r_s (GADGET's RCUT): the short-range force neglected "
        "beyond it is 1.8% of the pair force at 4.5, 0.04% at 6 (measured effect: examples/zeldovich).",
    )
    eta_acceleration: float = Field(
        0.2, gt=0, description="Step criterion dt = eta_acceleration sqrt(eps / |a|) (needs softening > 0)."
    )
    eta_velocity: float = Field(
        0.0, ge=0, description="Step criterion dt = eta_velocity eps / |v| (paper eq. 26); 0 switches it off."
    )
    softening_max_physical: float | None = Field(
        None,
        gt=0,
        description="Cosmological runs: the comoving softening is capped so that the physical one a*eps never "
        "exceeds this (internal length units); null: eps stays comoving.",
    )
    external: list[ExternalPotential] = Field(default_factory=list, description="External potential terms.")


class TimeIntegrationSection(_Section):
    """Kick-drift-kick leapfrog on an integer power-of-two timeline (paper section 4, eq. 29)."""

    time_begin: float = Field(0.0, description="Start time (internal units).")
    time_end: float = Field(..., description="End time (internal units); must be after time_begin.")
    courant: float = Field(0.15, gt=0.0, le=1.0, description="Courant factor C of dt = C h / v_sig (eq. 27).")
    max_step: float | None = Field(
        None, gt=0.0, description="Largest allowed step (internal time units); default (time_end - time_begin)/16."
    )
    max_level: int = Field(
        40,
        ge=4,
        le=60,
        description="Depth of the integer timeline: the smallest possible step is (time_end - time_begin) / 2**max_level.",
    )
    max_steps: int = Field(10_000_000, ge=1, description="Abort after this many steps (a runaway guard).")
    individual_steps: bool = Field(
        True,
        description="Individual power-of-two block steps (each particle its own bin, paper section 4; GADGET's and "
        "SWIFT's default); false: one global step, the smallest of all particles' criteria.",
    )
    limiter: bool = Field(
        True,
        description="Saitoh & Makino (2009) time-step limiter: neighbours differ by at most 2 bins, and "
        "inactive neighbours of a particle with a much shorter step are woken up at once.",
    )

    @field_validator("time_begin", "time_end", "courant", "max_step")
    @classmethod
    def _fin(cls, v, info):
        return _finite(v, info.field_name)

    @model_validator(mode="after")
    def _order(self):
        if self.time_end <= self.time_begin:
            raise ValueError(
                f"time_end ({self.time_end}) must be after time_begin ({self.time_begin})"
            )
        return self


class OutputSection(_Section):
    """Snapshots and logs."""

    directory: str | None = Field(
        None, description="Output directory; default output/<Run.name> under the working directory."
    )
    basename: str = Field("snapshot", pattern=r"^[A-Za-z0-9_.-]+$", description="Snapshot file name prefix.")
    times: list[float] = Field(
        default_factory=list,
        description="Simulation times (scale factors in cosmological runs) at which snapshots are written; a "
        "snapshot is always written at time_end.",
    )
    redshifts: list[float] = Field(
        default_factory=list, description="Cosmological runs: also write snapshots at these redshifts."
    )
    files_per_snapshot: int = Field(
        1, ge=1, le=4096, description="Split each snapshot into this many files (NumFilesPerSnapshot)."
    )
    swiftsimio_view: bool = Field(
        False, description="Also write <snapshot>.swift.hdf5, a few-kB SWIFT-metadata view of each snapshot that "
        "swiftsimio.load reads (eunha.io.swift_view).",
    )
    progress_bar: bool = Field(
        True, description="Live progress bar (tqdm) when the log goes to a terminal; the step log is always written."
    )
    initial_snapshot: bool = Field(False, description="Also write a snapshot of the initial conditions.")
    log_every: int = Field(100, ge=1, description="Write a progress line to the log every this many steps.")
    check_after_run: bool = Field(
        True, description="Run the problem's analytic comparison (figure + errors) at the end, where one exists."
    )

    @field_validator("times", "redshifts")
    @classmethod
    def _fin_times(cls, v, info):
        for t in v:
            _finite(t, info.field_name)
            if info.field_name == "redshifts" and t <= -1:
                raise ValueError(f"redshifts must be > -1, got {t}")
        return sorted(v)


class Parameters(_Section):
    """A complete run description (one YAML file)."""

    Run: RunSection = Field(default_factory=RunSection)
    Units: UnitsSection = Field(default_factory=UnitsSection)
    InitialConditions: InitialConditions
    Hydro: HydroSection = Field(default_factory=HydroSection)
    Gravity: GravitySection = Field(default_factory=GravitySection)
    TimeIntegration: TimeIntegrationSection
    Output: OutputSection = Field(default_factory=OutputSection)
    Cosmology: CosmologySection = Field(default_factory=CosmologySection)
    Restarts: RestartsSection = Field(default_factory=RestartsSection)
    Cooling: CoolingSection = Field(default_factory=CoolingSection)
    StarFormation: StarFormationSection = Field(default_factory=StarFormationSection)
    Feedback: FeedbackSection = Field(default_factory=FeedbackSection)

    def output_times(self) -> list[float]:
        """Every snapshot time on the run's clock (scale factors in cosmological runs), sorted."""
        times = set(self.Output.times) | {self.TimeIntegration.time_end}
        times |= {1.0 / (1.0 + z) for z in self.Output.redshifts}
        return sorted(times)

    @model_validator(mode="after")
    def _cross_checks(self):
        ti = self.TimeIntegration
        ic = self.InitialConditions
        problem = PROBLEMS.get(ic.type)
        cosmo = self.Cosmology
        if cosmo.enabled:
            if ti.time_begin <= 0 or ti.time_end > 10:
                raise ValueError(f"with Cosmology.enabled, TimeIntegration.time_begin and time_end are scale "
                                 f"factors in (0, 10]; got {ti.time_begin} and {ti.time_end}")
            box = self.Run.box_vector()
            if self.Run.dimension != 3 or not self.Run.periodic or not (box[0] == box[1] == box[2]):
                raise ValueError("Cosmology.enabled needs Run.dimension = 3, Run.periodic = true and a cubic box")
            if not self.Gravity.enabled:
                raise ValueError("Cosmology.enabled needs Gravity.enabled = true")
        else:
            if problem is not None and problem.needs_cosmology:
                raise ValueError(f"InitialConditions.type {ic.type} needs Cosmology.enabled = true")
            if self.Output.redshifts:
                raise ValueError("Output.redshifts needs Cosmology.enabled = true (use Output.times)")
        if problem is not None:
            # the problem's own cross-checks (eunha.problems.<type>.check_parameters)
            problem.check_parameters(self)
        for t in self.output_times():
            if t < ti.time_begin or t > ti.time_end:
                raise ValueError(
                    f"Output.times / redshifts: {t} lies outside [time_begin, time_end] = "
                    f"[{ti.time_begin}, {ti.time_end}]"
                )
        if self.Gravity.enabled and self.Run.periodic:
            box = self.Run.box_vector()
            if not (box[0] == box[1] == box[2]) or self.Run.dimension != 3:
                raise ValueError("Gravity with periodic boundaries (TreePM) needs a 3D cubic box")
        return self
