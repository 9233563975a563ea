"""Checks of a cosmological dark-matter run (examples/cosmo_dm, issue 5).

* Linear growth: the amplitude of the lowest-k modes of the *same realisation* grows as D1(a).  The measured
  ``sqrt(P(k, a) / P(k, a_init))`` of the lowest bins is compared with ``D1(a) / D1(a_init)`` from the code's
  :class:`eunha.cosmology.Cosmology`; cosmic variance cancels because the modes are the same.
* Non-linear power at z = 0 against CAMB's halofit (Takahashi et al. 2012).  A 64 Mpc/h box has few modes at
  low k, so the comparison divides out the realisation: the measured non-linear boost
  ``B_sim(k) = P(k, a) / [P(k, a_init) (D1(a) / D1(a_init))^2]`` against halofit's
  ``B_hf(k) = P_hf(k, z) / P_lin(k, z)``; both are also compared directly (P_sim against P_hf) in the figure.

Power spectra: :func:`eunha.analysis.power_spectrum.power_spectrum` with TSC, interlacing and window
deconvolution on a mesh of twice the particles per side, no shot noise subtracted (a run started from a lattice
has far less than the Poisson V/N at low k: subtracting it biases the early growth by ~1%; where the halofit
comparison is made P >> V/N), linear bins of the
fundamental frequency; k in h/Mpc and P in (Mpc/h)^3 for a run in Mpc/h units (``Cosmology.h_scaled_units``).
"""

from __future__ import annotations

import math

import h5py
import numpy as np

from .power_spectrum import power_spectrum

__all__ = ["snapshot_power", "initial_power", "growth_check", "halofit_check", "plot_growth", "plot_power"]


def _spectrum(pos, mass, box, n_side, subtract_shot_noise=False):
    res = power_spectrum(pos, box, 2 * n_side, mass, assignment="tsc", interlace=True)
    shot = res["shot_noise"] if subtract_shot_noise else 0.0
    return {"k": res["k"], "P": res["P"] - shot, "n_modes": res["n_modes"],
            "shot_noise": res["shot_noise"], "k_nyquist": math.pi * n_side / box}


def snapshot_power(path, n_side: int) -> dict:
    """P(k) of all matter in a snapshot (``n_side``: particles per side of the run) and its scale factor."""
    with h5py.File(path, "r") as f:
        a = float(f["Header"].attrs["Time"])
        box = float(np.atleast_1d(f["Header"].attrs["BoxSize"])[0])
        pos = np.concatenate([f[g]["Coordinates"][...] for g in ("PartType0", "PartType1") if g in f])
        mass = np.concatenate([f[g]["Masses"][...] for g in ("PartType0", "PartType1") if g in f])
    out = _spectrum(pos, mass, box, n_side)
    out["a"] = a
    return out


def initial_power(params) -> dict:
    """P(k) of the run's initial conditions, rebuilt from the parameters (bitwise reproducible)."""
    from ..ics.cosmological import make_cosmological

    parts = make_cosmological(params)
    pos = np.concatenate([ps.pos for ps in parts.values()])
    mass = np.concatenate([ps.mass for ps in parts.values()])
    # a displaced lattice has no Poisson shot noise: nothing is subtracted
    out = _spectrum(pos, mass, float(params.Run.box_vector()[0]), params.InitialConditions.particles_per_side,
                    subtract_shot_noise=False)
    out["a"] = params.TimeIntegration.time_begin
    return out


def growth_check(params, initial: dict, later: dict, n_bins: int = 1) -> dict:
    """Measured and linear growth of the lowest ``n_bins`` k bins between the ICs and a snapshot."""
    cosmo = params.Cosmology.model()
    d_ratio = float(cosmo.D1(later["a"]) / cosmo.D1(initial["a"]))
    measured = np.sqrt(later["P"][:n_bins] / initial["P"][:n_bins])
    return {"a": later["a"], "k": initial["k"][:n_bins], "growth_measured": measured, "growth_linear": d_ratio,
            "relative_error": measured / d_ratio - 1.0}


