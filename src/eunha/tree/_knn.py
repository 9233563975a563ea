"""Exact k-nearest-neighbour search on the oct-sibling tree (numba kernels and their driver).

* Tree particles (:func:`knn_search`, behind :func:`eunha.tree.knn`): targets in groups / super-groups,
  seed bound, one walk per super-group, exact selection per target (:func:`knn_groups_kernel` and its
  serial twin :func:`knn_groups_serial`); :func:`knn_line_kernel` for sorted 1D lines.
* Arbitrary points (:func:`knn_points_search`, behind :func:`eunha.tree.knn_points`):
  :func:`knn_points_kernel`, one walk per point.

Walk structure, pruning slack and minimum image: :mod:`eunha.tree._common`.
"""

# ruff: noqa: FURB136, PLR1730  (explicit selects keep the numba hot loops branch-free)
from __future__ import annotations

import numba
import numpy as np
from numba import njit, prange

from ._build import wrap_positions
from ._common import (
    PRUNE_REL,
    _mi_abs,
    abs_slack,
    axis_periods,
    group_bounds,
    node_boxes,
    tree_targets,
)

__all__ = [
    "GROUP_MAX",
    "SUPER_MAX",
    "knn_groups_kernel",
    "knn_groups_serial",
    "knn_job",
    "knn_line_kernel",
    "knn_points_kernel",
    "knn_points_search",
    "knn_search",
    "line_is_sorted",
]

# Targets per parallel chunk (the per-chunk scratch arrays are allocated once per chunk).
_CHUNK = 64
# Super-groups per parallel chunk in the grouped kNN, and initial candidate-buffer size.
_GROUP_CHUNK = 4
_CAP0 = 2048
# Largest group (targets sharing one filtered candidate list) and super-group (targets sharing one
# tree walk) in the grouped kNN.
GROUP_MAX = 16
SUPER_MAX = 128
# The first gather uses this fraction of the seed bound (tuning only: results are exact anyway).
_SEED_FRAC = 0.85
# Bisection steps for upper bounds on the k-th distance and for the final threshold refinement.
_NBIS_BOUND = 4
_NREF_MAX = 12


@njit(cache=True)
def _count_le(dd, m, v):
    """Number of dd[:m] <= v (branch-free, vectorisable)."""
    c = 0
    for j in range(m):
        c += np.int64(dd[j] <= v)
    return c


@njit(cache=True)
def _kth_bound(dd, m, k, lo, hi, nbis):
    """Bisect [lo, hi] (count(dd <= hi) >= k assumed) and return a value v with count(dd <= v) >= k."""
    for _ in range(nbis):
        mid = 0.5 * (lo + hi)
        if _count_le(dd, m, mid) >= k:
            hi = mid
        else:
            lo = mid
    return hi


@njit(cache=True)
def _point_d2(pos, a0, n, x, y, z, Lw, dd):
    """dd[j] = squared distance from (x, y, z) to particle a0 + j, j < n; returns max."""
    L0 = Lw[0]
    L1 = Lw[1]
    L2 = Lw[2]
    mx = 0.0
    for j in range(n):
        d0 = _mi_abs(pos[a0 + j, 0] - x, L0)
        d1 = _mi_abs(pos[a0 + j, 1] - y, L1)
        d2 = _mi_abs(pos[a0 + j, 2] - z, L2)
        v = d0 * d0 + d1 * d1 + d2 * d2
        dd[j] = v
        mx = v if v > mx else mx
    return mx


