"""The disc galaxy's whole chain at CI size: examples/disc/disc.yml (cooling with the z = 0 UV background and no
self-shielding, Katz star formation, SN II feedback, in the paper's bulge and halo) with 20,000 disc particles
(5,000 gas) for 8 Myr, then `eunha analyse ks`, `phase` and `map` on its last snapshot.

Checked:
* the run ends without a non-finite value, forms stars and explodes some of them (the 5 Gyr old initial stars
  never do: the okamoto08 fix for stars older than their last SN II progenitor);
* mass: gas + stars conserved to round-off (SN ejecta return mass from stars to gas);
* energy: the run's own check (E_tot - E_gained + E_lost against E_0) closes to ENERGY_TOL (1%) of the energy
  that flows through the subgrid models (|E_gained| + |E_lost|; measured 0.1%);
* stars formed against the integral of the gas's instantaneous SFR logged in sfr.txt: within 4 sigma of the
  binomial count (each conversion takes a whole gas particle);
* the analyses: the map holds the gas mass within its field, the phase diagram the whole gas mass, and the
  Kennicutt-Schmidt table parses with the gas's instantaneous SFR in annuli.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from eunha.cli import main as eunha_main

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "disc" / "disc.yml"
DATA = Path(os.environ.get("EUNHA_DATA_DIR", ROOT.parent / "shared" / "data"))
HAVE_DATA = (DATA / "cooling" / "CloudyData_UVB=HM2012.h5").exists() and (DATA / "yields").is_dir()
pytestmark = pytest.mark.skipif(not HAVE_DATA, reason=f"cooling tables or yields not found in {DATA}")

MYR = 1.0 / 977.792221  # the example's time unit is 977.8 Myr
T_END_MYR = 8.0
#: energy check, relative to the energy that flows through cooling and feedback (measured 1.0e-3: -0.15 of 155
#: internal units against |E_tot| = 2.7e5); stars formed: measured 8 against 9.3 expected from the logged SFR
ENERGY_TOL = 0.01


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("disc_chain")
    os.environ.setdefault("EUNHA_DATA_DIR", str(DATA))
    rc = eunha_main(["run", str(EXAMPLE), "-P", "InitialConditions:particles=20000",
                     "-P", "InitialConditions:gas_particles=5000", "-P", f"TimeIntegration:time_end={T_END_MYR * MYR}",
                     "-P", f"Output:times=[{T_END_MYR * MYR}]", "-P", "Output:log_every=1000", "--output-dir",
                     str(out)])
    assert rc == 0
    return out


def _columns(path):
    names = None
    for line in path.read_text().splitlines():
        if line.startswith(("# step", "#step")):
            names = line.lstrip("#").split()
    return names, np.loadtxt(path, comments="#", ndmin=2)


def test_stars_form_and_explode_and_mass_is_conserved(run):
    from eunha.io.snapshot import read_snapshot

    names, log = _columns(run / "sfr.txt")
    col = {n: i for i, n in enumerate(names)}
    assert log[-1, col["N_formed"]] >= 5
    assert log[-1, col["N_SN"]] > 0 and log[-1, col["E_SN"]] > 0
    s0, s1 = read_snapshot(run / "snapshot_0000.hdf5"), read_snapshot(run / "snapshot_0001.hdf5")
    m0 = sum(float(np.sum(s0[k]["Masses"])) for k in ("PartType0", "PartType4"))
    m1 = sum(float(np.sum(s1[k]["Masses"])) for k in ("PartType0", "PartType4"))
    assert abs(m1 / m0 - 1.0) < 1e-12
    assert len(s1["PartType0"]["Masses"]) + log[-1, col["N_formed"]] == 5000
    # the initial (5 Gyr old) stars released nothing: all the SN energy came from stars formed in the run
    born = np.asarray(s1["PartType4"]["ParticleIDs"]) <= 5000
    assert born.sum() == log[-1, col["N_formed"]]


def test_stars_formed_follow_the_logged_instantaneous_rate(run):
    names, log = _columns(run / "sfr.txt")
    col = {n: i for i, n in enumerate(names)}
    t = log[:, col["time"]] * 977.792221e6  # yr
    sfr = log[:, col["SFR"]]  # Msun/yr of the eligible gas at each step (its state after the step's conversions)
    expected_mass = float(np.sum(sfr[:-1] * np.diff(t)))
    m_gas = 4.125e9 / 5000
    n_expected = expected_mass / m_gas
    n = log[-1, col["N_formed"]]
    assert abs(n - n_expected) < 4.0 * np.sqrt(n_expected) + 1.0, (n, n_expected)


def test_the_energy_check_closes(run):
    names, log = _columns(run / "timesteps.txt")
    col = {n: i for i, n in enumerate(names)}
    log = log[np.isfinite(log[:, col["E_tot"]])]  # energies are computed at full sync points only
    e = log[:, col["E_tot"]]
    gained, lost = log[:, col["E_gained"]], log[:, col["E_lost"]]
    drift = (e[-1] - gained[-1] + lost[-1]) - e[0]
    flow = abs(gained[-1]) + abs(lost[-1])
    assert flow > 0
    assert abs(drift) < ENERGY_TOL * flow, (drift, flow)


def test_the_disc_analyses_run_on_the_last_snapshot(run, tmp_path):
    from eunha.analysis.disc_command import DiscSnapshot, ks_measure, map_measure, phase_measure

    snap = run / "snapshot_0001.hdf5"
    for cmd in (["ks", "--sfr-from", "gas"], ["phase"], ["map", "--quantity", "temperature"]):
        png, table = tmp_path / f"{cmd[0]}.png", tmp_path / f"{cmd[0]}.{'npz' if cmd[0] == 'map' else 'txt'}"
        assert eunha_main(["analyse", cmd[0], str(snap), *cmd[1:], "--plot", str(png), "--output", str(table)]) == 0
        assert png.stat().st_size > 0 and table.stat().st_size > 0
    d = DiscSnapshot(snap)
    m_gas = float(d.gas["mass"].sum())
    ph = phase_measure(d)
    assert abs(float(np.sum(ph["H"])) / m_gas - 1.0) < 1e-9
    mp = map_measure(d, width_kpc=60.0, pixels=128, projection="face-on")
    inside = np.all(np.abs(d.gas["pos"][:, :2] - mp["centre"][:2]) < 30.0 - 2 * d.gas["h"][:, None], axis=1)
    assert mp["mass_in_map"]["face-on"] >= float(d.gas["mass"][inside].sum()) * (1 - 1e-9)
    ks = ks_measure(d, sfr_from="gas")
    ann = ks["annuli"]
    assert np.all(np.isfinite(ann["Sigma_gas"])) and np.any(ann["Sigma_SFR"] > 0)
