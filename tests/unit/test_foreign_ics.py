"""Initial conditions written by other tools (MUSIC / monofonIC / N-GenIC style GADGET HDF5): units, GADGET
velocities, MassTable masses, multi-file sets, header checks.  Expected numbers are worked out by hand in the
comments."""

import logging

import h5py
import numpy as np
import pytest

from eunha.config.schema import Parameters
from eunha.ics.from_file import read_initial_conditions
from eunha.io.snapshot import SnapshotDataset, write_snapshot

#: a unit conversion is one multiplication per value: a few ulp at most
CONVERSION_RTOL = 1e-14

KPC = 3.085678e21
MPC = 3.085678e24
E10MSUN = 1.98841e43
KMS = 1e5
A_BEGIN = 0.02  # z = 49


def _params(ic_extra=None, cosmological=True, units=None, box=100.0, time_begin=A_BEGIN):
    ic = {"type": "file", "path": "ics.hdf5",
          "units": {"length_in_cm": KPC, "mass_in_g": E10MSUN, "velocity_in_cm_per_s": KMS}}
    ic.update(ic_extra or {})
    doc = {
        "Run": {"box_size": box, "periodic": True, "dimension": 3},
        "Units": units or {"length_in_cm": MPC, "mass_in_g": E10MSUN, "velocity_in_cm_per_s": KMS},
        "InitialConditions": ic,
        "Gravity": {"enabled": True, "softening": 0.01},
        "TimeIntegration": {"time_begin": time_begin, "time_end": 1.0 if cosmological else time_begin + 1.0},
        "Cosmology": {"enabled": cosmological},
    }
    return Parameters.model_validate(doc)


# a MUSIC-like file in kpc/h, 1e10 Msun/h and km/s at a = 0.02: dark matter with MassTable masses, gas with
# MassTable masses and InternalEnergy in (km/s)^2, GADGET velocities v_pec / sqrt(a)
DM_POS = np.array([[12345.6, 99999.0, 0.5], [50000.0, 25000.0, 75000.0], [1.0, 2.0, 3.0]])
DM_VEL = np.array([[100.0, -50.0, 3.0], [0.0, 0.0, 0.0], [-7.0, 8.0, -9.0]])
GAS_POS = np.array([[10.0, 20.0, 30.0], [99000.0, 98000.0, 97000.0]])
GAS_VEL = np.array([[1.0, 2.0, -2.0], [40.0, 0.0, 0.0]])
GAS_U = np.array([1.5, 30.0])
MASS_TABLE = np.array([0.0125, 0.0834, 0.0, 0.0, 0.0, 0.0])


def _header(f, npart_this, npart_total, nfiles=1, box=100000.0, a=A_BEGIN):
    h = f.create_group("Header")
    h.attrs["BoxSize"] = box
    h.attrs["Time"] = a
    h.attrs["Redshift"] = 1.0 / a - 1.0
    h.attrs["NumPart_ThisFile"] = np.asarray(npart_this, dtype=np.uint32)
    h.attrs["NumPart_Total"] = np.asarray(npart_total, dtype=np.uint32)
    h.attrs["NumPart_Total_HighWord"] = np.zeros(6, dtype=np.uint32)
    h.attrs["MassTable"] = MASS_TABLE
    h.attrs["NumFilesPerSnapshot"] = np.int32(nfiles)
    h.attrs["Omega0"] = 0.3
    h.attrs["OmegaLambda"] = 0.7
    h.attrs["HubbleParam"] = 0.7


def _music_file(path, box=100000.0, a=A_BEGIN, total=None):
    with h5py.File(path, "w") as f:
        _header(f, [2, 3, 0, 0, 0, 0], total or [2, 3, 0, 0, 0, 0], box=box, a=a)
        g = f.create_group("PartType1")
        g["Coordinates"] = DM_POS
        g["Velocities"] = DM_VEL
        g["ParticleIDs"] = np.array([3, 4, 5], dtype=np.uint64)
        g = f.create_group("PartType0")
        g["Coordinates"] = GAS_POS
        g["Velocities"] = GAS_VEL
        g["ParticleIDs"] = np.array([1, 2], dtype=np.uint64)
        g["InternalEnergy"] = GAS_U


