"""Numba walks on the oct-sibling tree: exact k nearest neighbours and range (ball) searches.

Every walk is the flat, stackless loop over the pre-ordered nodes::

    node = 0
    while node != -1:
        if open(node):
            if leaf: process its particles; node = next[node]
            else:    node = first_child[node]
        else:
            node = next[node]

Nodes are pruned with the distance from the query point (or the group's box) to the node's tight
bounding box, given as centre ``bc`` and half extent ``be`` (minimum image in periodic boxes; the
branch-free minimum image :func:`_mi_abs` takes the axis period ``Lw``, ``inf`` for a non-periodic
or unused axis).  Pruning is made conservative by a tiny slack
(:data:`PRUNE_REL`, :data:`PRUNE_ABS`) so that floating-point round-off can never prune a node that
holds a particle whose *computed* distance passes the test: the searches are exact with respect to the
pair distances they report.

Searches
--------
* kNN (:func:`knn_groups_kernel`): targets in groups / super-groups, seed bound, one walk per
  super-group, exact selection per target; :func:`knn_line_kernel` for sorted 1D lines.
* Range search (:func:`nw_chunks_parallel`): one walk per super-group collects every particle that
  can be a neighbour of one of its targets, sorted once by original index (:func:`_sort_by_id`),
  filtered per group and per target by order-preserving compactions, written in one pass to
  per-chunk buffers (:func:`_nw_chunk`) and copied to CSR (:func:`csr_assemble_parallel`).  The pair
  test compares squared distances with the thresholds of :func:`support_sq`, which is exactly
  ``sqrt(d2) < h``.
* Work is cut into chunks that do not depend on the thread count, and every ``parallel`` driver
  has a serial twin used for small calls, so results are bitwise the same for any thread count.

Performance notes: helpers taking arrays are kept out of per-target loops (each such call costs
atomic reference-count updates), and loop-invariant array entries such as ``Lw[a]`` are hoisted
into scalars (numba cannot tell LLVM that they do not alias the scratch arrays being written).

Public helper
-------------
:func:`min_image` (scalar, jitted) may be imported by other kernels.
"""

# ruff: noqa: FURB136, PLR1730  (explicit selects keep the numba hot loops branch-free)
from __future__ import annotations

import numpy as np
from numba import njit, prange

from ._build import bit_length

# Relative slack on squared pruning radii: covers the few-ulp differences between the box distance
# and a particle distance computed in another order (1e-10 >> 1e-16 round-off, costs nothing).
PRUNE_REL = 1.0e-10
# Absolute slack on squared radii in units of (coordinate scale)^2: covers the ~ulp(L) absolute
# error of coordinate differences when the radius itself is tiny.
PRUNE_ABS = 1.0e-19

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
def min_image(dx, box, periodic):
    """Minimum-image separation along one axis.

    Parameters
    ----------
    dx : float
        Coordinate difference ``x_j - x_i`` (any magnitude).
    box : float
        Periodic length ``L`` of this axis; ``L <= 0`` means the axis is not periodic.
    periodic : bool
        If False ``dx`` is returned unchanged.

    Returns
    -------
    float
        ``dx - L * round(dx / L)``, i.e. the image with ``-L/2 <= dx <= L/2`` (ties at exactly ``L/2``
        are left as they come).  Cheap branch for ``|dx| <= L/2``.
    """
    if periodic and box > 0.0:
        h = 0.5 * box
        if dx > h or dx < -h:
            dx = dx - box * np.floor(dx / box + 0.5)
    return dx


@njit(cache=True, inline="always")
def _mi_abs(d, L):
    """|minimum-image separation| along an axis; ``L = inf`` for a non-periodic axis.

    Valid for ``|d| < L`` (both coordinates wrapped into [0, L)); branch-free.
    """
    d = abs(d)
    t = L - d
    return t if t < d else d


