"""Glass pre-initial conditions (eunha.ics.glass): low-k power far below shot noise, regular spacing, files,
tiling, determinism, the glass ICs generator and the `eunha glass` command functions."""

import argparse

import h5py
import numba
import numpy as np
import pytest
from scipy.spatial import cKDTree

from eunha.analysis.power_spectrum import power_spectrum
from eunha.config import validate_parameters
from eunha.ics import ICError, make_initial_conditions
from eunha.ics.glass import (
    add_glass_arguments,
    glass_command,
    glass_positions,
    make_glass,
    make_glass_box,
    poisson_positions,
    read_glass,
    tile_glass,
    write_glass,
)

N_SIDE = 16
SEED = 7
#: relaxation steps of the test glass; the low-k power is already ~1e-5 of shot noise after ~20 steps
STEPS = 40
#: P(k)/P_shot in every bin k <= 4 k_f (mesh 32^3, CIC, interlaced). Measured for 16^3 glasses: max over the
#: four bins 1.9e-4 after 30 steps, 1.1e-4 after 60; Poisson starts (seeds 1-5): 0.38 to 1.46, > 300x above.
LOW_K_MAX_RATIO = 1e-3
#: smallest nearest-neighbour distance in mean spacings: glass 0.86 (30 steps) - 0.88 (60); Poisson 0.01-0.07
NN_MIN_FRACTION = 0.7
#: std/mean of the nearest-neighbour distance: glass 0.031-0.036; Poisson 0.36
NN_SPREAD_MAX = 0.1
#: masses and entropies of the generator are closed-form expressions: equal to round-off
EXACT = 1e-14


def low_k_ratio(pos, n_grid=32):
    r = power_spectrum(pos, 1.0, n_grid, assignment="cic", interlace=True)
    sel = r["k"] <= 4.5 * r["k_fundamental"]
    return r["P"][sel] / r["shot_noise"]


def nn_stats(pos):
    d, _ = cKDTree(pos, boxsize=1.0).query(pos, 2)
    d = d[:, 1] * round(pos.shape[0] ** (1.0 / 3.0))
    return d.min(), d.std() / d.mean()


@pytest.fixture(scope="module")
def glass():
    return make_glass(N_SIDE, SEED, max_steps=STEPS, log_every=None)


def test_glass_low_k_power_far_below_shot_noise(glass):
    pos = glass["positions"]
    assert pos.shape == (N_SIDE**3, 3) and pos.dtype == np.float64
    assert pos.min() >= 0.0 and pos.max() < 1.0
    assert glass["steps"] == STEPS and len(glass["residual"]) == STEPS
    assert glass["residual"][-1] < 0.1 * glass["residual"][0]
    ratio = low_k_ratio(pos)
    assert len(ratio) == 4
    assert ratio.max() < LOW_K_MAX_RATIO, ratio
    # the same measurement fails for the random start of the same N (so the test can fail)
    poisson = low_k_ratio(poisson_positions(N_SIDE, SEED))
    assert poisson.max() > 100 * LOW_K_MAX_RATIO, poisson


def test_glass_nearest_neighbours_regular(glass):
    mn, spread = nn_stats(glass["positions"])
    assert mn > NN_MIN_FRACTION and spread < NN_SPREAD_MAX, (mn, spread)
    mn_p, spread_p = nn_stats(poisson_positions(N_SIDE, SEED))
    assert not (mn_p > NN_MIN_FRACTION or spread_p < NN_SPREAD_MAX), (mn_p, spread_p)


def test_glass_stops_at_tolerance():
    res = make_glass(8, 1, max_steps=200, tolerance=2e-2, log_every=None)
    assert res["converged"] and res["steps"] < 200
    assert res["residual"][-1] < 2e-2 <= res["residual"][-2]
    with pytest.raises(ValueError):
        make_glass(1)
    with pytest.raises(ValueError):
        make_glass(8, step_factor=2.5)


def test_glass_deterministic_and_thread_independent():
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 numba threads")
    old = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        a = make_glass(N_SIDE, 3, max_steps=8, log_every=None)["positions"]
        numba.set_num_threads(2)
        b = make_glass(N_SIDE, 3, max_steps=8, log_every=None)["positions"]
    finally:
        numba.set_num_threads(old)
    assert np.array_equal(a, b)
    c = make_glass(N_SIDE, 4, max_steps=1, log_every=None)["positions"]
    assert not np.array_equal(a, c)


def test_write_read_roundtrip_bitwise(tmp_path, glass):
    path = tmp_path / "g.hdf5"
    write_glass(path, glass["positions"], {"Seed": SEED, "Steps": glass["steps"]})
    back = read_glass(path)
    assert back.dtype == np.float64 and np.array_equal(back, glass["positions"])
    with h5py.File(path, "r") as f:
        assert f.attrs["BoxSize"] == 1.0 and f.attrs["NumPart"] == N_SIDE**3
        assert f.attrs["Seed"] == SEED and f.attrs["Steps"] == STEPS
        assert f.attrs["Code"] == b"eunha glass"
    assert [p.name for p in tmp_path.iterdir()] == ["g.hdf5"]  # no temporary left behind


def test_tiling(glass):
    g = glass["positions"]
    t = tile_glass(g, 2)
    n = g.shape[0]
    assert t.shape == (8 * n, 3) and t.min() >= 0.0 and t.max() < 1.0
    assert np.allclose(t[:n] * 2.0, g, rtol=0, atol=1e-15)  # copy (0,0,0)
    assert np.allclose(t[-n:] * 2.0 - 1.0, g, rtol=0, atol=1e-15)  # copy (1,1,1)
    assert low_k_ratio(t, 64).max() < LOW_K_MAX_RATIO
    mn, spread = nn_stats(t)
    assert mn > NN_MIN_FRACTION and spread < NN_SPREAD_MAX
    # round-up at the upper edge stays inside the box
    edge = tile_glass(np.full((1, 3), np.nextafter(1.0, 0.0)), 3)
    assert edge.max() < 1.0
    assert np.array_equal(tile_glass(g, 1), g)
    with pytest.raises(ValueError):
        tile_glass(g, 0)


