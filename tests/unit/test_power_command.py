"""`eunha analyse power`: snapshot_power_spectra recovers a known plane wave per species and mass-weighted
for all matter; bad input is a ValueError naming the file; the command prints and writes the table."""

import argparse

import h5py
import numpy as np
import pytest
import scipy.special

from eunha.analysis.power_command import (
    add_power_arguments,
    format_power_table,
    power_command,
    snapshot_power_spectra,
)

L = 2.0
N_SIDE = 16
K_INDEX = 2  # the wave has k0 = 2 k_f
K0 = K_INDEX * 2.0 * np.pi / L
A_DM, A_GAS = 0.1, 0.04
M_DM, M_GAS = 3.0, 1.0
#: relative error of P(k0) against the exact value (mesh 32^3). Measured: CIC 0.39 % (dm), 0.60 % (gas),
#: 0.42 % (all); TSC 0.06-0.35 %; the residual is aliasing of the lattice's harmonics (0.1 % at mesh 64)
PLANE_WAVE_RTOL = 0.01
#: bins other than k0 hold only round-off power (measured < 1e-28 of the k0 value)
EMPTY_BIN_MAX = 1e-12


def lattice(offset=0.0):
    q = (np.arange(N_SIDE) + 0.5 + offset) / N_SIDE * L
    return np.stack(np.meshgrid(q, q, q, indexing="ij"), -1).reshape(-1, 3)


def zeldovich_plane_wave(q, amplitude):
    """x = q + (A/k0) sin(k0 q_x) e_x: its exact Fourier coefficient at k0 is delta = -J_1(A)."""
    x = q.copy()
    x[:, 0] += amplitude / K0 * np.sin(K0 * q[:, 0])
    return x


def write_snap(path, dm=True, gas=True, box=L, masses=True):
    n = N_SIDE**3
    with h5py.File(path, "w") as f:
        h = f.create_group("Header")
        h.attrs["BoxSize"] = box
        h.attrs["MassTable"] = np.array([0.0, M_DM, 0, 0, 0, 0])
        if dm:
            g = f.create_group("PartType1")
            g.create_dataset("Coordinates", data=zeldovich_plane_wave(lattice(), A_DM))
            if masses:
                g.create_dataset("Masses", data=np.full(n, M_DM))
        if gas:
            g = f.create_group("PartType0")
            g.create_dataset("Coordinates", data=zeldovich_plane_wave(lattice(0.25), A_GAS))
            g.create_dataset("Masses", data=np.full(n, M_GAS))
    return path


@pytest.fixture
def snap(tmp_path):
    return write_snap(tmp_path / "snap.hdf5")


@pytest.mark.parametrize("assignment", ["cic", "tsc"])
def test_plane_wave_amplitudes(snap, assignment):
    res = snapshot_power_spectra(snap, 32, assignment=assignment)
    assert set(res) == {"all", "dm", "gas"}
    V = L**3
    j_dm, j_gas = scipy.special.j1(A_DM), scipy.special.j1(A_GAS)
    f_dm = M_DM / (M_DM + M_GAS)
    expected_delta = {"dm": j_dm, "gas": j_gas, "all": f_dm * j_dm + (1 - f_dm) * j_gas}
    n = N_SIDE**3
    shot = {"dm": V / n, "gas": V / n, "all": V * n * (M_DM**2 + M_GAS**2) / (n * (M_DM + M_GAS)) ** 2}
    for s, delta in expected_delta.items():
        r = res[s]
        i = int(np.flatnonzero((r["k_edges"][:, 0] <= K0) & (K0 < r["k_edges"][:, 1]))[0])
        # two modes +-k0 carry V delta^2 each, averaged over the bin's n_modes
        p_exact = 2.0 * V * delta**2 / r["n_modes"][i]
        assert abs(r["P"][i] / p_exact - 1.0) < PLANE_WAVE_RTOL, (s, r["P"][i] / p_exact)
        # only multiples of k0 (harmonics, O(A^2) and higher) carry power along the wave
        j = np.rint(r["k_edges"].mean(axis=1) / r["k_fundamental"]).astype(int)
        assert np.all(np.abs(r["P"][j % K_INDEX != 0]) < EMPTY_BIN_MAX * r["P"][i])
        assert np.isclose(r["shot_noise"], shot[s], rtol=1e-12)
        assert r["n_particles"] == (2 * n if s == "all" else n)
        assert r["box_size"] == L and r["n_grid"] == 32


def test_mass_table_and_species_selection(tmp_path):
    path = write_snap(tmp_path / "s.hdf5", gas=False, masses=False)
    res = snapshot_power_spectra(path, 32, species="dm")
    assert list(res) == ["dm"] and res["dm"]["total_mass"] == pytest.approx(M_DM * N_SIDE**3)
    with pytest.raises(ValueError, match="species gas .* absent"):
        snapshot_power_spectra(path, 32, species=("all", "gas"))
    # automatic mesh: twice the particles per side
    assert snapshot_power_spectra(path, None, species=["all"])["all"]["n_grid"] == 2 * N_SIDE