@njit(cache=True)
def _gather(
    gc0,
    gc1,
    gc2,
    ge0,
    ge1,
    ge2,
    thr,
    pos,
    bc,
    be,
    first_child,
    nxt,
    start,
    count,
    Lw,
    cx,
    cy,
    cz,
    cid,
):
    """Copy (SoA) every particle of every leaf whose bounding box is closer than sqrt(thr) to the box
    of centre gc / half-extent ge.  Returns the number of particles found (copied only while they fit
    the buffers: a return value > len(cx) means "grow the buffers and call again")."""
    L0 = Lw[0]
    L1 = Lw[1]
    L2 = Lw[2]
    cap = cx.shape[0]
    m = 0
    node = 0
    while node != -1:
        g0 = _mi_abs(gc0 - bc[node, 0], L0) - ge0 - be[node, 0]
        g1 = _mi_abs(gc1 - bc[node, 1], L1) - ge1 - be[node, 1]
        g2 = _mi_abs(gc2 - bc[node, 2], L2) - ge2 - be[node, 2]
        g0 = g0 if g0 > 0.0 else 0.0
        g1 = g1 if g1 > 0.0 else 0.0
        g2 = g2 if g2 > 0.0 else 0.0
        if g0 * g0 + g1 * g1 + g2 * g2 > thr:
            node = nxt[node]
            continue
        c = first_child[node]
        if c >= 0:
            node = c
            continue
        s0 = start[node]
        nc = count[node]
        if m + nc <= cap:
            for j in range(nc):
                cx[m + j] = pos[s0 + j, 0]
                cy[m + j] = pos[s0 + j, 1]
                cz[m + j] = pos[s0 + j, 2]
                cid[m + j] = s0 + j
        m += nc
        node = nxt[node]
    return m


@njit(cache=True)
def _bucket_sort(sd, si, ns, top, ndim, tmp, bk):
    """Sort (sd, si)[:ns] by ascending sd, sd in [-1, top] (-1 only for the target itself).

    One counting-sort pass on the key floor(B (sd/top)^(ndim/2)) (close to uniform for particles
    spread in an ndim-ball, B ~ 2 ns buckets) followed by an insertion-sort pass that fixes the order
    inside buckets: branch-light, and exact whatever the distribution (the last pass alone is a
    correct sort).  Scratch: tmp (float, >= ns), bk (int64, >= 2 ns + B + 1).
    """
    if ns <= 1:
        return
    nb = 2 * ns
    cnt = bk[2 * ns : 2 * ns + nb + 1]
    for b in range(nb + 1):
        cnt[b] = 0
    inv = 1.0 / top if top > 0.0 else 0.0
    for j in range(ns):
        u = sd[j] * inv
        u = u if u > 0.0 else 0.0
        if ndim == 3:
            u = u * np.sqrt(u)
        elif ndim == 1:
            u = np.sqrt(u)
        q = np.int64(u * nb)
        q = q if q < nb else nb - 1
        bk[j] = q
        cnt[q + 1] += 1
    for b in range(nb):
        cnt[b + 1] += cnt[b]
    for j in range(ns):
        q = bk[j]
        pp = cnt[q]
        cnt[q] = pp + 1
        tmp[pp] = sd[j]
        bk[ns + pp] = si[j]
    for j in range(ns):
        sd[j] = tmp[j]
        si[j] = bk[ns + j]
    for a in range(1, ns):
        v = sd[a]
        iv = si[a]
        b = a
        while b > 0 and sd[b - 1] > v:
            sd[b] = sd[b - 1]
            si[b] = si[b - 1]
            b -= 1
        sd[b] = v
        si[b] = iv


@njit(cache=True)
def _select(p, x, y, z, k, m, hi, rok2, cx, cy, cz, cid, Lw, dd, sd, si, bk, ndim):
    """k nearest candidates of target p (tree index) at (x, y, z), self first.

    ``rok2``: every particle with d^2 <= rok2 is among the m candidates.  ``hi``: an upper bound on the
    true k-th d^2 (inf if unknown).  If at least k candidates have d^2 <= rok2 the result is exact:
    (sd, si)[:k] are the k smallest d^2 / tree indices ascending with sd[0] = -1 for p itself, and the
    number of sorted entries (>= k) is returned with bound 0.  Otherwise returns (-1, bound) with a
    valid upper bound on the true k-th d^2 (k-th smallest candidate, inf if m < k).
    ``bk`` is int64 scratch of size >= 2 m + 1, ``dd`` float scratch of size >= m.
    """
    L0 = Lw[0]
    L1 = Lw[1]
    L2 = Lw[2]
    for j in range(m):
        d0 = _mi_abs(cx[j] - x, L0)
        d1 = _mi_abs(cy[j] - y, L1)
        d2 = _mi_abs(cz[j] - z, L2)
        dd[j] = d0 * d0 + d1 * d1 + d2 * d2
    top = rok2 if rok2 < hi else hi
    c = _count_le(dd, m, top)
    if c < k:
        if m < k:
            return -1, hi
        mx = 0.0
        for j in range(m):
            mx = dd[j] if dd[j] > mx else mx
        b = _kth_bound(dd, m, k, top, mx, _NBIS_BOUND)
        return -1, (b if b < hi else hi)
    # shrink the threshold until little more than k candidates pass
    extra = max(2, k >> 3)
    lo = 0.0
    it = 0
    while c > k + extra and it < _NREF_MAX:
        mid = 0.5 * (lo + top)
        cm = _count_le(dd, m, mid)
        if cm >= k:
            top = mid
            c = cm
        else:
            lo = mid
        it += 1
    # branch-free compaction of the candidates with d^2 <= top; the target itself gets -1 so that it
    # sorts first even among exact duplicates
    ns = 0
    for j in range(m):
        si[ns] = j
        ns += dd[j] <= top
    for a in range(ns):
        j = si[a]
        q = cid[j]
        sd[a] = -1.0 if q == p else dd[j]
        si[a] = q
    _bucket_sort(sd, si, ns, top, ndim, dd, bk)
    return ns, 0.0


