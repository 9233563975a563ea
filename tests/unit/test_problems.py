"""The test-problem registry (eunha.problems): one module per InitialConditions.type, everything through it.

* the registry and the schema's InitialConditions union hold the same types, each model with its type literal;
* a problem defined in one place (the module-level ``TOY`` below) and registered at run time is accepted by
  the parameter loading, listed in the template, cross-checked, counted for the memory check, built, and
  post-run checked; unregistering it leaves the schema as it was;
* the import order does not matter, and ``import eunha.config`` stays free of the heavy numerics.
"""

import subprocess
import sys
import typing
from typing import Literal

import numpy as np
import pytest
from pydantic import Field

import eunha.ics as ics
from eunha.analysis.post_run import POST_RUN, post_run
from eunha.config import ConfigError, load_parameters, parameters_template, validate_parameters
from eunha.config.schema import Parameters, SedovICs
from eunha.config.section import _Section
from eunha.problems import BUILTIN, PROBLEMS, Problem, register_problem, unregister_problem

BUILTIN_TYPES = ["riemann", "sedov", "plummer", "two_body", "file", "cosmological", "zeldovich", "glass",
                 "uniform_box", "single_population", "gresho", "kelvin_helmholtz", "disc_galaxy"]


def _union_types() -> list[str]:
    ann = Parameters.model_fields["InitialConditions"].annotation
    return [m.model_fields["type"].default for m in typing.get_args(ann)]


def test_registry_covers_every_ic_type_of_the_schema():
    assert [p.name for p in BUILTIN] == BUILTIN_TYPES
    assert _union_types() == list(PROBLEMS) == BUILTIN_TYPES
    for name, problem in PROBLEMS.items():
        field = problem.parameters.model_fields["type"]
        assert typing.get_origin(field.annotation) is Literal
        assert typing.get_args(field.annotation) == (name,)
        assert field.default == name
        assert issubclass(problem.parameters, _Section)
    # the schema re-exports the models (tests and examples import them from there)
    assert PROBLEMS["sedov"].parameters is SedovICs
    assert set(POST_RUN) == {"riemann", "sedov", "plummer", "two_body", "zeldovich"}
    assert ics.GENERATORS["sedov"] is PROBLEMS["sedov"].build


def test_loader_knows_every_tag():
    # eunha.config.loader drops the discriminator tag from error locations with its own list of tags
    from eunha.config.loader import _union_tags

    assert set(BUILTIN_TYPES) <= _union_tags()


def test_a_model_without_its_type_literal_is_refused():
    with pytest.raises(TypeError, match="type: Literal"):
        Problem(name="not_sedov", parameters=SedovICs, build=lambda params: {})


# ---------------------------------------------------------------------- a problem in one place
class ToyLatticeICs(_Section):
    """Toy problem of the registry test: uniform gas on a cubic lattice."""

    type: Literal["toy_lattice"] = "toy_lattice"
    particles_per_side: int = Field(4, ge=2, le=64, description="Lattice particles per box side.")
    density: float = Field(1.0, gt=0, description="Gas density.")
    pressure: float = Field(1.0, gt=0, description="Gas pressure.")


def _toy_build(params):
    from eunha.particles import ParticleSet

    ic = params.InitialConditions
    n = ic.particles_per_side
    box = np.asarray(params.Run.box_vector())
    g = (np.arange(n) + 0.5) / n
    pos = np.stack([a.ravel() for a in np.meshgrid(g, g, g, indexing="ij")], axis=1) * box
    m = ic.density * float(np.prod(box)) / n**3
    gas = ParticleSet.from_arrays("gas", pos=pos, vel=np.zeros_like(pos), mass=np.full(n**3, m),
                                  ids=np.arange(1, n**3 + 1, dtype=np.int64), rho=np.full(n**3, ic.density),
                                  entropy=np.full(n**3, ic.pressure / ic.density ** params.Hydro.gamma))
    return {"gas": gas}


def _toy_checks(params):
    if params.Run.dimension != 3:
        raise ValueError("InitialConditions.type toy_lattice needs Run.dimension = 3")


