"""The relative opening criterion gets each particle's previous acceleration from the run (issue 16): one tree
walk per evaluation after the first, instead of a geometric first pass every time."""

from pathlib import Path

import numpy as np

import eunha.gravity.runner as runner
from eunha.config import load_parameters
from eunha.simulation import Simulation

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _run(tmp_path, criterion, monkeypatch):
    calls = []
    real = runner.evaluate

    def spy(*args, **kw):
        old = kw.get("old_accelerations")
        calls.append(None if old is None else np.array(old))
        return real(*args, **kw)

    monkeypatch.setattr(runner, "evaluate", spy)
    params = load_parameters(EXAMPLES / "plummer" / "plummer.yml",
                             ["InitialConditions:particles=500", "TimeIntegration:time_end=0.05", "Output:times=[]",
                              "Output:check_after_run=false", f"Gravity:criterion={criterion}"])
    sim = Simulation(params, tmp_path / criterion)
    summary = sim.run(progress=False)
    return calls, summary, sim


def test_relative_criterion_receives_previous_accelerations(tmp_path, monkeypatch):
    calls, summary, sim = _run(tmp_path, "relative", monkeypatch)
    assert calls[0] is None  # the first evaluation has no previous acceleration: geometric first pass
    assert len(calls) > 2 and all(c is not None for c in calls[1:])
    assert all(np.all(np.isfinite(c)) and np.any(c != 0) for c in calls[1:])
    assert summary.energy_relative_error < 1e-4


def test_geometric_criterion_gets_none(tmp_path, monkeypatch):
    calls, _, _ = _run(tmp_path, "geometric", monkeypatch)
    assert all(c is None for c in calls)
