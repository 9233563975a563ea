"""Bad input tried systematically: every malformed parameter or IC file ends with exit status 2 and one line.

``eunha check`` and ``eunha run`` are called in-process (``eunha.cli.main``) for speed.  Every generated
parameter file is invalid by construction (one invalidating mutation of a valid file, or text that cannot be
a parameter file), so the expected outcome is always exit status 2 with a single ``eunha: error:`` line on
stderr, and never an exception escaping ``main``.
"""

import math

import h5py
import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from eunha.cli import main

#: examples per hypothesis target (issue 6 asks for at least 200)
N_EXAMPLES = 200

BASE = {
    "Run": {"name": "fuzz", "dimension": 3, "periodic": False, "seed": 1},
    "InitialConditions": {"type": "plummer", "particles": 100, "mass": 1.0, "scale_radius": 1.0},
    "Hydro": {"enabled": False},
    "Gravity": {"enabled": True, "G": 1.0, "softening": 0.02, "theta": 0.5},
    "TimeIntegration": {"time_end": 0.1, "max_step": 0.01},
}

#: (section, key) of numeric parameters of the base file
NUMERIC = [("Run", "seed"), ("Run", "box_size"), ("InitialConditions", "particles"),
           ("InitialConditions", "mass"), ("InitialConditions", "scale_radius"), ("Gravity", "softening"),
           ("Gravity", "theta"), ("Gravity", "G"), ("TimeIntegration", "time_end"),
           ("TimeIntegration", "max_step"), ("Units", "length_in_cm"), ("Units", "mass_in_g")]
#: float parameters (NaN and inf must be refused)
FLOATS = [k for k in NUMERIC if k[1] not in ("seed", "particles")]
SECTIONS = ["Run", "Units", "InitialConditions", "Hydro", "Gravity", "TimeIntegration", "Output"]


def _with(section, key, value):
    doc = {s: dict(v) for s, v in BASE.items()}
    doc.setdefault(section, {})[key] = value
    return doc


def _dump(doc) -> bytes:
    return yaml.safe_dump(doc, sort_keys=False).encode()


_not_numeric = st.one_of(
    st.sampled_from(["abc", "", "1,5", "one", "0x", "--1", "[1]"]),
    st.lists(st.integers(), min_size=1, max_size=3),
    st.dictionaries(st.sampled_from(["a", "b"]), st.integers(), min_size=1, max_size=2),
)
_wrong_type = st.builds(lambda k, v: _dump(_with(*k, v)), st.sampled_from(NUMERIC), _not_numeric)
_unknown_section = st.builds(
    lambda name, v: _dump({**BASE, name: {"x": v}}),
    st.text("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=12).filter(
        lambda n: n not in SECTIONS),
    st.integers(),
)
_unknown_key = st.builds(
    lambda sec, key: _dump(_with(sec, key, 1)),
    st.sampled_from(["Run", "Gravity", "TimeIntegration", "Hydro"]),
    st.sampled_from(["sede", "Seed", "time-end", "softening_kpc", "x", "eta"]),
)
_non_finite = st.builds(lambda k, v: _dump(_with(*k, v)), st.sampled_from(FLOATS),
                        st.sampled_from([math.nan, math.inf, -math.inf]))
_huge = st.builds(lambda n: _dump(_with("InitialConditions", "particles", n)),
                  st.integers(min_value=10**8 + 1, max_value=10**40))
_negative_time = st.builds(lambda t: _dump(_with("TimeIntegration", "time_end", t)),
                           st.floats(max_value=0.0, allow_nan=False, allow_infinity=False))
_empty = st.sampled_from([b"", b" ", b"\n\n", b"# only a comment\n", b"---\n", b"...\n", b"~\n", b"null\n"])
_garbage = st.binary(max_size=200)
_text = st.text(max_size=200).map(lambda s: s.encode("utf-8", "surrogatepass"))


def _deep(depth: int, kind: str) -> bytes:
    if kind == "list":
        return ("Run: " + "[" * depth + "]" * depth + "\n").encode()
    if kind == "flow":
        return ("Run: " + "{a: " * depth + "1" + "}" * depth + "\n").encode()
    return ("".join("  " * i + f"k{i}:\n" for i in range(depth)) + "  " * depth + "x: 1\n").encode()


_deep_nesting = st.builds(_deep, st.integers(min_value=20, max_value=3000),
                          st.sampled_from(["list", "flow", "block"]))

BAD_PARAMETER_FILES = st.one_of(_wrong_type, _unknown_section, _unknown_key, _non_finite, _huge,
                                _negative_time, _empty, _garbage, _text, _deep_nesting)


def _assert_clean_failure(rc, err):
    lines = err.strip().splitlines()
    assert rc == 2, err
    assert len(lines) == 1 and lines[0].startswith("eunha: error: "), err
    assert "Traceback" not in err


def test_base_file_is_valid(tmp_path, capsys):
    path = tmp_path / "p.yml"
    path.write_bytes(_dump(BASE))
    assert main(["check", str(path)]) == 0
    assert capsys.readouterr().err == ""