def test_glass_positions_targets(tmp_path, glass):
    path = tmp_path / "g.hdf5"
    write_glass(path, glass["positions"], {})
    assert glass_positions(path).shape == (N_SIDE**3, 3)
    assert np.array_equal(glass_positions(path, n_target_per_side=2 * N_SIDE), tile_glass(glass["positions"], 2))
    assert glass_positions(path, tiles=3).shape == (27 * N_SIDE**3, 3)
    with pytest.raises(ValueError, match="multiple of 16"):
        glass_positions(path, n_target_per_side=24)
    with pytest.raises(ValueError, match="disagrees"):
        glass_positions(path, n_target_per_side=32, tiles=3)


def _h5(path, **datasets):
    with h5py.File(path, "w") as f:
        for k, v in datasets.items():
            if k == "attrs":
                f.attrs.update(v)
            else:
                f.create_dataset(k, data=v)
    return path


@pytest.mark.parametrize(
    "kind, words",
    [
        ("missing", "not found"),
        ("text", "not a readable HDF5"),
        ("nocoords", "no Coordinates"),
        ("shape", "shape (N, 3)"),
        ("nan", "NaN"),
        ("outside", "unit box"),
        ("one", "unit box"),
        ("box", "BoxSize"),
    ],
)
def test_bad_glass_files(tmp_path, kind, words):
    path = tmp_path / f"{kind}.hdf5"
    good = np.random.default_rng(0).random((10, 3))
    if kind == "text":
        path.write_text("not hdf5")
    elif kind == "nocoords":
        _h5(path, Positions=good)
    elif kind == "shape":
        _h5(path, Coordinates=good[:, :2])
    elif kind == "nan":
        bad = good.copy()
        bad[3, 1] = np.nan
        _h5(path, Coordinates=bad)
    elif kind == "outside":
        _h5(path, Coordinates=good - 0.5)
    elif kind == "one":
        bad = good.copy()
        bad[0, 0] = 1.0
        _h5(path, Coordinates=bad)
    elif kind == "box":
        _h5(path, Coordinates=good, attrs={"BoxSize": 2.0})
    with pytest.raises(ValueError) as exc:
        read_glass(path)
    assert str(path) in str(exc.value) and words in str(exc.value), str(exc.value)
    with pytest.raises(ValueError):
        write_glass(tmp_path / "w.hdf5", good + 0.5)


def glass_params(glass_file, tiles=2, box=2.0, density=3.0, pressure=2.0, gamma=5.0 / 3.0):
    return validate_parameters({
        "Run": {"dimension": 3, "box_size": box},
        "InitialConditions": {"type": "glass", "glass_file": str(glass_file), "tiles": tiles,
                              "density": density, "pressure": pressure},
        "Hydro": {"gamma": gamma},
        "TimeIntegration": {"time_end": 0.1},
    })


def test_make_glass_box(tmp_path):
    unit = np.random.default_rng(1).random((64, 3))  # any unit-box load works for the generator
    path = tmp_path / "g.hdf5"
    write_glass(path, unit, {})
    params = glass_params(path, tiles=2, box=2.0, density=3.0, pressure=2.0, gamma=1.4)
    gas = make_glass_box(params)["gas"]
    n = 8 * 64
    assert len(gas) == n
    assert np.array_equal(gas.pos, tile_glass(unit, 2) * 2.0)
    assert gas.pos.min() >= 0.0 and gas.pos.max() < 2.0
    assert np.allclose(gas.mass, 3.0 * 8.0 / n, rtol=EXACT, atol=0)
    assert np.isclose(gas.mass.sum(), 3.0 * 8.0, rtol=1e-12)
    assert np.allclose(gas.entropy, 2.0 / 3.0**1.4, rtol=EXACT, atol=0)
    assert np.all(gas.vel == 0.0) and np.all(gas.rho == 3.0)
    assert np.array_equal(gas.ids, np.arange(1, n + 1))
    # through the registry, and a missing file is an ICError naming it
    assert len(make_initial_conditions(params)["gas"]) == n
    with pytest.raises(ICError, match="nope.hdf5"):
        make_initial_conditions(glass_params(tmp_path / "nope.hdf5"))


def test_glass_command(tmp_path):
    parser = argparse.ArgumentParser()
    add_glass_arguments(parser)
    out, png = tmp_path / "g.hdf5", tmp_path / "g.png"
    args = parser.parse_args([str(out), "--particles-per-side", "8", "--seed", "5", "--max-steps", "6",
                              "--plot", str(png)])
    assert glass_command(args) == 0
    pos = read_glass(out)
    assert pos.shape == (512, 3)
    assert np.array_equal(pos, make_glass(8, 5, max_steps=6, log_every=None)["positions"])
    with h5py.File(out, "r") as f:
        assert f.attrs["Seed"] == 5 and f.attrs["Steps"] == 6
    assert png.stat().st_size > 1000
    bad = parser.parse_args([str(tmp_path / "no" / "g.hdf5"), "-n", "8"])
    with pytest.raises(ValueError, match="does not exist"):
        glass_command(bad)
    with pytest.raises(ValueError, match=">= 2"):
        glass_command(parser.parse_args([str(out), "-n", "1"]))