TOY = Problem(
    name="toy_lattice",
    parameters=ToyLatticeICs,
    build=_toy_build,
    particle_counts=lambda params: {"gas": params.InitialConditions.particles_per_side**3},
    check_parameters=_toy_checks,
    post_run=lambda params, summary: {"snapshots": len(summary.snapshots)},
)

TOY_FILE = """\
Run: {name: toy, dimension: 3, box_size: 2.0, periodic: true}
InitialConditions: {type: toy_lattice, particles_per_side: 3, density: 2.0}
Gravity: {enabled: false}
TimeIntegration: {time_end: 0.1}
"""


@pytest.fixture
def toy():
    register_problem(TOY)
    try:
        yield TOY
    finally:
        unregister_problem(TOY.name)


def test_registered_problem_goes_through_every_path(toy, tmp_path):
    path = tmp_path / "toy.yml"
    path.write_text(TOY_FILE)
    params = load_parameters(path)
    assert isinstance(params.InitialConditions, ToyLatticeICs)
    assert params.InitialConditions.density == 2.0
    assert "# --- type: toy_lattice --- Toy problem of the registry test" in parameters_template()
    assert "toy_lattice" in _union_types()
    # the model's own validation and the problem's cross-checks
    with pytest.raises(ConfigError, match="particles_per_sid"):
        load_parameters(path, ["InitialConditions:particles_per_sid=3"])
    with pytest.raises(ConfigError, match="toy_lattice needs Run.dimension = 3"):
        load_parameters(path, ["Run:dimension=2", "Run:periodic=false"])
    # assignment validation of the rebuilt model
    params.InitialConditions = {"type": "toy_lattice", "particles_per_side": 2}
    assert isinstance(params.InitialConditions, ToyLatticeICs)
    params = load_parameters(path)
    assert validate_parameters(params.model_dump(mode="json")) == params
    # memory estimate, construction, post-run check
    assert ics.expected_particle_counts(params) == {"gas": 27}
    ics.check_memory(params)
    parts = ics.make_initial_conditions(params)
    assert set(parts) == {"gas"} and len(parts["gas"]) == 27
    np.testing.assert_allclose(parts["gas"].mass.sum(), 2.0 * 2.0**3)
    assert ics.GENERATORS["toy_lattice"] is _toy_build

    class Summary:
        snapshots = ["a", "b"]

    assert post_run(params, Summary()) == {"snapshots": 2}


def test_schema_is_restored_after_unregistering():
    register_problem(TOY)
    unregister_problem(TOY.name)
    assert "toy_lattice" not in PROBLEMS
    assert _union_types() == BUILTIN_TYPES
    assert "toy_lattice" not in parameters_template()
    with pytest.raises(ConfigError, match="does not match any of the expected tags"):
        validate_parameters({"InitialConditions": {"type": "toy_lattice"}, "TimeIntegration": {"time_end": 1}})


def test_registry_refuses_duplicates_and_builtin_removal():
    with pytest.raises(ValueError, match="already registered"):
        register_problem(PROBLEMS["sedov"])
    with pytest.raises(ValueError, match="built-in"):
        unregister_problem("sedov")


# ---------------------------------------------------------------------- imports
@pytest.mark.parametrize("module", ["eunha.problems.sedov", "eunha.problems", "eunha.config",
                                    "eunha.config.section", "eunha.ics", "eunha.analysis.post_run"])
def test_any_import_order_and_light_config(module):
    code = (f"import sys, {module}\n"
            "import eunha.config.schema as s\n"
            "assert list(s.PROBLEMS) == " + repr(BUILTIN_TYPES) + "\n"
            "heavy = [m for m in ('numba', 'scipy', 'h5py', 'camb', 'eunha.gravity') if m in sys.modules]\n"
            "print(','.join(heavy))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "", f"importing {module} loads {out.stdout.strip()}"


def test_gravitational_constant_is_neutral():
    from eunha.constants import gravitational_constant

    params = validate_parameters({"InitialConditions": {"type": "plummer"}, "Run": {"periodic": False},
                                  "Gravity": {"enabled": True}, "TimeIntegration": {"time_end": 1}})
    assert gravitational_constant(params) == pytest.approx(6.6743e-8)
    params.Gravity.G = 2.0
    assert gravitational_constant(params) == 2.0