def halofit_check(params, initial: dict, final: dict, k_max_fraction: float = 0.25) -> dict:
    """Non-linear boost of the run against halofit's for k < k_max_fraction * k_Nyquist (see module doc)."""
    from ..ics.linear_power import camb_halofit_power, camb_linear_power

    cosmo = params.Cosmology.model()
    a = final["a"]
    z = 1.0 / a - 1.0
    keep = final["k"] < k_max_fraction * final["k_nyquist"]
    k = final["k"][keep]
    growth2 = float(cosmo.D1(a) / cosmo.D1(initial["a"])) ** 2
    lin_z = camb_linear_power(cosmo, 0.0, float(k.max()) * 2).p_matter(k) * float(cosmo.D1(a) / cosmo.D1(1.0)) ** 2
    p_hf = camb_halofit_power(cosmo, z, k)
    boost_sim = final["P"][keep] / (initial["P"][keep] * growth2)
    boost_hf = p_hf / lin_z
    return {"a": a, "k": k, "P_sim": final["P"][keep], "P_halofit": p_hf, "P_linear": lin_z,
            "boost_sim": boost_sim, "boost_halofit": boost_hf, "relative_error": boost_sim / boost_hf - 1.0,
            "direct_ratio": final["P"][keep] / p_hf, "n_modes": final["n_modes"][keep]}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_growth(params, initial, spectra, path, n_bins: int = 3):
    """Growth of the lowest ``n_bins`` k bins against D1(a) (the first bin is the checked one)."""
    plt = _plt()
    cosmo = params.Cosmology.model()
    fig, (ax, axr) = plt.subplots(2, 1, sharex=True, figsize=(6, 6), gridspec_kw={"height_ratios": [3, 1]})
    aa = np.geomspace(initial["a"], max(s["a"] for s in spectra), 200)
    ax.loglog(aa, cosmo.D1(aa) / cosmo.D1(initial["a"]), "k-", lw=1, label="D1(a) / D1(a_init)")
    for j in range(n_bins):
        a_s = np.array([s["a"] for s in spectra])
        g = np.array([math.sqrt(s["P"][j] / initial["P"][j]) for s in spectra])
        ax.loglog(a_s, g, "o", ms=4, label=f"k = {initial['k'][j]:.3f}")
        axr.semilogx(a_s, g / (cosmo.D1(a_s) / cosmo.D1(initial["a"])) - 1, "o-", ms=3)
    axr.axhspan(-0.03, 0.03, color="0.9")
    axr.set_ylim(-0.1, 0.1)
    axr.set_xlabel("a")
    axr.set_ylabel("measured / linear - 1")
    ax.set_ylabel("sqrt(P(k, a) / P(k, a_init))")
    ax.set_title(f"{params.Run.name}: growth of the lowest-k modes")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_power(params, initial, spectra, halofit, path):
    """P(k) of every snapshot with the linear spectrum and halofit at the last one."""
    plt = _plt()
    fig, (ax, axr) = plt.subplots(2, 1, sharex=True, figsize=(6, 6.5), gridspec_kw={"height_ratios": [3, 1]})
    for s in [initial] + list(spectra):
        keep = s["k"] <= s["k_nyquist"]
        ax.loglog(s["k"][keep], s["P"][keep], "-", lw=1, label=f"z = {1 / s['a'] - 1:.1f}")
    ax.loglog(halofit["k"], halofit["P_halofit"], "k--", lw=1, label=f"halofit z = {1 / halofit['a'] - 1:.1f}")
    ax.loglog(halofit["k"], halofit["P_linear"], "k:", lw=1, label="linear")
    axr.semilogx(halofit["k"], halofit["relative_error"], "o-", ms=3, label="boost: sim / halofit - 1")
    axr.semilogx(halofit["k"], halofit["direct_ratio"] - 1, "s", ms=3, mfc="none", label="P_sim / P_halofit - 1")
    axr.axhspan(-0.1, 0.1, color="0.9")
    axr.set_ylim(-0.4, 0.4)
    axr.set_xlabel("k [h/Mpc]")
    axr.legend(fontsize=7)
    ax.set_ylabel("P(k) [(Mpc/h)^3]")
    ax.set_title(f"{params.Run.name}: matter power spectrum")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