@njit(cache=True)
def group_nodes(tgt, particle_leaf, parent, count, gmax):
    """Group node of every target: the largest ancestor-or-self of its leaf with <= gmax particles."""
    nt = tgt.shape[0]
    g = np.empty(nt, dtype=np.int64)
    for t in range(nt):
        node = particle_leaf[tgt[t]]
        while True:
            p = parent[node]
            if p < 0 or count[p] > gmax:
                break
            node = p
        g[t] = node
    return g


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
    out_d[row, 0] = 0.0
    out_i[row, 0] = order[p]
    for a in range(1, k):
        out_d[row, a] = np.sqrt(sd[a])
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
def _knn_super(
    s0,
    s1,
    gstart,
    gnode,
    tgt,
    k,
    pos,
    bc,
    be,
    first_child,
    nxt,
    start,
    count,
    parent,
    order,
    Lw,
    abs2,
    out_d,
    out_i,
    out_row,
    sx,
    sy,
    sz,
    sid,
    cx,
    cy,
    cz,
    cid,
    dd,
    sd,
    si,
    bk,
    gbox,
    grok2,
    fb,
    ndim,
):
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
def _knn_chunk(
    ch,
    sstart,
    gstart,
    gnode,
    tgt,
    k,
    pos,
    bc,
    be,
    first_child,
    nxt,
    start,
    count,
    parent,
    order,
    Lw,
    abs2,
    out_d,
    out_i,
    out_row,
    max_groups,
    max_gsize,
    ndim,
):
    """kNN of the super-groups ``ch * _GROUP_CHUNK ..`` (one work chunk of :func:`knn_groups_kernel`)."""
    cap = _CAP0
    sx = np.empty(cap)
    sy = np.empty(cap)
    sz = np.empty(cap)
    sid = np.empty(cap, dtype=np.int64)
    cx = np.empty(cap)
    cy = np.empty(cap)
    cz = np.empty(cap)
    cid = np.empty(cap, dtype=np.int64)
    dd = np.empty(cap)
    sd = np.empty(cap)
    si = np.empty(cap, dtype=np.int64)
    bk = np.empty(4 * cap + 1, dtype=np.int64)
    gbox = np.empty((max_groups, 6))
    grok2 = np.empty(max_groups)
    fb = np.empty(max_gsize)
    nsup = sstart.shape[0] - 1
    c1 = min(nsup, (ch + 1) * _GROUP_CHUNK)
    for sp in range(ch * _GROUP_CHUNK, c1):
        while True:
            need = _knn_super(
                sstart[sp],
                sstart[sp + 1],
                gstart,
                gnode,
                tgt,
                k,
                pos,
                bc,
                be,
                first_child,
                nxt,
                start,
                count,
                parent,
                order,
                Lw,
                abs2,
                out_d,
                out_i,
                out_row,
                sx,
                sy,
                sz,
                sid,
                cx,
                cy,
                cz,
                cid,
                dd,
                sd,
                si,
                bk,
                gbox,
                grok2,
                fb,
                ndim,
            )
            if need == 0:
                break
            cap = 2 * need
            sx = np.empty(cap)
            sy = np.empty(cap)
            sz = np.empty(cap)
            sid = np.empty(cap, dtype=np.int64)
            cx = np.empty(cap)
            cy = np.empty(cap)
            cz = np.empty(cap)
            cid = np.empty(cap, dtype=np.int64)
            dd = np.empty(cap)
            sd = np.empty(cap)
            si = np.empty(cap, dtype=np.int64)
            bk = np.empty(4 * cap + 1, dtype=np.int64)


@njit(cache=True, parallel=True)
def knn_groups_kernel(
    sstart,
    gstart,
    gnode,
    tgt,
    k,
    pos,
    bc,
    be,
    first_child,
    nxt,
    start,
    count,
    parent,
    order,
    Lw,
    abs2,
    out_d,
    out_i,
    out_row,
    max_groups,
    max_gsize,
    ndim,
):
    """kNN of tree particles ``tgt`` (tree indices, sorted), processed in groups and super-groups.

    Group gi holds targets tgt[gstart[gi]:gstart[gi+1]] sharing node gnode[gi]; super-group si holds
    groups sstart[si]:sstart[si+1].  Row out_row[t] of out_d / out_i receives target tgt[t]:
    column 0 is the particle itself (distance 0), then its k - 1 nearest other particles by
    ascending distance (original indices).
    """
    nchunk = (sstart.shape[0] - 1 + _GROUP_CHUNK - 1) // _GROUP_CHUNK
    for ch in prange(nchunk):
        _knn_chunk(
            ch,
            sstart,
            gstart,
            gnode,
            tgt,
            k,
            pos,
            bc,
            be,
            first_child,
            nxt,
            start,
            count,
            parent,
            order,
            Lw,
            abs2,
            out_d,
            out_i,
            out_row,
            max_groups,
            max_gsize,
            ndim,
        )


@njit(cache=True)
def knn_groups_serial(
    sstart,
    gstart,
    gnode,
    tgt,
    k,
    pos,
    bc,
    be,
    first_child,
    nxt,
    start,
    count,
    parent,
    order,
    Lw,
    abs2,
    out_d,
    out_i,
    out_row,
    max_groups,
    max_gsize,
    ndim,
):
    """Serial twin of :func:`knn_groups_kernel` (no thread start-up cost for small calls)."""
    nchunk = (sstart.shape[0] - 1 + _GROUP_CHUNK - 1) // _GROUP_CHUNK
    for ch in range(nchunk):
        _knn_chunk(
            ch,
            sstart,
            gstart,
            gnode,
            tgt,
            k,
            pos,
            bc,
            be,
            first_child,
            nxt,
            start,
            count,
            parent,
            order,
            Lw,
            abs2,
            out_d,
            out_i,
            out_row,
            max_groups,
            max_gsize,
            ndim,
        )