@njit(cache=True)
def _write_row(row, p, k, sd, si, order, out_d, out_i):
    """Row ``row`` of the result; ``out_d`` may hold only the last ``out_d.shape[1]`` distance columns."""
    off = k - out_d.shape[1]
    if off == 0:
        out_d[row, 0] = 0.0
    out_i[row, 0] = order[p]
    for a in range(1, k):
        if a >= off:
            out_d[row, a - off] = np.sqrt(sd[a])
        out_i[row, a] = order[si[a]]


@njit(cache=True)
def _group_box(tgt, t0, t1, pos, flag):
    """Centre and half extent of the bounding box of targets tgt[t0:t1] (only those with flag >= 0
    if flag is non-empty)."""
    lo0 = np.inf
    lo1 = np.inf
    lo2 = np.inf
    hi0 = -np.inf
    hi1 = -np.inf
    hi2 = -np.inf
    for t in range(t0, t1):
        if flag.shape[0] > 0 and flag[t - t0] < 0:
            continue
        p = tgt[t]
        lo0 = min(lo0, pos[p, 0])
        hi0 = max(hi0, pos[p, 0])
        lo1 = min(lo1, pos[p, 1])
        hi1 = max(hi1, pos[p, 1])
        lo2 = min(lo2, pos[p, 2])
        hi2 = max(hi2, pos[p, 2])
    return (
        0.5 * (lo0 + hi0),
        0.5 * (lo1 + hi1),
        0.5 * (lo2 + hi2),
        0.5 * (hi0 - lo0),
        0.5 * (hi1 - lo1),
        0.5 * (hi2 - lo2),
    )


@njit(cache=True)
def _filter_box(gc0, gc1, gc2, ge0, ge1, ge2, thr, m, sx, sy, sz, sid, Lw, cx, cy, cz, cid, tmp):
    """Copy the candidates (sx, sy, sz, sid)[:m] closer than sqrt(thr) to a box into (cx, ..).

    Two loops: squared gaps into ``tmp`` (vectorisable), then a branch-free compaction.
    """
    L0 = Lw[0]
    L1 = Lw[1]
    L2 = Lw[2]
    for j in range(m):
        g0 = _mi_abs(sx[j] - gc0, L0) - ge0
        g1 = _mi_abs(sy[j] - gc1, L1) - ge1
        g2 = _mi_abs(sz[j] - gc2, L2) - ge2
        g0 = g0 if g0 > 0.0 else 0.0
        g1 = g1 if g1 > 0.0 else 0.0
        g2 = g2 if g2 > 0.0 else 0.0
        tmp[j] = g0 * g0 + g1 * g1 + g2 * g2
    n = 0
    for j in range(m):
        cx[n] = sx[j]
        cy[n] = sy[j]
        cz[n] = sz[j]
        cid[n] = sid[j]
        n += tmp[j] <= thr
    return n


@njit(cache=True)
def _candidate_buffers(cap):
    """Scratch for ``cap`` candidates: positions and ids (cx, cy, cz, cid), squared distances (dd),
    the selection (sd, si) and the bucket counts (bk, ``4 cap + 1``) of :func:`_select`."""
    return (
        np.empty(cap),
        np.empty(cap),
        np.empty(cap),
        np.empty(cap, dtype=np.int64),
        np.empty(cap),
        np.empty(cap),
        np.empty(cap, dtype=np.int64),
        np.empty(4 * cap + 1, dtype=np.int64),
    )


