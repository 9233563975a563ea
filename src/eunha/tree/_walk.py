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

Public helper
-------------
:func:`min_image` (scalar, jitted) may be imported by other kernels.
"""

# ruff: noqa: FURB136, PLR1730  (explicit selects keep the numba hot loops branch-free)
from __future__ import annotations

import numpy as np
from numba import njit, prange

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
    mx = 0.0
    for j in range(n):
        d0 = _mi_abs(pos[a0 + j, 0] - x, Lw[0])
        d1 = _mi_abs(pos[a0 + j, 1] - y, Lw[1])
        d2 = _mi_abs(pos[a0 + j, 2] - z, Lw[2])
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
    cap = cx.shape[0]
    m = 0
    node = 0
    while node != -1:
        g0 = _mi_abs(gc0 - bc[node, 0], Lw[0]) - ge0 - be[node, 0]
        g1 = _mi_abs(gc1 - bc[node, 1], Lw[1]) - ge1 - be[node, 1]
        g2 = _mi_abs(gc2 - bc[node, 2], Lw[2]) - ge2 - be[node, 2]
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
    for j in range(m):
        d0 = _mi_abs(cx[j] - x, Lw[0])
        d1 = _mi_abs(cy[j] - y, Lw[1])
        d2 = _mi_abs(cz[j] - z, Lw[2])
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
        ns += np.int64(dd[j] <= top)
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
    for j in range(m):
        g0 = _mi_abs(sx[j] - gc0, Lw[0]) - ge0
        g1 = _mi_abs(sy[j] - gc1, Lw[1]) - ge1
        g2 = _mi_abs(sz[j] - gc2, Lw[2]) - ge2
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
        n += np.int64(tmp[j] <= thr)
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
    nsup = sstart.shape[0] - 1
    nchunk = (nsup + _GROUP_CHUNK - 1) // _GROUP_CHUNK
    for ch in prange(nchunk):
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


@njit(cache=True)
def _ball_walk(
    p,
    hp,
    symmetric,
    h_tree,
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
    out,
    o0,
):
    """Visit all j with r_pj < h_p (gather) or r_pj < max(h_p, h_j) (symmetric).

    Writes original indices into ``out[o0:]`` when ``o0 >= 0``; returns the number found.  The target
    itself is always included.  Nodes are opened if their box is closer than h_p (gather) or than
    max(h_p, hmax[node]) (symmetric), with the conservative slack PRUNE_REL / abs2.
    """
    x0 = pos[p, 0]
    x1 = pos[p, 1]
    x2 = pos[p, 2]
    hp2 = hp * hp
    thr_p = hp2 * (1.0 + PRUNE_REL) + abs2
    nfound = 0
    node = 0
    while node != -1:
        thr = thr_p
        if symmetric:
            hm = hmax[node]
            if hm > hp:
                thr = hm * hm * (1.0 + PRUNE_REL) + abs2
        if _box_gap2(node, x0, x1, x2, bc, be, Lw) > thr:
            node = nxt[node]
            continue
        c = first_child[node]
        if c >= 0:
            node = c
            continue
        s0 = start[node]
        s1 = s0 + count[node]
        for j in range(s0, s1):
            d0 = _mi_abs(pos[j, 0] - x0, Lw[0])
            d1 = _mi_abs(pos[j, 1] - x1, Lw[1])
            d2 = _mi_abs(pos[j, 2] - x2, Lw[2])
            d = d0 * d0 + d1 * d1 + d2 * d2
            r2 = hp2
            if symmetric:
                hj = h_tree[j]
                if hj > hp:
                    r2 = hj * hj
            if d < r2 or j == p:
                if o0 >= 0:
                    out[o0 + nfound] = order[j]
                nfound += 1
        node = nxt[node]
    return nfound


@njit(cache=True, parallel=True)
def ball_count_kernel(
    tgt,
    symmetric,
    h_tree,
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
    out_row,
    counts,
):
    """First pass of neighbours_within: number of neighbours of each target."""
    nt = tgt.shape[0]
    dummy = np.empty(1, dtype=np.int64)
    for t in prange(nt):
        p = tgt[t]
        counts[out_row[t]] = _ball_walk(
            p,
            h_tree[p],
            symmetric,
            h_tree,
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
            dummy,
            -1,
        )


@njit(cache=True, parallel=True)
def ball_fill_kernel(
    tgt,
    symmetric,
    h_tree,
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
    out_row,
    offsets,
    indices,
):
    """Second pass of neighbours_within: fill the CSR rows and sort each ascending."""
    nt = tgt.shape[0]
    for t in prange(nt):
        p = tgt[t]
        o0 = offsets[out_row[t]]
        nf = _ball_walk(
            p,
            h_tree[p],
            symmetric,
            h_tree,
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
            indices,
            o0,
        )
        indices[o0 : o0 + nf].sort()