@njit(cache=True, parallel=True)
def scatter_rows(src_d, src_i, rows, out_d, out_i):
    """out_d[rows[t]] = src_d[t] (and the same for the indices), in parallel."""
    n = src_d.shape[0]
    kk = src_d.shape[1]
    for t in prange(n):
        r = rows[t]
        for a in range(kk):
            out_d[r, a] = src_d[t, a]
            out_i[r, a] = src_i[t, a]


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
        cx = np.empty(cap)
        cy = np.empty(cap)
        cz = np.empty(cap)
        cid = np.empty(cap, dtype=np.int64)
        dd = np.empty(cap)
        sd = np.empty(cap)
        si = np.empty(cap, dtype=np.int64)
        bk = np.empty(4 * cap + 1, dtype=np.int64)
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
                cx = np.empty(cap)
                cy = np.empty(cap)
                cz = np.empty(cap)
                cid = np.empty(cap, dtype=np.int64)
                dd = np.empty(cap)
                sd = np.empty(cap)
                si = np.empty(cap, dtype=np.int64)
                bk = np.empty(4 * cap + 1, dtype=np.int64)
            _select(-1, x, y, z, k, m, b, b, cx, cy, cz, cid, Lw, dd, sd, si, bk, ndim)
            for a in range(k):
                out_d[t, a] = np.sqrt(sd[a])
                out_i[t, a] = order[si[a]]


@njit(cache=True)
def node_hmax_kernel(h_tree, first_child, start, count, parent):
    """Maximum of ``h_tree`` (per particle, tree order) over every node, bottom-up."""
    m = first_child.shape[0]
    hmax = np.zeros(m)
    for node in range(m - 1, -1, -1):
        if first_child[node] < 0:
            v = 0.0
            for j in range(start[node], start[node] + count[node]):
                if h_tree[j] > v:
                    v = h_tree[j]
            if v > hmax[node]:
                hmax[node] = v
        p = parent[node]
        if p >= 0 and hmax[node] > hmax[p]:
            hmax[p] = hmax[node]
    return hmax


# ------------------------------------------------------------------------------------------------
# Range (ball) search: all j with r_ij < h_i (gather) or r_ij < max(h_i, h_j) (symmetric)
# ------------------------------------------------------------------------------------------------
# Largest group (targets sharing one filtered candidate list) and super-group (targets sharing one
# tree walk and one sort of the candidates by original index), in targets and in particles of the
# group node (the particle caps only bind for sparse target subsets: they let a group / super-group
# collect more targets there without its box, hence its candidate list, growing too much).
NW_GROUP_MAX = 16
NW_GROUP_PMAX = 64
NW_SUPER_MAX = 128
NW_SUPER_PMAX = 512
# Targets per work chunk of neighbours_within (fixed, so results never depend on the thread count).
NW_CHUNK_TARGETS = 1024
# Initial size of the per-chunk candidate buffers (grown on demand).
_NW_CAP0 = 1024


@njit(cache=True)
def node_target_count(tgt, particle_leaf, parent, m):
    """Number of targets (tree indices ``tgt``) in each of the ``m`` nodes, bottom-up."""
    tc = np.zeros(m, dtype=np.int64)
    for t in range(tgt.shape[0]):
        tc[particle_leaf[tgt[t]]] += 1
    for node in range(m - 1, 0, -1):
        tc[parent[node]] += tc[node]
    return tc


@njit(cache=True)
def group_bounds(tgt, particle_leaf, parent, count, tcount, gmax, gpmax, smax, spmax):
    """Groups and super-groups of targets (tree indices, sorted ascending).

    The group of a target is the largest ancestor-or-self of its leaf with at most ``gmax`` targets
    (``tcount``) and ``gpmax`` particles (``count``), its super-group the largest with at most
    ``smax >= gmax`` targets and ``spmax >= gpmax`` particles (for all particles as targets
    ``tcount`` is ``count`` itself).  Returns ``gstart`` (groups: targets
    ``tgt[gstart[g]:gstart[g+1]]``), ``sstart`` (super-groups: groups ``sstart[s]:sstart[s+1]``)
    and ``gnode`` (the node of every group).
    """
    nt = tgt.shape[0]
    gstart = np.empty(nt + 1, dtype=np.int64)
    sstart = np.empty(nt + 1, dtype=np.int64)
    gnode = np.empty(nt, dtype=np.int64)
    ng = 0
    ns = 0
    prev_g = -1
    prev_s = -1
    for t in range(nt):
        node = particle_leaf[tgt[t]]
        while True:
            p = parent[node]
            if p < 0 or tcount[p] > gmax or count[p] > gpmax:
                break
            node = p
        g = node
        if g == prev_g:
            continue
        while True:
            p = parent[node]
            if p < 0 or tcount[p] > smax or count[p] > spmax:
                break
            node = p
        if node != prev_s:
            sstart[ns] = ng
            ns += 1
            prev_s = node
        gstart[ng] = t
        gnode[ng] = g
        ng += 1
        prev_g = g
    gstart[ng] = nt
    sstart[ns] = ng
    return gstart[: ng + 1].copy(), sstart[: ns + 1].copy(), gnode[:ng].copy()