@njit(cache=True)
def _knn_scratch(cap):
    """Scratch of one super-group walk (:func:`_knn_super`): the super-group's gathered particles
    (sx, sy, sz, sid) and the candidate buffers of :func:`_candidate_buffers`."""
    cx, cy, cz, cid, dd, sd, si, bk = _candidate_buffers(cap)
    sx = np.empty(cap)
    sy = np.empty(cap)
    sz = np.empty(cap)
    sid = np.empty(cap, dtype=np.int64)
    return sx, sy, sz, sid, cx, cy, cz, cid, dd, sd, si, bk


@njit(cache=True)
def _knn_super(s0, s1, job, out_d, out_i, out_row, scratch, gbox, grok2, fb):
    """Exact kNN (self first) of the targets of groups s0..s1-1 (one super-group).

    For every group (targets sharing a small node g):

    1. Seed bound: the k-th nearest distance from the group's box centre among the particles of the
       smallest ancestor A of g with >= k particles (a valid upper bound for that point); the group
       radius is R1 = _SEED_FRAC * sqrt(seed bound) (a tuning choice: results are exact anyway).

    One stackless walk gathers all particles in leaves within max(R1) of the super-group's box
    (the "super set"), which is therefore complete within that distance of every target.  Each
    group filters from it the particles within its own R1 of its own box; a target whose k-th nearest
    candidate lies within R1 is done (exact: nothing within R1 can have been missed).  Otherwise its
    k-th nearest candidate is an upper bound b on its true k-th distance, and the search is repeated
    on the super-set particles within sqrt(b) of the target (if sqrt(b) <= max R1) or on a fresh
    gather of radius sqrt(b) around it: both complete within sqrt(b), hence exact.

    Returns 0, or a buffer size > len(cx) that is needed (then the call must be repeated).
    """
    (_ss, gstart, gnode, tgt, k, pos, bc, be, first_child, nxt, start, count, parent, order, Lw, abs2,
     _mg, _mgs, ndim) = job
    sx, sy, sz, sid, cx, cy, cz, cid, dd, sd, si, bk = scratch
    cap = cx.shape[0]
    ng = s1 - s0
    noflag = dd[:0]
    # per-group boxes and radii; super box
    lo0 = np.inf
    lo1 = np.inf
    lo2 = np.inf
    hi0 = -np.inf
    hi1 = -np.inf
    hi2 = -np.inf
    rs2 = 0.0
    for q in range(ng):
        gi = s0 + q
        gc0, gc1, gc2, ge0, ge1, ge2 = _group_box(tgt, gstart[gi], gstart[gi + 1], pos, noflag)
        gbox[q, 0] = gc0
        gbox[q, 1] = gc1
        gbox[q, 2] = gc2
        gbox[q, 3] = ge0
        gbox[q, 4] = ge1
        gbox[q, 5] = ge2
        lo0 = min(lo0, gc0 - ge0)
        hi0 = max(hi0, gc0 + ge0)
        lo1 = min(lo1, gc1 - ge1)
        hi1 = max(hi1, gc1 + ge1)
        lo2 = min(lo2, gc2 - ge2)
        hi2 = max(hi2, gc2 + ge2)
        a = gnode[gi]
        while count[a] < k:
            a = parent[a]
        na = count[a]
        if na > cap:
            return na
        mx = _point_d2(pos, start[a], na, gc0, gc1, gc2, Lw, dd)
        hc = _kth_bound(dd, na, k, 0.0, mx, _NBIS_BOUND)
        r1 = _SEED_FRAC * np.sqrt(hc)
        grok2[q] = r1 * r1
        rs2 = max(rs2, r1 * r1)
    ms = _gather(
        0.5 * (lo0 + hi0),
        0.5 * (lo1 + hi1),
        0.5 * (lo2 + hi2),
        0.5 * (hi0 - lo0),
        0.5 * (hi1 - lo1),
        0.5 * (hi2 - lo2),
        rs2 * (1.0 + PRUNE_REL) + abs2,
        pos,
        bc,
        be,
        first_child,
        nxt,
        start,
        count,
        Lw,
        sx,
        sy,
        sz,
        sid,
    )
    if ms > cap:
        return ms
    for q in range(ng):
        gi = s0 + q
        rok2 = grok2[q]
        m = _filter_box(
            gbox[q, 0],
            gbox[q, 1],
            gbox[q, 2],
            gbox[q, 3],
            gbox[q, 4],
            gbox[q, 5],
            rok2 * (1.0 + PRUNE_REL) + abs2,
            ms,
            sx,
            sy,
            sz,
            sid,
            Lw,
            cx,
            cy,
            cz,
            cid,
            dd,
        )
        t0 = gstart[gi]
        nfail = 0
        for t in range(t0, gstart[gi + 1]):
            p = tgt[t]
            ns, b = _select(
                p,
                pos[p, 0],
                pos[p, 1],
                pos[p, 2],
                k,
                m,
                np.inf,
                rok2,
                cx,
                cy,
                cz,
                cid,
                Lw,
                dd,
                sd,
                si,
                bk,
                ndim,
            )
            if ns < 0:
                fb[t - t0] = b
                nfail += 1
            else:
                fb[t - t0] = -1.0
                _write_row(out_row[t], p, k, sd, si, order, out_d, out_i)
        if nfail == 0:
            continue
        # targets with fewer than k candidates within R1: b bounds their k-th distance; search again
        # on a candidate set complete within sqrt(b) (the group's candidates are no longer needed)
        for t in range(t0, gstart[gi + 1]):
            b = fb[t - t0]
            if b < 0.0:
                continue
            p = tgt[t]
            x = pos[p, 0]
            y = pos[p, 1]
            z = pos[p, 2]
            if b == np.inf:  # fewer than k candidates at all: bound from A's particles
                a = gnode[gi]
                while count[a] < k:
                    a = parent[a]
                mx = _point_d2(pos, start[a], count[a], x, y, z, Lw, dd)
                b = _kth_bound(dd, count[a], k, 0.0, mx, _NBIS_BOUND)
            thr = b * (1.0 + PRUNE_REL) + abs2
            if b <= rs2:
                # the super set is complete within sqrt(rs2) >= sqrt(b) of this target
                m2 = _filter_box(
                    x, y, z, 0.0, 0.0, 0.0, thr, ms, sx, sy, sz, sid, Lw, cx, cy, cz, cid, dd
                )
            else:
                m2 = _gather(
                    x,
                    y,
                    z,
                    0.0,
                    0.0,
                    0.0,
                    thr,
                    pos,
                    bc,
                    be,
                    first_child,
                    nxt,
                    start,
                    count,
                    Lw,
                    cx,
                    cy,
                    cz,
                    cid,
                )
                if m2 > cap:
                    return m2
            ns, b = _select(p, x, y, z, k, m2, b, b, cx, cy, cz, cid, Lw, dd, sd, si, bk, ndim)
            _write_row(out_row[t], p, k, sd, si, order, out_d, out_i)
    return 0