def test_bad_inputs(tmp_path, snap):
    with pytest.raises(ValueError, match="not found"):
        snapshot_power_spectra(tmp_path / "none.hdf5", 32)
    txt = tmp_path / "t.hdf5"
    txt.write_text("hello")
    with pytest.raises(ValueError, match="not a readable HDF5"):
        snapshot_power_spectra(txt, 32)
    empty = tmp_path / "e.hdf5"
    with h5py.File(empty, "w") as f:
        f.create_group("PartType1").create_dataset("Coordinates", data=np.zeros((4, 3)))
    with pytest.raises(ValueError, match=r"e\.hdf5: not a snapshot"):
        snapshot_power_spectra(empty, 32)
    with pytest.raises(ValueError, match="cubic box"):
        snapshot_power_spectra(write_snap(tmp_path / "b.hdf5", box=[1.0, 1.0, 2.0]), 32)
    with pytest.raises(ValueError, match="unknown species"):
        snapshot_power_spectra(snap, 32, species="baryons")
    with pytest.raises(ValueError, match="assignment"):
        snapshot_power_spectra(snap, 32, assignment="pcs")


def test_power_command_table_and_files(tmp_path, snap, capsys):
    parser = argparse.ArgumentParser()
    add_power_arguments(parser)
    out, png = tmp_path / "p.txt", tmp_path / "p.png"
    args = parser.parse_args([str(snap), "--grid", "32", "--species", "dm,gas", "--output", str(out),
                              "--plot", str(png)])
    assert power_command(args) == 0
    printed = capsys.readouterr().out
    text = out.read_text()
    assert printed == text
    assert "species dm" in text and "species gas" in text and "species all" not in text
    assert "shot noise P_shot = " in text and "rad / internal length unit" in text
    rows = np.array([[float(v) for v in line.split()] for line in text.splitlines()
                     if line.strip() and not line.startswith("#")])
    res = snapshot_power_spectra(snap, 32, species=["dm", "gas"])
    nk = len(res["dm"]["k"])
    assert rows.shape == (2 * nk, 4)
    assert np.allclose(rows[:nk, 1], res["dm"]["P"], rtol=1e-8, atol=1e-30)
    assert np.array_equal(rows[:nk, 2], res["dm"]["n_modes"])
    assert png.stat().st_size > 1000
    assert format_power_table(res).count("# species") == 2
    bad = parser.parse_args([str(tmp_path / "missing.hdf5")])
    with pytest.raises(ValueError, match="missing.hdf5"):
        power_command(bad)


def test_multi_file_snapshot(tmp_path, snap):
    """A snapshot split over two files (GADGET naming) gives the spectra of the whole; a lost file is an error."""
    with h5py.File(snap, "r") as f:
        data = {t: (f[f"PartType{t}/Coordinates"][...], f[f"PartType{t}/Masses"][...]) for t in (0, 1)}
    n = N_SIDE**3
    cuts = {0: n // 3, 1: n // 2}
    for i in range(2):
        with h5py.File(tmp_path / f"multi.{i}.hdf5", "w") as f:
            h = f.create_group("Header")
            h.attrs["BoxSize"] = L
            h.attrs["NumFilesPerSnapshot"] = 2
            h.attrs["NumPart_Total"] = np.array([n, n, 0, 0, 0, 0])
            for t, (pos, mass) in data.items():
                sl = slice(0, cuts[t]) if i == 0 else slice(cuts[t], None)
                g = f.create_group(f"PartType{t}")
                g.create_dataset("Coordinates", data=pos[sl])
                g.create_dataset("Masses", data=mass[sl])
    whole = snapshot_power_spectra(snap, 32)
    for name in ("multi.1.hdf5", "multi.hdf5"):  # any file of the set, or its base name
        split = snapshot_power_spectra(tmp_path / name, 32)
        for s in whole:
            assert split[s]["n_particles"] == whole[s]["n_particles"]
            assert np.allclose(split[s]["P"], whole[s]["P"], rtol=1e-12, atol=1e-30)
    (tmp_path / "multi.1.hdf5").unlink()
    with pytest.raises(ValueError, match=r"multi\.1\.hdf5: snapshot not found"):
        snapshot_power_spectra(tmp_path / "multi.0.hdf5", 32)


def test_default_species_are_those_present(tmp_path):
    path = write_snap(tmp_path / "gas_only.hdf5", dm=False)
    assert list(snapshot_power_spectra(path, 16, species=None)) == ["all", "gas"]
    parser = argparse.ArgumentParser()
    add_power_arguments(parser)
    assert power_command(parser.parse_args([str(path), "--grid", "16"])) == 0
    with pytest.raises(ValueError, match="species dm"):
        power_command(parser.parse_args([str(path), "--species", "dm"]))