def test_music_style_file_converted_to_internal_units(tmp_path):
    path = tmp_path / "ics.hdf5"
    _music_file(path)
    ps = read_initial_conditions(str(path), _params())
    dm, gas = ps["dm"], ps["gas"]
    # kpc/h -> Mpc/h: x 1e-3, e.g. 12345.6 -> 12.3456, 99999.0 -> 99.999
    np.testing.assert_allclose(dm.pos[0], [12.3456, 99.999, 0.0005], rtol=CONVERSION_RTOL)
    np.testing.assert_allclose(dm.pos, DM_POS * 1e-3, rtol=CONVERSION_RTOL)
    # p = a^2 dx/dt = a v_pec = a^1.5 v_file; 0.02^1.5 = 0.00282842712474619
    np.testing.assert_allclose(dm.vel[0], [0.282842712474619, -0.1414213562373095, 0.00848528137423857],
                               rtol=CONVERSION_RTOL)
    np.testing.assert_allclose(gas.vel, GAS_VEL * 0.00282842712474619, rtol=CONVERSION_RTOL)
    # masses from the MassTable, same mass unit: 0.0834 and 0.0125
    np.testing.assert_array_equal(dm.mass, [0.0834] * 3)
    np.testing.assert_array_equal(gas.mass, [0.0125] * 2)
    np.testing.assert_array_equal(dm.ids, [3, 4, 5])
    # u is physical and (km/s)^2 in both unit systems: unchanged, handed on for the entropy conversion
    np.testing.assert_array_equal(gas.pending_internal_energy, GAS_U)


def test_gadget_velocities_off_means_internal_velocities(tmp_path, caplog):
    path = tmp_path / "ics.hdf5"
    _music_file(path)
    dm = read_initial_conditions(str(path), _params({"gadget_velocities": False}))["dm"]
    # the file holds the canonical momentum p (km/s = the internal velocity unit): unchanged
    np.testing.assert_array_equal(dm.vel, DM_VEL)
    # a file that declares its convention (eunha.ics.cosmological.write_initial_conditions) is followed ...
    with h5py.File(path, "a") as f:
        f["Header"].attrs["VelocityConvention"] = np.bytes_(b"eunha canonical momentum p = a^2 dx/dt")
    np.testing.assert_array_equal(read_initial_conditions(str(path), _params())["dm"].vel, DM_VEL)
    # ... unless the parameter file says otherwise (with a warning)
    with caplog.at_level(logging.WARNING, logger="eunha.ics.from_file"):
        dm = read_initial_conditions(str(path), _params({"gadget_velocities": True}))["dm"]
    np.testing.assert_allclose(dm.vel, DM_VEL * A_BEGIN**1.5, rtol=CONVERSION_RTOL)
    assert "declares canonical-momentum velocities" in caplog.text


def test_mass_velocity_energy_and_entropy_factors(tmp_path):
    """File in kpc, Msun and m/s; run in Mpc, 1e10 Msun, km/s (not cosmological: velocities as they are)."""
    path = tmp_path / "ics.hdf5"
    with h5py.File(path, "w") as f:
        _header(f, [2, 0, 0, 0, 0, 0], [2, 0, 0, 0, 0, 0], box=100000.0)
        g = f.create_group("PartType0")
        g["Coordinates"] = GAS_POS
        g["Velocities"] = np.array([[1000.0, 0.0, -2500.0], [0.0, 10.0, 0.0]])  # m/s
        g["Masses"] = np.array([2.0e9, 3.0e9])  # Msun
        g["Entropy"] = np.array([1.0, 2.0])
    params = _params({"units": {"length_in_cm": KPC, "mass_in_g": 1.98841e33, "velocity_in_cm_per_s": 100.0}},
                     cosmological=False, units={"length_in_cm": MPC, "mass_in_g": E10MSUN,
                                                "velocity_in_cm_per_s": KMS})
    gas = read_initial_conditions(str(path), params)["gas"]
    np.testing.assert_allclose(gas.vel[0], [1.0, 0.0, -2.5], rtol=CONVERSION_RTOL)  # m/s -> km/s: x 1e-3
    np.testing.assert_allclose(gas.mass, [0.2, 0.3], rtol=CONVERSION_RTOL)  # Msun -> 1e10 Msun: x 1e-10
    # A ~ P / rho^gamma: f_L^(3 gamma - 3) f_M^(1 - gamma) f_V^2 = 1e-6 x (1e-10)^(-2/3) x 1e-6 = 10^(-16/3)
    np.testing.assert_allclose(gas.entropy, np.array([1.0, 2.0]) * 10 ** (-16.0 / 3.0), rtol=1e-13)
    assert gas.pending_internal_energy is None


def test_internal_energy_scales_with_velocity_unit_squared(tmp_path):
    path = tmp_path / "ics.hdf5"
    with h5py.File(path, "w") as f:
        _header(f, [2, 0, 0, 0, 0, 0], [2, 0, 0, 0, 0, 0])
        g = f.create_group("PartType0")
        g["Coordinates"] = GAS_POS
        g["InternalEnergy"] = np.array([4.0e6, 1.0e4])  # (m/s)^2
    params = _params({"units": {"length_in_cm": KPC, "mass_in_g": E10MSUN, "velocity_in_cm_per_s": 100.0}})
    gas = read_initial_conditions(str(path), params)["gas"]
    np.testing.assert_allclose(gas.pending_internal_energy, [4.0, 0.01], rtol=CONVERSION_RTOL)  # (km/s)^2