@njit(cache=True)
def _knn_chunk(ch, job, out_d, out_i, out_row):
    """kNN of the super-groups ``ch * _GROUP_CHUNK ..`` (one work chunk of :func:`knn_groups_kernel`).

    The one body of both drivers (:func:`knn_groups_kernel`, :func:`knn_groups_serial`); ``job`` is the
    tuple of :func:`knn_job`.
    """
    (sstart, gstart, gnode, tgt, k, pos, bc, be, first_child, nxt, start, count, parent, order, Lw, abs2,
     max_groups, max_gsize, ndim) = job
    scratch = _knn_scratch(_CAP0)
    gbox = np.empty((max_groups, 6))
    grok2 = np.empty(max_groups)
    fb = np.empty(max_gsize)
    nsup = sstart.shape[0] - 1
    c1 = min(nsup, (ch + 1) * _GROUP_CHUNK)
    for sp in range(ch * _GROUP_CHUNK, c1):
        while True:
            need = _knn_super(
                sstart[sp], sstart[sp + 1], job, out_d, out_i, out_row, scratch, gbox, grok2, fb
            )
            if need == 0:
                break
            scratch = _knn_scratch(2 * need)


def knn_job(sstart, gstart, gnode, tgt, k, geo, max_groups, max_gsize, ndim):
    """The arguments of the grouped kNN as one tuple (``geo``: pos, bc, be, first_child, next, start,
    count, parent, order, Lw, abs2), for :func:`knn_groups_kernel` / :func:`knn_groups_serial`."""
    return (sstart, gstart, gnode, tgt, k, *geo, max_groups, max_gsize, ndim)