@njit(cache=True)
def chunk_bounds(sstart, gstart, chunk_targets):
    """Cut the super-groups into work chunks of about ``chunk_targets`` targets.

    Returns ``cstart``: chunk c holds super-groups ``cstart[c]:cstart[c+1]``.
    """
    ns = sstart.shape[0] - 1
    cst = np.empty(ns + 1, dtype=np.int64)
    nc = 0
    t_open = 0
    for s in range(ns):
        t0 = gstart[sstart[s]]
        if s == 0 or t0 - t_open >= chunk_targets:
            cst[nc] = s
            nc += 1
            t_open = t0
    cst[nc] = ns
    return cst[: nc + 1].copy()


@njit(cache=True)
def _targets_box_h(tgt, t0, t1, pos, h_tree):
    """Bounding box (centre, half extent) of targets tgt[t0:t1] and their largest ``h_tree``."""
    lo0 = np.inf
    lo1 = np.inf
    lo2 = np.inf
    hi0 = -np.inf
    hi1 = -np.inf
    hi2 = -np.inf
    hm = -np.inf
    for t in range(t0, t1):
        p = tgt[t]
        lo0 = min(lo0, pos[p, 0])
        hi0 = max(hi0, pos[p, 0])
        lo1 = min(lo1, pos[p, 1])
        hi1 = max(hi1, pos[p, 1])
        lo2 = min(lo2, pos[p, 2])
        hi2 = max(hi2, pos[p, 2])
        hm = max(hm, h_tree[p])
    return (
        0.5 * (lo0 + hi0),
        0.5 * (lo1 + hi1),
        0.5 * (lo2 + hi2),
        0.5 * (hi0 - lo0),
        0.5 * (hi1 - lo1),
        0.5 * (hi2 - lo2),
        hm,
    )


@njit(cache=True)
def _nw_gather(
    c0,
    c1,
    c2,
    e0,
    e1,
    e2,
    hs2,
    symmetric,
    h2_tree,
    hmax,
    pos,
    bc,
    be,
    first_child,
    nxt,
    start,
    count,
    order,
    Lw,
    abs2,
    sx,
    sy,
    sz,
    sh,
    sid,
):
    """Candidates of a super-group of box (c, e) whose targets have squared radii <= hs2.

    Opens every node whose bounding box is within ``sqrt(hs2)`` (gather) or
    ``max(sqrt(hs2), hmax[node])`` (symmetric) of the box; keeps the particles j of opened leaves
    within ``sqrt(hs2)`` / ``sqrt(max(hs2, h2_j))`` of the box (all with the conservative slack), in
    tree order, as SoA (x, y, z, h2, original index).  ``h2_tree`` are the squared pair thresholds
    of :func:`support_sq`.  Returns the number kept; a value > len(sx) means the buffers are too
    small (nothing valid).
    """
    cap = sx.shape[0]
    rel = 1.0 + PRUNE_REL
    ths = hs2 * rel + abs2
    L0 = Lw[0]
    L1 = Lw[1]
    L2 = Lw[2]
    m = 0
    node = 0
    while node != -1:
        g0 = _mi_abs(c0 - bc[node, 0], L0) - e0 - be[node, 0]
        g1 = _mi_abs(c1 - bc[node, 1], L1) - e1 - be[node, 1]
        g2 = _mi_abs(c2 - bc[node, 2], L2) - e2 - be[node, 2]
        g0 = g0 if g0 > 0.0 else 0.0
        g1 = g1 if g1 > 0.0 else 0.0
        g2 = g2 if g2 > 0.0 else 0.0
        thr = ths
        if symmetric:
            hm = hmax[node]
            hm2 = hm * hm
            if hm2 > hs2:
                thr = hm2 * rel + abs2
        if g0 * g0 + g1 * g1 + g2 * g2 > thr:
            node = nxt[node]
            continue
        c = first_child[node]
        if c >= 0:
            node = c
            continue
        s0 = start[node]
        nc = count[node]
        if m + nc > cap:
            m += nc
            node = nxt[node]
            continue
        for j in range(s0, s0 + nc):
            x = pos[j, 0]
            y = pos[j, 1]
            z = pos[j, 2]
            h2j = h2_tree[j]
            q0 = _mi_abs(x - c0, L0) - e0
            q1 = _mi_abs(y - c1, L1) - e1
            q2 = _mi_abs(z - c2, L2) - e2
            q0 = q0 if q0 > 0.0 else 0.0
            q1 = q1 if q1 > 0.0 else 0.0
            q2 = q2 if q2 > 0.0 else 0.0
            t = ths
            if symmetric and h2j > hs2:
                t = h2j * rel + abs2
            sx[m] = x
            sy[m] = y
            sz[m] = z
            sh[m] = h2j
            sid[m] = order[j]
            m += q0 * q0 + q1 * q1 + q2 * q2 <= t
        node = nxt[node]
    return m


