"""Pieces of the dark-matter box check (eunha.analysis.cosmo_check) that the example relies on."""

from pathlib import Path

import numpy as np
import pytest

from eunha.analysis import cosmo_check
from eunha.config import load_parameters

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "cosmo_dm" / "cosmo_dm.yml"
N = 16
#: fixed-amplitude ICs have |delta_k|^2 = <P> mode by mode; what is left at the lowest bins is the 2LPT
#: term and the deconvolved TSC measurement (measured 1.8e-3, 1.9e-3 in the two lowest bins); a wrong D1^2 or
#: unit factor is O(1)
EXPECTED_RTOL = 0.01


@pytest.fixture(scope="module")
def params():
    return load_parameters(EXAMPLE, [f"InitialConditions:particles_per_side={N}", "Run:box_size=128.0",
                                     "InitialConditions:fixed_amplitude=true"])


def test_expected_initial_power_matches_fixed_amplitude_ics(params):
    ini = cosmo_check.initial_power(params)
    expected = cosmo_check._expected_initial_bins(params, ini)
    np.testing.assert_allclose(ini["P"][:2], expected[:2], rtol=EXPECTED_RTOL)


def test_ensemble_mean_and_standard_error():
    k = np.array([0.1, 0.2])
    base = {"a": 1.0, "k": k, "P_sim": np.ones(2), "P_halofit": np.full(2, 2.0), "boost_halofit": np.ones(2),
            "boost_halofit_box": np.ones(2)}
    runs = [dict(base, boost_sim=np.array([b, b]), cv_ratio=np.array([c, c]), cv_ratio_hmcode=np.array([c, c]))
            for b, c in ((1.0, 0.9), (1.2, 1.1), (1.4, 1.3))]
    ens = cosmo_check.ensemble_halofit(runs)
    assert ens["n_realisations"] == 3
    np.testing.assert_allclose(ens["boost_sim"], 1.2)
    np.testing.assert_allclose(ens["cv_ratio"], 1.1)
    np.testing.assert_allclose(ens["cv_sem"], 0.2 / np.sqrt(3))
    np.testing.assert_allclose(ens["relative_error"], 0.2)
    with pytest.raises(ValueError):
        cosmo_check.ensemble_halofit([runs[0], dict(runs[1], a=0.5)])


def test_mode_average_against_brute_force_mode_sum():
    """mode_average: the mean of f(|k|) over the integer wave vectors of each bin, counted by an explicit loop
    over the full (not half) k-space cube; explicit edges of another box give the same as brute force too."""
    box, n = 3.0, 8
    kf = 2.0 * np.pi / box

    def f(k):
        return np.sin(3.0 * k) + k**2

    idx = np.fft.fftfreq(n, 1.0 / n)
    kvec = kf * np.sqrt(idx[:, None, None] ** 2 + idx[None, :, None] ** 2 + idx[None, None, :] ** 2).ravel()
    default_edges = kf * (np.arange(n // 2 + 1) + 0.5)
    EDGES = [0.3, 2.9, 5.0, 7.7]  # noqa: N806 (uneven bins, some modes left out at both ends)
    for edges, got in ((default_edges, cosmo_check.mode_average(f, box, n)),
                       (np.array(EDGES), cosmo_check.mode_average(f, box, n, k_edges=EDGES))):
        want_v, want_n = [], []
        for lo, hi in zip(edges[:-1], edges[1:]):
            sel = (kvec >= lo) & (kvec < hi) & (kvec > 0)
            if sel.any():
                want_v.append(f(kvec[sel]).mean())
                want_n.append(sel.sum())
        np.testing.assert_allclose(got["value"], want_v, rtol=1e-12)
        np.testing.assert_array_equal(got["n_modes"], want_n)