@njit(cache=True)
def _knn_nchunks(job):
    """Work chunks of ``_GROUP_CHUNK`` super-groups (``job[0]`` = sstart): fixed, not thread dependent."""
    return (job[0].shape[0] - 1 + _GROUP_CHUNK - 1) // _GROUP_CHUNK


@njit(cache=True, parallel=True)
def knn_groups_kernel(job, out_d, out_i, out_row):
    """kNN of tree particles ``tgt`` (tree indices, sorted), processed in groups and super-groups.

    ``job`` (:func:`knn_job`): group gi holds targets tgt[gstart[gi]:gstart[gi+1]] sharing node gnode[gi];
    super-group si holds groups sstart[si]:sstart[si+1].  Row out_row[t] of out_d / out_i receives target
    tgt[t]: column 0 is the particle itself (distance 0), then its k - 1 nearest other particles by
    ascending distance (original indices).  One thread per work chunk (:func:`_knn_chunk`).
    """
    for ch in prange(_knn_nchunks(job)):
        _knn_chunk(ch, job, out_d, out_i, out_row)


@njit(cache=True)
def knn_groups_serial(job, out_d, out_i, out_row):
    """Serial twin of :func:`knn_groups_kernel` (no thread start-up cost for small calls)."""
    for ch in range(_knn_nchunks(job)):
        _knn_chunk(ch, job, out_d, out_i, out_row)


@njit(cache=True, inline="always")
def _box_gap2(node, x, y, z, bc, be, Lw):
    """Squared distance from a point to the bounding box (centre bc, half extent be) of a node."""
    g0 = _mi_abs(x - bc[node, 0], Lw[0]) - be[node, 0]
    g1 = _mi_abs(y - bc[node, 1], Lw[1]) - be[node, 1]
    g2 = _mi_abs(z - bc[node, 2], Lw[2]) - be[node, 2]
    g0 = g0 if g0 > 0.0 else 0.0
    g1 = g1 if g1 > 0.0 else 0.0
    g2 = g2 if g2 > 0.0 else 0.0
    return g0 * g0 + g1 * g1 + g2 * g2


@njit(cache=True, parallel=True)
def knn_points_kernel(
    pts, k, pos, bc, be, first_child, nxt, start, count, parent, order, Lw, abs2, out_d, out_i, ndim
):
    """kNN of arbitrary points ``pts`` (N_q, 3) (already wrapped if periodic); nothing excluded.

    Per point: descend from the root into the daughter with the smallest box distance among those
    holding >= k particles; the k-th nearest distance among that node's particles bounds the answer;
    one stackless walk gathers every particle within the bound (complete), and the k smallest are
    selected exactly.
    """
    nq = pts.shape[0]
    nchunk = (nq + _CHUNK - 1) // _CHUNK
    for ch in prange(nchunk):
        cap = _CAP0
        cx, cy, cz, cid, dd, sd, si, bk = _candidate_buffers(cap)
        t1 = min(nq, (ch + 1) * _CHUNK)
        for t in range(ch * _CHUNK, t1):
            x = pts[t, 0]
            y = pts[t, 1]
            z = pts[t, 2]
            seed = 0
            while True:
                c = first_child[seed]
                if c < 0:
                    break
                best = -1
                bestd = np.inf
                while c != -1 and parent[c] == seed:
                    if count[c] >= k:
                        d = _box_gap2(c, x, y, z, bc, be, Lw)
                        if d < bestd:
                            bestd = d
                            best = c
                    c = nxt[c]
                if best < 0:
                    break
                seed = best
            na = count[seed]
            b = np.inf
            while True:
                if na > cap:
                    m = na
                else:
                    mx = _point_d2(pos, start[seed], na, x, y, z, Lw, dd)
                    b = _kth_bound(dd, na, k, 0.0, mx, _NBIS_BOUND)
                    m = _gather(
                        x,
                        y,
                        z,
                        0.0,
                        0.0,
                        0.0,
                        b * (1.0 + PRUNE_REL) + abs2,
                        pos,
                        bc,
                        be,
                        first_child,
                        nxt,
                        start,
                        count,
                        Lw,
                        cx,
                        cy,
                        cz,
                        cid,
                    )
                if m <= cap:
                    break
                cap = 2 * m
                cx, cy, cz, cid, dd, sd, si, bk = _candidate_buffers(cap)
            _select(-1, x, y, z, k, m, b, b, cx, cy, cz, cid, Lw, dd, sd, si, bk, ndim)
            for a in range(k):
                out_d[t, a] = np.sqrt(sd[a])
                out_i[t, a] = order[si[a]]