def test_multi_file_ics_concatenate(tmp_path):
    per_file = [(slice(0, 2), slice(0, 1)), (slice(2, 3), slice(1, 2))]  # dm rows, gas rows of each file
    for i, (dm_rows, gas_rows) in enumerate(per_file):
        with h5py.File(tmp_path / f"ics.{i}.hdf5", "w") as f:
            n_dm, n_gas = len(DM_POS[dm_rows]), len(GAS_POS[gas_rows])
            _header(f, [n_gas, n_dm, 0, 0, 0, 0], [2, 3, 0, 0, 0, 0], nfiles=2)
            g = f.create_group("PartType1")
            g["Coordinates"] = DM_POS[dm_rows]
            g["Velocities"] = DM_VEL[dm_rows]
            g = f.create_group("PartType0")
            g["Coordinates"] = GAS_POS[gas_rows]
            g["Velocities"] = GAS_VEL[gas_rows]
            g["InternalEnergy"] = GAS_U[gas_rows]
    for name in ("ics.hdf5", "ics.0.hdf5", "ics.1.hdf5"):
        ps = read_initial_conditions(str(tmp_path / name), _params())
        np.testing.assert_allclose(ps["dm"].pos, DM_POS * 1e-3, rtol=CONVERSION_RTOL)
        np.testing.assert_allclose(ps["gas"].vel, GAS_VEL * A_BEGIN**1.5, rtol=CONVERSION_RTOL)
        np.testing.assert_array_equal(ps["gas"].pending_internal_energy, GAS_U)
        # no IDs in the files: 1..N per type in file order, offset by the types before (gas first)
        np.testing.assert_array_equal(ps["gas"].ids, [1, 2])
        np.testing.assert_array_equal(ps["dm"].ids, [3, 4, 5])
    (tmp_path / "ics.1.hdf5").unlink()
    with pytest.raises(ValueError, match=r"ics\.1\.hdf5.*not found"):
        read_initial_conditions(str(tmp_path / "ics.0.hdf5"), _params())


def test_box_mismatch_refused(tmp_path):
    path = tmp_path / "ics.hdf5"
    _music_file(path, box=50000.0)  # 50 Mpc/h, the run has 100
    with pytest.raises(ValueError, match=r"ics\.hdf5: Header BoxSize \[50000\.0\].*differs from Run\.box_size"):
        read_initial_conditions(str(path), _params())
    _music_file(path, box=100000.0 * (1 + 1e-9))  # rounding-level differences are accepted
    read_initial_conditions(str(path), _params())


def test_numpart_total_mismatch_refused(tmp_path):
    path = tmp_path / "ics.hdf5"
    _music_file(path, total=[2, 4, 0, 0, 0, 0])
    with pytest.raises(ValueError, match=r"NumPart_Total\[1\] = 4 but the file holds 3"):
        read_initial_conditions(str(path), _params())


def test_redshift_disagreement_warns(tmp_path, caplog):
    path = tmp_path / "ics.hdf5"
    _music_file(path, a=1.0 / 31.0)  # z = 30, the run starts at z = 49
    with caplog.at_level(logging.WARNING, logger="eunha.ics.from_file"):
        read_initial_conditions(str(path), _params())
    assert "scale factor 0.0322581" in caplog.text and "time_begin is 0.02" in caplog.text
    caplog.clear()
    _music_file(path)
    with caplog.at_level(logging.WARNING, logger="eunha.ics.from_file"):
        read_initial_conditions(str(path), _params())
    assert caplog.text == ""


def test_own_cosmological_snapshot_as_ics_round_trips_momenta(tmp_path):
    """eunha writes v_pec / sqrt(a) = p / a^1.5; read back as ICs at the same a, p comes back."""
    a = 0.25
    rng = np.random.default_rng(7)
    n = 20
    pos = rng.uniform(0, 100.0, (n, 3))
    p = rng.normal(0, 30.0, (n, 3))
    groups = {1: {"Coordinates": SnapshotDataset(pos, (1, 0, 0, 0), 1.0),
                  "Velocities": SnapshotDataset(p / a**1.5, (1, 0, -1, 0)),
                  "Masses": SnapshotDataset(np.full(n, 0.5), (0, 1, 0, 0)),
                  "ParticleIDs": SnapshotDataset(np.arange(1, n + 1, dtype=np.int64))}}
    units = {"length_in_cm": MPC, "mass_in_g": E10MSUN, "velocity_in_cm_per_s": KMS}
    write_snapshot(tmp_path / "snap.hdf5", groups, time=a, box=np.full(3, 100.0), dimension=3,
                   unit_system=units, parameters={},
                   cosmology={"Omega_m": 0.3, "Omega_lambda": 0.7, "Omega_b": 0.05, "h": 0.7, "cosmological": True},
                   files_per_snapshot=2)
    params = _params({"units": None, "path": "snap.hdf5"}, time_begin=a)
    dm = read_initial_conditions(str(tmp_path / "snap.hdf5"), params)["dm"]
    np.testing.assert_allclose(dm.vel, p, rtol=CONVERSION_RTOL)
    np.testing.assert_array_equal(dm.pos, pos)