@njit(cache=True)
def _support_sq_slow(hi):
    """:func:`support_sq` of one value by stepping with ``nextafter`` (any input)."""
    if hi <= 0.0:
        return 0.0
    if not hi < np.inf:
        return hi  # inf or NaN
    y = hi * hi
    while np.sqrt(y) < hi:
        y = np.nextafter(y, np.inf)
    while y > 0.0:
        yp = np.nextafter(y, -np.inf)
        if np.sqrt(yp) < hi:
            break
        y = yp
    return y


@njit(cache=True)
def support_sq(h):
    """Squared pair thresholds: ``y_i`` = the smallest float64 with ``sqrt(y_i) >= h_i``.

    Since the correctly rounded ``sqrt`` is monotone, ``d2 < y_i`` holds exactly when
    ``sqrt(d2) < h_i``: comparing squared distances with ``y`` decides ``r_ij < h_i`` for the
    distance ``r_ij = sqrt(sum dx^2)`` as :func:`eunha.tree.knn` reports it (so the k-th nearest
    particle, at ``r = h``, is never inside its own radius), without a square root per pair.

    For normal h, ``sqrt(fl(h^2)) == h`` and the floats whose square root rounds to h span less
    than two float spacings below ``fl(h^2)``, so y is ``fl(h^2)`` or one of the two floats below it
    (chosen branch-free, previous floats from the bit pattern, which is monotone for positive
    floats); anything else (tiny / huge / non-positive / non-finite h, or a failed check) goes
    through :func:`_support_sq_slow`.  ``h <= 0`` gives 0 (only the particle itself), ``h = inf``
    gives inf, NaN gives NaN.
    """
    n = h.shape[0]
    y0 = np.empty(n)
    for i in range(n):
        y0[i] = h[i] * h[i]
    y1 = np.empty(n)
    y2 = np.empty(n)
    b0 = y0.view(np.int64)
    b1 = y1.view(np.int64)
    b2 = y2.view(np.int64)
    for i in range(n):
        b1[i] = b0[i] - 1
        b2[i] = b0[i] - 2
    out = np.empty(n)
    good = np.empty(n, dtype=np.bool_)
    nbad = 0
    for i in range(n):
        hi = h[i]
        s1 = np.sqrt(y1[i]) < hi
        s2 = np.sqrt(y2[i]) < hi
        out[i] = y0[i] if s1 else (y1[i] if s2 else y2[i])
        ok = (hi > 1e-150) & (hi < 1e150) & (np.sqrt(y0[i]) >= hi) & (s1 | s2)
        good[i] = ok
        nbad += not ok
    if nbad:
        for i in range(n):
            if not good[i]:
                out[i] = _support_sq_slow(h[i])
    return out




@njit(cache=True)
def _sort_by_id(m, sx, sy, sz, sh, sid, tx, ty, tz, th, tid, ka, kb, cnt):
    """Sort the SoA candidates (sx, .., sid)[:m] by ascending original index into (tx, .., tid).

    Returns False (and leaves everything untouched) if the indices are already ascending, True
    otherwise.  Indices are distinct; the keys ``(id - min) << sb | slot`` (``sb`` = bits of the
    slot) are sorted by insertion (m <= 32) or by an LSD radix sort on 8-bit digits of ``id - min``;
    ``argsort`` only if a key would not fit 62 bits (N > 2^31).
    Scratch: ka, kb (int64, >= m), cnt (int64, >= 257).
    """
    if m <= 1:
        return False
    lo = sid[0]
    hi = sid[0]
    ndesc = 0
    for a in range(1, m):
        v = sid[a]
        ndesc += v < sid[a - 1]
        lo = min(lo, v)
        hi = max(hi, v)
    if ndesc == 0:
        return False
    sb = bit_length(m - 1)
    nbits = bit_length(hi - lo)
    src = ka
    dst = kb
    if sb + nbits > 62:
        perm = np.argsort(sid[:m])
        for a in range(m):
            src[a] = perm[a]
        sb = 62
    else:
        for a in range(m):
            src[a] = ((sid[a] - lo) << sb) | a
        if m <= 32:
            for a in range(1, m):
                v = src[a]
                b = a
                while b > 0 and src[b - 1] > v:
                    src[b] = src[b - 1]
                    b -= 1
                src[b] = v
        else:
            for shift in range(sb, sb + nbits, 8):
                for b in range(257):
                    cnt[b] = 0
                for a in range(m):
                    cnt[((src[a] >> shift) & 255) + 1] += 1
                for b in range(256):
                    cnt[b + 1] += cnt[b]
                for a in range(m):
                    v = src[a]
                    q = (v >> shift) & 255
                    dst[cnt[q]] = v
                    cnt[q] += 1
                src, dst = dst, src
    mask = (np.int64(1) << sb) - 1
    for a in range(m):
        j = src[a] & mask
        tx[a] = sx[j]
        ty[a] = sy[j]
        tz[a] = sz[j]
        th[a] = sh[j]
        tid[a] = sid[j]
    return True