# ------------------------------------------------------------------------------------------------
# 1D kNN: merge of monotone runs along the sorted line
# ------------------------------------------------------------------------------------------------
@njit(cache=True)
def line_is_sorted(pos):
    """True if ``pos[:, 0]`` is non-decreasing and the other two components are all zero."""
    n = pos.shape[0]
    bad = 0
    for i in range(n):
        bad += np.int64(pos[i, 1] != 0.0) + np.int64(pos[i, 2] != 0.0)
    for i in range(1, n):
        bad += np.int64(pos[i, 0] < pos[i - 1, 0])
    return bad == 0


@njit(cache=True, inline="always")
def _line_head(xj, xp, L, want_near):
    """Squared minimum-image distance of a particle at xj from xp, or inf if the run does not own
    it: a run owns the particle if the minimum image picks its branch, ``|s|`` (``want_near``) or
    ``L - |s|``.
    """
    a = abs(xj - xp)
    t = L - a
    if want_near:
        return a * a if a <= t else np.inf
    return t * t if t < a else np.inf


@njit(cache=True)
def knn_line_kernel(tgt, out_row, k, x, L, order, out_d, out_i):
    """Exact kNN (self first) on a line whose tree positions ``x`` are sorted ascending.

    The squared distance used is exactly the one of the general walk (``d = |s|`` or ``L - |s|``,
    ``s = x_j - x_p``, whichever is smaller, i.e. :func:`_mi_abs`; ``L = inf`` if not periodic).
    The other particles split into four runs along which that distance is non-decreasing: to the
    right of p, the ones whose nearest image is to the right (``j = p+1, p+2, ..``) and the ones whose
    nearest image is across the periodic boundary (``j = n-1, n-2, ..``); likewise to the left
    (``j = p-1, ..`` and ``j = 0, 1, ..``).  Repeatedly taking the smallest of the four run heads is
    an exact k-way merge (O(k) per target).  Distances written are ``sqrt(d*d)`` as in the general
    search; among exact ties the run order decides.
    """
    n = x.shape[0]
    for t in range(tgt.shape[0]):
        p = tgt[t]
        row = out_row[t]
        xp = x[p]
        out_d[row, 0] = 0.0
        out_i[row, 0] = order[p]
        r1 = p + 1
        r2 = n - 1
        l1 = p - 1
        l2 = 0
        h_r1 = _line_head(x[r1], xp, L, True) if r1 < n else np.inf
        h_r2 = _line_head(x[r2], xp, L, False) if r2 > p else np.inf
        h_l1 = _line_head(x[l1], xp, L, True) if l1 >= 0 else np.inf
        h_l2 = _line_head(x[l2], xp, L, False) if l2 < p else np.inf
        for a in range(1, k):
            best = h_r1
            which = 0
            if h_l1 < best:
                best = h_l1
                which = 1
            if h_r2 < best:
                best = h_r2
                which = 2
            if h_l2 < best:
                best = h_l2
                which = 3
            out_d[row, a] = np.sqrt(best)
            if which == 0:
                out_i[row, a] = order[r1]
                r1 += 1
                h_r1 = _line_head(x[r1], xp, L, True) if r1 < n else np.inf
            elif which == 1:
                out_i[row, a] = order[l1]
                l1 -= 1
                h_l1 = _line_head(x[l1], xp, L, True) if l1 >= 0 else np.inf
            elif which == 2:
                out_i[row, a] = order[r2]
                r2 -= 1
                h_r2 = _line_head(x[r2], xp, L, False) if r2 > p else np.inf
            else:
                out_i[row, a] = order[l2]
                l2 += 1
                h_l2 = _line_head(x[l2], xp, L, False) if l2 < p else np.inf


