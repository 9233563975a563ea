"""Problem-specific comparisons run at the end of ``eunha run`` (``Output.check_after_run``).

Each entry of :data:`POST_RUN` takes (parameters, run summary), logs its error measures and writes its
figure into the output directory.  Problems without an analytic comparison have no entry.
"""

from __future__ import annotations

import logging

__all__ = ["POST_RUN", "post_run"]

log = logging.getLogger(__name__)


def _riemann(params, summary) -> dict:
    from .riemann_check import plot_riemann, riemann_errors

    ic = params.InitialConditions
    left = (ic.left.rho, ic.left.P, ic.left.v)
    right = (ic.right.rho, ic.right.P, ic.right.v)
    box = params.Run.box_vector()[0]
    gamma = params.Hydro.gamma
    snaps = []
    results = {}
    for s in summary.snapshots:
        try:
            errs = riemann_errors(s, left, right, gamma, box)
        except ValueError as exc:  # the waves of the two discontinuities have met: no exact solution
            log.info("%s: no exact comparison (%s)", s.name, exc)
            continue
        snaps.append(s)
        results[s.name] = errs
        log.info("%s: t = %g  N_window = %d  L1(rho) = %.4f  L1(v) = %.4f  L1(P) = %.4f", s.name,
                 errs["time"], errs["n_window"], errs["L1_rho"], errs["L1_v"], errs["L1_P"])
    if not snaps:
        return results
    fig = plot_riemann(snaps, left, right, gamma, box, summary.output_dir / "riemann.png", params.Run.name)
    log.info("figure: %s", fig)
    return results


POST_RUN = {"riemann": _riemann}


def post_run(params, summary) -> dict | None:
    """Run the comparison registered for the run's IC type, if there is one."""
    fn = POST_RUN.get(params.InitialConditions.type)
    if fn is None:
        return None
    return fn(params, summary)