@njit(cache=True)
def _nw_chunk(
    ch,
    cstart,
    sstart,
    gstart,
    tgt,
    symmetric,
    want_sorted,
    row_est,
    h2_tree,
    hmax,
    pos,
    bc,
    be,
    first_child,
    nxt,
    start,
    count,
    order,
    Lw,
    abs2,
    buf,
    base,
    cap,
    tbeg,
    tcnt,
):
    """Neighbour lists of the targets of chunk ``ch``, written consecutively to ``buf[base:]``.

    For each super-group: one walk collects the candidates (:func:`_nw_gather`), which are sorted by
    original index if ``want_sorted`` (:func:`_sort_by_id`); each group filters them against its own
    box (``max(h_group, h_j)``); each target applies the exact pair test to its group's list.  All
    filters preserve order, so every list comes out in the order of the super-group's candidates.
    ``tbeg[t]``, ``tcnt[t]``: start in ``buf`` and length of target t's list.  Returns the number of
    entries written (<= ``cap``), or, if the slice was too small, a value > ``cap`` that is enough for
    a repeat (the lists are then invalid and the caller repeats the chunk with that slice).
    The per-target and per-group filters are written out here rather than as helper functions:
    a call with array arguments in the target loop costs atomic reference-count updates.
    """
    mcap = _NW_CAP0
    sx = np.empty(mcap)
    sy = np.empty(mcap)
    sz = np.empty(mcap)
    sh = np.empty(mcap)
    sid = np.empty(mcap, dtype=np.int64)
    tx = np.empty(mcap)
    ty = np.empty(mcap)
    tz = np.empty(mcap)
    th = np.empty(mcap)
    tid = np.empty(mcap, dtype=np.int64)
    gx = np.empty(mcap)
    gy = np.empty(mcap)
    gz = np.empty(mcap)
    gh = np.empty(mcap)
    gid = np.empty(mcap, dtype=np.int64)
    tmp = np.empty(mcap)
    ka = np.empty(mcap, dtype=np.int64)
    kb = np.empty(mcap, dtype=np.int64)
    cnt = np.empty(257, dtype=np.int64)
    rel = 1.0 + PRUNE_REL
    # scalars hoisted out of the loops: numba cannot tell LLVM that Lw does not alias the scratch
    # arrays written in them, and a reload per iteration blocks vectorisation
    L0 = Lw[0]
    L1 = Lw[1]
    L2 = Lw[2]
    w = base
    wend = base + cap
    overflow = False
    mgmax = 0
    for sp in range(cstart[ch], cstart[ch + 1]):
        ga = sstart[sp]
        gb = sstart[sp + 1]
        c0, c1, c2, e0, e1, e2, hs2 = _targets_box_h(tgt, gstart[ga], gstart[gb], pos, h2_tree)
        while True:
            m = _nw_gather(
                c0,
                c1,
                c2,
                e0,
                e1,
                e2,
                hs2,
                symmetric,
                h2_tree,
                hmax,
                pos,
                bc,
                be,
                first_child,
                nxt,
                start,
                count,
                order,
                Lw,
                abs2,
                sx,
                sy,
                sz,
                sh,
                sid,
            )
            if m <= mcap:
                break
            mcap = 2 * m
            sx = np.empty(mcap)
            sy = np.empty(mcap)
            sz = np.empty(mcap)
            sh = np.empty(mcap)
            sid = np.empty(mcap, dtype=np.int64)
            tx = np.empty(mcap)
            ty = np.empty(mcap)
            tz = np.empty(mcap)
            th = np.empty(mcap)
            tid = np.empty(mcap, dtype=np.int64)
            gx = np.empty(mcap)
            gy = np.empty(mcap)
            gz = np.empty(mcap)
            gh = np.empty(mcap)
            gid = np.empty(mcap, dtype=np.int64)
            tmp = np.empty(mcap)
            ka = np.empty(mcap, dtype=np.int64)
            kb = np.empty(mcap, dtype=np.int64)
        # sort the candidates once (~10 m operations), or, for a few targets with short lists, each
        # list after the fact (insertion sort, ~r^2/4 each for r entries, r ~ row_est)
        nts = gstart[gb] - gstart[ga]
        rowsort = want_sorted and nts * row_est * row_est < 40 * m + 2048
        if (
            want_sorted
            and not rowsort
            and _sort_by_id(m, sx, sy, sz, sh, sid, tx, ty, tz, th, tid, ka, kb, cnt)
        ):
            sx, tx = tx, sx
            sy, ty = ty, sy
            sz, tz = tz, sz
            sh, th = th, sh
            sid, tid = tid, sid
        for gi in range(ga, gb):
            ta = gstart[gi]
            tb = gstart[gi + 1]
            if tb - ta == 1:
                # a lone target (sparse target sets): its exact test on the super set directly
                p = tgt[ta]
                x0 = pos[p, 0]
                x1 = pos[p, 1]
                x2 = pos[p, 2]
                hp2 = h2_tree[p]
                op = order[p]
                for j in range(m):
                    e0 = _mi_abs(sx[j] - x0, L0)
                    e1 = _mi_abs(sy[j] - x1, L1)
                    e2 = _mi_abs(sz[j] - x2, L2)
                    r2 = hp2
                    if symmetric:
                        h2j = sh[j]
                        r2 = h2j if h2j > hp2 else hp2
                    tmp[j] = (e0 * e0 + e1 * e1 + e2 * e2) - r2
                mgmax = max(mgmax, m)
                nf = 0
                if w + m <= wend:
                    o = buf[w:]
                    for j in range(m):
                        q = sid[j]
                        o[nf] = q
                        nf += (tmp[j] < 0.0) | (q == op)
                else:
                    overflow = True
                    for j in range(m):
                        nf += (tmp[j] < 0.0) | (sid[j] == op)
                if rowsort and not overflow:
                    for a in range(w + 1, w + nf):
                        v = buf[a]
                        b = a
                        while b > w and buf[b - 1] > v:
                            buf[b] = buf[b - 1]
                            b -= 1
                        buf[b] = v
                tbeg[ta] = w
                tcnt[ta] = nf
                w += nf
                continue
            # the group's candidates: those within hg / max(hg, h_j) of its box (order kept)
            d0, d1, d2, f0, f1, f2, hg2 = _targets_box_h(tgt, ta, tb, pos, h2_tree)
            thg = hg2 * rel + abs2
            for j in range(m):
                q0 = _mi_abs(sx[j] - d0, L0) - f0
                q1 = _mi_abs(sy[j] - d1, L1) - f1
                q2 = _mi_abs(sz[j] - d2, L2) - f2
                q0 = q0 if q0 > 0.0 else 0.0
                q1 = q1 if q1 > 0.0 else 0.0
                q2 = q2 if q2 > 0.0 else 0.0
                h2j = sh[j]
                thr = thg
                if symmetric and h2j > hg2:
                    thr = h2j * rel + abs2
                tmp[j] = q0 * q0 + q1 * q1 + q2 * q2 - thr
            mg = 0
            for j in range(m):
                gx[mg] = sx[j]
                gy[mg] = sy[j]
                gz[mg] = sz[j]
                gh[mg] = sh[j]
                gid[mg] = sid[j]
                mg += tmp[j] <= 0.0
            mgmax = max(mgmax, mg)
            # every target: the exact pair test d^2 < y (y = y_p or max(y_p, y_j), support_sq),
            # i.e. d^2 - y < 0, i.e. sqrt(d^2) < h_p or max(h_p, h_j); the target itself is kept
            for t in range(ta, tb):
                p = tgt[t]
                x0 = pos[p, 0]
                x1 = pos[p, 1]
                x2 = pos[p, 2]
                hp2 = h2_tree[p]
                op = order[p]
                if symmetric:
                    for j in range(mg):
                        e0 = _mi_abs(gx[j] - x0, L0)
                        e1 = _mi_abs(gy[j] - x1, L1)
                        e2 = _mi_abs(gz[j] - x2, L2)
                        h2j = gh[j]
                        r2 = h2j if h2j > hp2 else hp2
                        tmp[j] = (e0 * e0 + e1 * e1 + e2 * e2) - r2
                else:
                    for j in range(mg):
                        e0 = _mi_abs(gx[j] - x0, L0)
                        e1 = _mi_abs(gy[j] - x1, L1)
                        e2 = _mi_abs(gz[j] - x2, L2)
                        tmp[j] = (e0 * e0 + e1 * e1 + e2 * e2) - hp2
                nf = 0
                if w + mg <= wend:
                    # branch-free compaction into a view (measured ~2x faster than indexing
                    # buf[w + nf] directly)
                    o = buf[w:]
                    for j in range(mg):
                        q = gid[j]
                        o[nf] = q
                        nf += (tmp[j] < 0.0) | (q == op)
                else:  # out of space: count only, the chunk will be repeated
                    overflow = True
                    for j in range(mg):
                        nf += (tmp[j] < 0.0) | (gid[j] == op)
                if rowsort and not overflow:
                    for a in range(w + 1, w + nf):
                        v = buf[a]
                        b = a
                        while b > w and buf[b - 1] > v:
                            buf[b] = buf[b - 1]
                            b -= 1
                        buf[b] = v
                tbeg[t] = w
                tcnt[t] = nf
                w += nf
    if overflow:
        # enough for a repeat: every target is written with at least mgmax free slots
        return max(cap + 1, w - base + mgmax)
    return w - base