@settings(max_examples=N_EXAMPLES, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(content=BAD_PARAMETER_FILES)
def test_check_refuses_bad_parameter_files(tmp_path, capsys, content):
    path = tmp_path / "params.yml"
    path.write_bytes(content)
    capsys.readouterr()
    rc = main(["check", str(path)])
    _assert_clean_failure(rc, capsys.readouterr().err)


@settings(max_examples=N_EXAMPLES, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(override=st.one_of(
    st.text(max_size=40),
    st.builds(lambda k, v: f"{k[0]}:{k[1]}={v}", st.sampled_from(NUMERIC),
              st.sampled_from([".nan", ".inf", "-1e400", "abc", "[", "{a: 1}", "-5", "!!binary aGk="])),
))
def test_check_refuses_bad_overrides(tmp_path, capsys, override):
    path = tmp_path / "params.yml"
    path.write_bytes(_dump(BASE))
    capsys.readouterr()
    try:
        rc = main(["check", str(path), "-P", override])
    except SystemExit as exc:  # argparse refuses an option-like value ("-x") itself, with status 2
        assert exc.code == 2
        return
    err = capsys.readouterr().err
    if rc == 0:  # a harmless override (e.g. "-P Gravity:theta=-5" is not harmless, "Run:name=x" is)
        assert err == ""
        return
    _assert_clean_failure(rc, err)


# -- initial-condition files ----------------------------------------------------------------------------

N_IC = 64


def _ic_arrays():
    rng = np.random.default_rng(3)
    return {
        "Coordinates": rng.uniform(0.1, 0.9, (N_IC, 3)),
        "Velocities": np.zeros((N_IC, 3)),
        "Masses": np.full(N_IC, 1.0 / N_IC),
        "ParticleIDs": np.arange(1, N_IC + 1, dtype=np.int64),
    }


def _defect(name, a):
    if name == "missing_coordinates":
        del a["Coordinates"]
    elif name == "missing_masses":
        del a["Masses"]
    elif name == "short_velocities":
        a["Velocities"] = a["Velocities"][:-1]
    elif name == "short_ids":
        a["ParticleIDs"] = a["ParticleIDs"][:-3]
    elif name == "nan_position":
        a["Coordinates"][7, 1] = np.nan
    elif name == "inf_velocity":
        a["Velocities"][2, 0] = np.inf
    elif name == "outside_box":
        a["Coordinates"][5, 2] = 1.5
    elif name == "negative_position":
        a["Coordinates"][0, 0] = -1e-9
    elif name == "duplicate_ids":
        a["ParticleIDs"][10] = a["ParticleIDs"][11]
    elif name == "zero_mass":
        a["Masses"][4] = 0.0
    elif name == "negative_mass":
        a["Masses"][4] = -1.0
    elif name == "wrong_shape":
        a["Coordinates"] = a["Coordinates"].reshape(-1)[: 2 * N_IC].reshape(N_IC // 2, 4)
    elif name == "empty":
        a = {k: v[:0] for k, v in a.items()}
    return a


DEFECTS = ["missing_coordinates", "missing_masses", "short_velocities", "short_ids", "nan_position",
           "inf_velocity", "outside_box", "negative_position", "duplicate_ids", "zero_mass", "negative_mass",
           "wrong_shape", "empty", "not_hdf5", "missing_file", "no_particle_group"]


def _write_ic(path, defect):
    if defect == "missing_file":
        return
    if defect == "not_hdf5":
        path.write_bytes(b"\x89HDF\r\n garbage" * 20)
        return
    with h5py.File(path, "w") as f:
        f.create_group("Header").attrs["MassTable"] = np.zeros(6)
        if defect == "no_particle_group":
            return
        g = f.create_group("PartType1")
        for k, v in _defect(defect, _ic_arrays()).items():
            g.create_dataset(k, data=v)


def _run_params(tmp_path, ic_path):
    doc = {
        "Run": {"name": "ic", "dimension": 3, "periodic": True, "box_size": 1.0},
        "InitialConditions": {"type": "file", "path": str(ic_path)},
        "Hydro": {"enabled": False},
        "Gravity": {"enabled": True, "softening": 0.05},
        "TimeIntegration": {"time_end": 0.01, "max_step": 0.01},
        "Output": {"initial_snapshot": True, "check_after_run": False},
    }
    p = tmp_path / "run.yml"
    p.write_bytes(_dump(doc))
    return p


@pytest.mark.parametrize("defect", DEFECTS)
def test_run_refuses_bad_ic_files(tmp_path, capsys, defect):
    ic = tmp_path / "ics.hdf5"
    _write_ic(ic, defect)
    params = _run_params(tmp_path, ic)
    out = tmp_path / "out"
    capsys.readouterr()
    rc = main(["run", str(params), "--output-dir", str(out), "--quiet"])
    _assert_clean_failure(rc, capsys.readouterr().err)
    assert not out.exists() or not list(out.glob("*.hdf5"))  # refused before any snapshot is written


def test_valid_ic_file_runs(tmp_path, capsys):
    """Control: the same file without a defect runs and writes snapshots, so the refusals above are due to
    the defects."""
    ic = tmp_path / "ics.hdf5"
    _write_ic(ic, "none")
    out = tmp_path / "out"
    assert main(["run", str(_run_params(tmp_path, ic)), "--output-dir", str(out), "--quiet"]) == 0
    assert list(out.glob("*.hdf5"))


@pytest.mark.parametrize("depth", [5000, 20000])
@pytest.mark.parametrize("kind", ["list", "flow", "block"])
def test_check_refuses_very_deep_nesting(tmp_path, capsys, depth, kind):
    path = tmp_path / "deep.yml"
    path.write_bytes(_deep(depth if kind != "block" else depth // 10, kind))
    capsys.readouterr()
    _assert_clean_failure(main(["check", str(path)]), capsys.readouterr().err)
