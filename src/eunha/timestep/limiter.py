"""Saitoh & Makino (2009) time-step limiter on the integer timeline.

Neighbouring gas particles may differ by at most ``MAX_BIN_DIFFERENCE = 2`` step powers (a factor of 4 in
step length).  Two parts:

1. an active particle's new bin is capped at ``min_j bin_j + 2`` over its neighbours (active ones with their
   capped new bins, inactive ones with their current bins), to the unique largest bins that satisfy every
   such constraint (:func:`limit_and_wake`);
2. an *inactive* neighbour whose bin exceeds ``bin_i + 2`` of an active particle i is **woken up at once**: its
   current step is cut short so that it ends at the first tick after now that is a multiple of the allowed
   step ``2**(bin_i + 2)``, and its first half kick is corrected to the length of the step it actually takes
   (and its drift since the start of the step with it), so that over the shortened step the particle receives
   exactly the kick ``(a_begin + a_end)/2 * dt_actual`` of a KDK step of that length.  (Saitoh & Makino 2009;
   Durier & Dalla Vecchia 2012 show the kick correction is what keeps energy conservation.)

Neighbour relations come from the CSR lists of the active particles (the force lists: j with
``r_ij < max(h_i, h_j)``).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..parallel import threads_for

__all__ = ["MAX_BIN_DIFFERENCE", "limit_and_wake", "restart_step_now", "wake_up"]

#: largest allowed difference of time bins between neighbours (factor 4 in step length)
MAX_BIN_DIFFERENCE = 2


@njit(cache=True)
def _grow(a, n):
    """``a`` with twice the room, its first ``n`` entries kept."""
    b = np.empty(2 * a.shape[0], dtype=a.dtype)
    b[:n] = a[:n]
    return b


@njit(cache=True, parallel=True)
def _cap_pass(act, inv_rows, offsets, nb_idx, time_bin, slot, cur, nxt, max_diff):
    """One Jacobi pass of the cap: ``nxt[p] = min(cur[p], bin_j + max_diff)`` over the neighbours j of
    ``act[p]`` (active ones with ``cur``, inactive ones with ``time_bin``); rows visited in storage order.
    Returns the number of particles whose cap fell."""
    nt = inv_rows.shape[0]
    changed = 0
    for t in prange(nt):
        p = inv_rows[t]
        i = act[p]
        cap = cur[p]
        for q in range(offsets[t], offsets[t + 1]):
            j = nb_idx[q]
            if j == i:
                continue
            sj = slot[j]
            bj = cur[sj] if sj >= 0 else np.int64(time_bin[j])
            if bj + max_diff < cap:
                cap = bj + max_diff
        nxt[p] = cap
        if cap != cur[p]:
            changed += 1
    return changed


@njit(cache=True, parallel=True)
def _wake_counts(act, inv_rows, offsets, nb_idx, time_bin, slot, out, max_diff):
    """Per row, the number of inactive neighbours j whose bin exceeds ``out_i + max_diff`` (the entries that can
    wake a particle); one parallel pass, so that the serial pass below reads only the rows that have any."""
    nt = inv_rows.shape[0]
    cnt = np.zeros(nt, dtype=np.int64)
    for t in prange(nt):
        b = out[inv_rows[t]] + max_diff
        c = 0
        for q in range(offsets[t], offsets[t + 1]):
            j = nb_idx[q]
            if slot[j] < 0 and time_bin[j] > b:
                c += 1
        cnt[t] = c
    return cnt


@njit(cache=True)
def _wake_pass(act, inv_rows, offsets, nb_idx, time_bin, slot, out, max_diff, allowed, rows_with):
    """allowed(j) = min_i out_i + max_diff over the active i that list the inactive j; returns the woken
    particles (ascending) and their allowed bins, and restores ``allowed``.

    Only the entries with ``time_bin[j] > out_i + max_diff`` are read (in the rows ``rows_with``, ascending):
    j is woken if and only if it has such an entry, and the other entries of a woken j are larger than its
    minimum, so the result is the minimum over all the active particles that list j."""
    touched = np.empty(256, dtype=np.int64)
    nt = 0
    for r in range(rows_with.shape[0]):
        t = rows_with[r]
        b = out[inv_rows[t]] + max_diff
        for q in range(offsets[t], offsets[t + 1]):
            j = nb_idx[q]
            if slot[j] < 0 and time_bin[j] > b and b < allowed[j]:
                if allowed[j] == 127:
                    if nt == touched.shape[0]:
                        touched = _grow(touched, nt)
                    touched[nt] = j
                    nt += 1
                allowed[j] = b
    woken = np.sort(touched[:nt])
    wbin = np.empty(nt, dtype=np.int64)
    for a in range(nt):
        wbin[a] = allowed[woken[a]]
    for a in range(nt):
        allowed[touched[a]] = 127
    return woken, wbin


def limit_and_wake(act, rows, offsets, nb_idx, time_bin, new_bin, max_diff, slot, allowed):
    """Both parts of the limiter over the force lists of the active particles ``act`` (ascending).

    Row ``rows[p]`` of the CSR lists (``offsets``, ``nb_idx``) holds the neighbours of ``act[p]`` (the lists may
    come in another order than ``act``); ``time_bin`` the current bins (read for inactive neighbours),
    ``new_bin[p]`` the criterion bin of ``act[p]``.

    1. The active particles' new bins are capped to the largest bins that satisfy every constraint
       ``bin_i <= bin_j + max_diff`` over the neighbour pairs (active neighbours with their capped bins,
       inactive ones with their current bins) and ``bin_i <= new_bin_i``: Jacobi passes from ``new_bin`` until
       nothing changes.  That solution is unique, so it depends neither on the order of the particles nor on
       the number of threads (a fixed number of in-order passes would leave some chains of caps unfinished).
    2. Each inactive neighbour j gets allowed(j) = min_i bin_i + max_diff over the active i that list it, and
       is woken if ``time_bin[j] > allowed(j)``.

    ``slot`` (N, int32 or int64, all -1) and ``allowed`` (N, int8, all 127) are scratch arrays that are restored before
    returning, so a step costs in proportion to the lists, not to N.  Returns (capped new bins, woken particles
    ascending, their allowed bins).
    """
    act = np.asarray(act, dtype=np.int64)
    na = act.shape[0]
    with threads_for(int(offsets[-1]) if offsets.shape[0] else 0):
        return _limit_and_wake(act, rows, offsets, nb_idx, time_bin, new_bin, max_diff, slot, allowed, na)


def _limit_and_wake(act, rows, offsets, nb_idx, time_bin, new_bin, max_diff, slot, allowed, na):
    inv_rows = np.empty(na, dtype=np.int64)
    inv_rows[np.asarray(rows, dtype=np.int64)] = np.arange(na, dtype=np.int64)
    slot[act] = np.arange(na, dtype=slot.dtype)
    try:
        cur = np.asarray(new_bin, dtype=np.int64).copy()
        nxt = np.empty_like(cur)
        while _cap_pass(act, inv_rows, offsets, nb_idx, time_bin, slot, cur, nxt, max_diff):
            cur, nxt = nxt, cur
        cnt = _wake_counts(act, inv_rows, offsets, nb_idx, time_bin, slot, nxt, max_diff)
        rows_with = np.flatnonzero(cnt)
        woken, wbin = _wake_pass(act, inv_rows, offsets, nb_idx, time_bin, slot, nxt, max_diff, allowed, rows_with)
    finally:
        slot[act] = -1
    return nxt, woken, wbin


def wake_up(idx, allowed_bin, ti_now, t_begin, dt_base, clock, pos, vel, acc, acc_hydro, integrated,
            ti_begin, ti_end, time_bin) -> None:
    """Cut the current steps of particles ``idx`` short (in place), correcting their half kick and drift.

    The new end is the first tick after ``ti_now`` that is a multiple of ``2**allowed_bin``.  The first half
    kick was done over [tau_begin, tau_mid_old] and must cover [tau_begin, tau_mid_new]: the velocity gets
    ``acc * gravkick(tau_mid_old, tau_mid_new) + acc_hydro * hydrokick(...)`` and each of the hydro scheme's
    integrated variables (``integrated``: a list of (value, rate) arrays, e.g. the entropy and dA/dt)
    ``rate * physical_time(...)``; the position, drifted since tau_begin with the old half-step velocity, gets
    ``dv * drift(tau_begin, tau_now)``.  ``clock`` (:mod:`eunha.timestep.clock`) supplies the factors, so this
    is exact for Newtonian (all factors are time differences: dv = a (L_new - L_old) / 2) and comoving runs.
    ``t_begin`` and ``dt_base`` map ticks to the timeline variable (tau = t_begin + ti dt_base).
    """
    if idx.size == 0:
        return
    step = np.int64(1) << allowed_bin.astype(np.int64)
    new_end = (np.int64(ti_now) // step + 1) * step
    new_end = np.minimum(new_end, ti_end[idx])
    tb = ti_begin[idx].astype(np.float64)
    tau_b = t_begin + tb * dt_base
    mid_old = t_begin + 0.5 * (tb + ti_end[idx].astype(np.float64)) * dt_base
    mid_new = t_begin + 0.5 * (tb + new_end.astype(np.float64)) * dt_base
    tau_now = t_begin + float(ti_now) * dt_base
    dv = acc[idx] * np.asarray(clock.gravkick(mid_old, mid_new))[:, None]
    if acc_hydro is not None:
        dv += acc_hydro[idx] * np.asarray(clock.hydrokick(mid_old, mid_new))[:, None]
    vel[idx] += dv
    pos[idx] += dv * np.broadcast_to(np.asarray(clock.drift(tau_b, tau_now)), (idx.size,))[:, None]
    for value, rate in integrated or ():
        value[idx] += rate[idx] * clock.physical_time(mid_old, mid_new)
    ti_end[idx] = new_end
    time_bin[idx] = allowed_bin.astype(time_bin.dtype)


def restart_step_now(idx, new_bin, ti_now, t_begin, dt_base, clock, pos, vel, acc, acc_hydro, integrated,
                     ti_begin, ti_end, time_bin) -> None:
    """End the current steps of inactive particles ``idx`` now and start new steps of bins ``new_bin`` (in
    place): SWIFT's ``timestep_sync`` for particles whose state a subgrid model changed (feedback heating).

    The cut step [tau_begin, tau_now] becomes a KDK step of that length with the particle's last accelerations
    at both ends (forces at tau_now are not known for an inactive particle): the half-step velocity is moved to
    the middle of the cut step (and the drift since tau_begin corrected for it, as in :func:`wake_up`), then
    kicked to a full-step velocity at tau_now; the integrated variables get their rate over [tau_mid_old,
    tau_now].  The new step starts at ``ti_now`` with its first half kick (same accelerations and rates).  A
    shortened step of the SM09 wake-up keeps its beginning, so its second half kick would apply the new, large
    force of a just-heated particle over half of its long old step; this restart does not.
    """
    if idx.size == 0:
        return
    n = idx.size
    tb = ti_begin[idx].astype(np.float64)
    tau_b = t_begin + tb * dt_base
    mid_old = t_begin + 0.5 * (tb + ti_end[idx].astype(np.float64)) * dt_base
    tau_now = np.full(n, t_begin + float(ti_now) * dt_base)
    mid_cut = 0.5 * (tau_b + tau_now)
    steps = np.int64(1) << new_bin.astype(np.int64)
    mid_new = tau_now + 0.5 * steps.astype(np.float64) * dt_base

    def kick(t0, t1):
        dv = acc[idx] * np.asarray(clock.gravkick(t0, t1))[:, None]
        if acc_hydro is not None:
            dv += acc_hydro[idx] * np.asarray(clock.hydrokick(t0, t1))[:, None]
        return dv

    dv = kick(mid_old, mid_cut)
    vel[idx] += dv
    pos[idx] += dv * np.asarray(clock.drift(tau_b, tau_now))[:, None]
    vel[idx] += kick(mid_cut, tau_now) + kick(tau_now, mid_new)
    for value, rate in integrated or ():
        value[idx] += rate[idx] * (np.asarray(clock.physical_time(mid_old, tau_now))
                                   + np.asarray(clock.physical_time(tau_now, mid_new)))
    ti_begin[idx] = ti_now
    ti_end[idx] = ti_now + steps
    time_bin[idx] = new_bin.astype(time_bin.dtype)