@njit(cache=True, parallel=True)
def nw_chunks_parallel(
    chunks,
    cstart,
    sstart,
    gstart,
    tgt,
    symmetric,
    want_sorted,
    row_est,
    h2_tree,
    hmax,
    pos,
    bc,
    be,
    first_child,
    nxt,
    start,
    count,
    order,
    Lw,
    abs2,
    buf,
    cbase,
    ccap,
    tbeg,
    tcnt,
    cneed,
):
    """Run :func:`_nw_chunk` for the chunks ``chunks`` in parallel; ``cneed[ch]`` = entries needed."""
    for q in prange(chunks.shape[0]):
        ch = chunks[q]
        cneed[ch] = _nw_chunk(
            ch,
            cstart,
            sstart,
            gstart,
            tgt,
            symmetric,
            want_sorted,
            row_est,
            h2_tree,
            hmax,
            pos,
            bc,
            be,
            first_child,
            nxt,
            start,
            count,
            order,
            Lw,
            abs2,
            buf,
            cbase[ch],
            ccap[ch],
            tbeg,
            tcnt,
        )


@njit(cache=True)
def nw_chunks_serial(
    chunks,
    cstart,
    sstart,
    gstart,
    tgt,
    symmetric,
    want_sorted,
    row_est,
    h2_tree,
    hmax,
    pos,
    bc,
    be,
    first_child,
    nxt,
    start,
    count,
    order,
    Lw,
    abs2,
    buf,
    cbase,
    ccap,
    tbeg,
    tcnt,
    cneed,
):
    """Serial twin of :func:`nw_chunks_parallel` (no thread start-up cost for small calls)."""
    for q in range(chunks.shape[0]):
        ch = chunks[q]
        cneed[ch] = _nw_chunk(
            ch,
            cstart,
            sstart,
            gstart,
            tgt,
            symmetric,
            want_sorted,
            row_est,
            h2_tree,
            hmax,
            pos,
            bc,
            be,
            first_child,
            nxt,
            start,
            count,
            order,
            Lw,
            abs2,
            buf,
            cbase[ch],
            ccap[ch],
            tbeg,
            tcnt,
        )