# ------------------------------------------------------------------------------------------------
# drivers (called by eunha.tree.knn / knn_points)
# ------------------------------------------------------------------------------------------------
def knn_search(tree, k: int, targets, parallel_min: int, dist_cols: int | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`eunha.tree.knn` (see there); calls with fewer than ``parallel_min`` (targets x k) run serially."""
    n = tree.order.shape[0]
    k = int(k)
    if k < 1 or k > n:
        raise ValueError(f"k must be in [1, N={n}], got {k}")
    if dist_cols is not None and not 1 <= dist_cols <= k:
        raise ValueError(f"dist_cols must be in [1, k={k}], got {dist_cols}")
    if dist_cols is not None and dist_cols < k and (k == 1 or (tree.ndim == 1 and line_is_sorted(tree.pos))):
        d, i = knn_search(tree, k, targets, parallel_min)  # the line search writes every column
        return np.ascontiguousarray(d[:, k - dist_cols:]), i
    tgt, rows = tree_targets(tree, targets)
    nt = tgt.shape[0]
    dist = np.empty((nt, k if dist_cols is None else int(dist_cols)))
    # indices as int32 while they fit (half the memory of the (targets, k) table)
    idx = np.empty((nt, k), dtype=np.int32 if n < 2**31 else np.int64)
    if nt == 0:
        return dist, idx
    if k == 1:
        dist[:, 0] = 0.0
        idx[rows, 0] = tree.order[tgt]
        return dist, idx
    if tree.ndim == 1 and line_is_sorted(tree.pos):
        knn_line_kernel(
            tgt,
            rows,
            k,
            np.ascontiguousarray(tree.pos[:, 0]),
            float(axis_periods(tree)[0]),
            tree.order,
            dist,
            idx,
        )
        return dist, idx
    # groups (targets sharing a filtered candidate list) nested in super-groups (one walk each)
    gstart, sstart, gnode = group_bounds(
        tgt,
        tree.particle_leaf,
        tree.node_parent,
        tree.node_count,
        tree.node_count,
        GROUP_MAX,
        GROUP_MAX,
        SUPER_MAX,
        SUPER_MAX,
    )
    max_groups = int(np.max(np.diff(sstart)))
    max_gsize = int(np.max(np.diff(gstart)))
    geo = (
        tree.pos,
        *node_boxes(tree),
        tree.node_first_child,
        tree.node_next,
        tree.node_start,
        tree.node_count,
        tree.node_parent,
        tree.order,
        axis_periods(tree),
        abs_slack(tree),
    )
    job = knn_job(sstart, gstart, gnode, tgt, k, geo, max_groups, max_gsize, tree.ndim)
    if nt * k < parallel_min or numba.get_num_threads() == 1:
        knn_groups_serial(job, dist, idx, rows)
        return dist, idx
    # each target's row is written in place (rows are contiguous, so the writes stay local; a staging copy in tree
    # order would double the peak memory of a full-sync density step)
    knn_groups_kernel(job, dist, idx, rows)
    return dist, idx


def knn_points_search(tree, points: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`eunha.tree.knn_points` (see there)."""
    n = tree.order.shape[0]
    k = int(k)
    if k < 1 or k > n:
        raise ValueError(f"k must be in [1, N={n}], got {k}")
    pts = np.ascontiguousarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (N_q, 3), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError("points must be finite")
    pts = pts.copy()
    pts[:, tree.ndim :] = 0.0
    if tree.periodic:
        pts = wrap_positions(pts, tree.box, tree.ndim)
    nq = pts.shape[0]
    dist = np.empty((nq, k))
    idx = np.empty((nq, k), dtype=np.int64)
    if nq == 0:
        return dist, idx
    extra = 2.0 * float(np.max(np.abs(pts))) if nq else 0.0
    knn_points_kernel(
        pts,
        k,
        tree.pos,
        *node_boxes(tree),
        tree.node_first_child,
        tree.node_next,
        tree.node_start,
        tree.node_count,
        tree.node_parent,
        tree.order,
        axis_periods(tree),
        abs_slack(tree, extra),
        dist,
        idx,
        tree.ndim,
    )
    return dist, idx
