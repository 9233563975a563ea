"""Kick-drift-kick leapfrog on the integer timeline (paper section 4; GADGET-2/4, SWIFT).

State between a particle's kicks: ``vel`` and ``entropy`` hold the *half-step* values
``v(t_mid) = v(t_begin) + a(t_begin) dt / 2`` (first half kick at the start of the step), where
``t_mid = t_begin + dt / 2``.  Positions are drifted with that velocity, which is exact for a particle
between its kicks, so any particle can be drifted to any time.  Forces at a sync point need velocities and
entropies at that time: they are *predicted* as ``v(t) = v_half + a (t - t_mid)`` (for an active particle
at the end of its step this is ``v_half + a dt / 2``, the usual KDK predictor).  The second half kick then
uses the *new* acceleration: ``v(t_end) = v_half + a_new dt / 2``.

Kicks and predictions are done in :mod:`eunha.simulation` with the factors of :mod:`eunha.timestep.clock`
(time differences in a Newtonian run, GADGET's drift/kick integrals in ln a in a cosmological one): in the
formulas above ``a dt`` becomes ``acc * gravkick + acc_hydro * hydrokick`` and ``v dt`` becomes ``vel * drift``.
This module keeps the two operations on positions.
"""

from __future__ import annotations

import numpy as np

__all__ = ["drift_positions", "wrap_periodic"]


def wrap_periodic(pos: np.ndarray, box: np.ndarray, ndim: int) -> None:
    """Wrap positions into [0, L) along the first ``ndim`` axes, in place."""
    for d in range(ndim):
        np.mod(pos[:, d], box[d], out=pos[:, d])
        # np.mod can return exactly L for tiny negative inputs
        pos[pos[:, d] >= box[d], d] = 0.0


def drift_positions(pos: np.ndarray, vel: np.ndarray, dt: float) -> None:
    """x += v dt for every particle (in place); ``vel`` is the half-step velocity."""
    pos += vel * dt