@njit(cache=True)
def _csr_offsets(rows, tcnt):
    nt = rows.shape[0]
    cnt = np.empty(nt, dtype=np.int64)
    for t in range(nt):
        cnt[rows[t]] = tcnt[t]
    offsets = np.empty(nt + 1, dtype=np.int64)
    offsets[0] = 0
    for r in range(nt):
        offsets[r + 1] = offsets[r] + cnt[r]
    return offsets


@njit(cache=True, parallel=True)
def csr_assemble_parallel(rows, tbeg, tcnt, buf, buf2):
    """CSR (offsets, indices) with row ``rows[t]`` = ``B[tbeg[t]:tbeg[t]+tcnt[t]]``, where B is the
    concatenation of ``buf`` and ``buf2`` (the latter holds the chunks that were repeated)."""
    offsets = _csr_offsets(rows, tcnt)
    indices = np.empty(offsets[-1], dtype=np.int64)
    n1 = buf.shape[0]
    for t in prange(rows.shape[0]):
        d = offsets[rows[t]]
        s = tbeg[t]
        if s < n1:
            for a in range(tcnt[t]):
                indices[d + a] = buf[s + a]
        else:
            for a in range(tcnt[t]):
                indices[d + a] = buf2[s - n1 + a]
    return offsets, indices


@njit(cache=True)
def csr_assemble_serial(rows, tbeg, tcnt, buf, buf2):
    """Serial twin of :func:`csr_assemble_parallel`."""
    offsets = _csr_offsets(rows, tcnt)
    indices = np.empty(offsets[-1], dtype=np.int64)
    n1 = buf.shape[0]
    for t in range(rows.shape[0]):
        d = offsets[rows[t]]
        s = tbeg[t]
        if s < n1:
            for a in range(tcnt[t]):
                indices[d + a] = buf[s + a]
        else:
            for a in range(tcnt[t]):
                indices[d + a] = buf2[s - n1 + a]
    return offsets, indices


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
