"""Initial conditions that cannot fit in memory are refused before anything is allocated or written."""

from pathlib import Path

import eunha.ics as ics
from eunha.cli import main
from eunha.config import load_parameters

SEDOV = Path(__file__).resolve().parents[2] / "examples" / "sedov" / "sedov.yml"


def test_huge_sedov_is_refused_before_work(tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["run", str(SEDOV), "-P", "InitialConditions:particles_per_side=2048", "--output-dir", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert "8,589,934,592 particles need about" in err and "GiB are available" in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_estimate_counts_every_species(monkeypatch):
    params = load_parameters(SEDOV, ["InitialConditions:particles_per_side=32"])
    assert ics.expected_particle_counts(params) == {"gas": 32**3}
    # 32^3 gas fits in 1 GiB, not in 1 MiB
    monkeypatch.setattr(ics, "_available_memory_bytes", lambda: 2**30)
    ics.check_memory(params)
    monkeypatch.setattr(ics, "_available_memory_bytes", lambda: 2**20)
    try:
        ics.check_memory(params)
    except ics.ICError as exc:
        assert "32,768 particles" in str(exc)
    else:
        raise AssertionError("not refused")
