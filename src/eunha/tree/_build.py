"""Numba kernels that build the oct-sibling tree (binary/quad/oct tree for 1D/2D/3D).

The build works on Morton keys (bit interleaving of integer coordinates over the ``ndim`` used axes):

1. :func:`morton_keys` maps every particle into the root cube, quantises each used coordinate to
   ``MAX_LEVEL[ndim]`` bits and interleaves the bits (axis 0 is the most significant bit of every
   ``ndim``-bit digit).  The keys are sorted outside this module (``numpy.argsort``, O(N log N);
   in 1D the positions themselves are sorted, which is the same order up to ties of the key).
2. :func:`build_nodes` cuts the sorted key array into nodes with an explicit stack (no recursion).
   A node is a contiguous range of the sorted particles that shares the first ``level`` digits of
   the key, i.e. lies in one cubic cell of side ``2 * root_half / 2**level``.  A node with more than
   ``leaf_size`` particles is split by the next digit into at most ``2**ndim`` daughters, found by
   binary search in the sorted keys.  Each daughter is then *compressed*: its level is the deepest one
   whose cell still holds all of its particles (so every internal node other than the root has at
   least two daughters, and the number of nodes is at most ``2 N``).  At ``MAX_LEVEL`` (identical or
   nearly identical positions) a node is a leaf whatever its count.
3. Nodes are numbered in depth-first pre-order: the first daughter of node ``i`` is ``i + 1`` and the
   node visited when ``i`` is not opened (``node_next``) is ``i + size_of_subtree(i)``, which is the
   next sibling, or the parent's ``next`` for a last daughter, or -1 at the end of the tree.
4. Tight axis-aligned bounding boxes of the particles (``node_bmin``, ``node_bmax``) are accumulated
   bottom-up (children have larger indices than their parents).

Total cost O(N log N) (the sort) plus O(N * depth) for the build.
"""

from __future__ import annotations

import logging

import numba
import numpy as np
from numba import njit

logger = logging.getLogger("eunha.tree")

# Bits per used axis of the Morton key (= maximum tree depth); ndim * bits <= 63 so keys fit int64.
MAX_LEVEL = (0, 60, 31, 21)


@njit(cache=True)
def _spread3(x):
    """Spread the lowest 21 bits of ``x`` so that bit b moves to bit 3b."""
    x = x & 0x1FFFFF
    x = (x | (x << 32)) & 0x1F00000000FFFF
    x = (x | (x << 16)) & 0x1F0000FF0000FF
    x = (x | (x << 8)) & 0x100F00F00F00F00F
    x = (x | (x << 4)) & 0x10C30C30C30C30C3
    x = (x | (x << 2)) & 0x1249249249249249
    return x


@njit(cache=True)
def _spread2(x):
    """Spread the lowest 31 bits of ``x`` so that bit b moves to bit 2b."""
    x = x & 0xFFFFFFFF
    x = (x | (x << 16)) & 0x0000FFFF0000FFFF
    x = (x | (x << 8)) & 0x00FF00FF00FF00FF
    x = (x | (x << 4)) & 0x0F0F0F0F0F0F0F0F
    x = (x | (x << 2)) & 0x3333333333333333
    x = (x | (x << 1)) & 0x5555555555555555
    return x


@njit(cache=True, inline="always")
def _quantise(x, o, scale, nmax):
    """Integer coordinate ``floor((x - o) * scale)`` clipped to ``[0, nmax - 1]``."""
    v = (x - o) * scale
    iv = np.int64(0)
    if v >= float(nmax):
        iv = nmax - 1
    elif v > 0.0:
        iv = np.int64(v)
        if iv >= nmax:
            iv = nmax - 1
    return iv


@njit(cache=True)
def morton_keys(pos, ndim, origin, root_half, max_level):
    """Morton keys of particles inside the root cube.

    Parameters
    ----------
    pos : (N, 3) float64
        Positions (already wrapped into the box for periodic runs).
    ndim : int
        Number of used axes (1, 2, 3).
    origin : (3,) float64
        Lower corner of the root cube.
    root_half : float
        Half side of the root cube.
    max_level : int
        Bits per axis; integer coordinates are ``floor((x - origin) / (2 root_half) * 2**max_level)``
        clipped to ``[0, 2**max_level - 1]`` (:func:`_quantise`).

    Returns
    -------
    keys : (N,) int64
        Bit-interleaved integer coordinates (axis 0 most significant in every digit).
    """
    n = pos.shape[0]
    keys = np.empty(n, dtype=np.int64)
    nmax = np.int64(1) << max_level
    scale = float(nmax) / (2.0 * root_half)
    o0 = origin[0]
    o1 = origin[1]
    o2 = origin[2]
    if ndim == 3:
        for i in range(n):
            keys[i] = (
                (_spread3(_quantise(pos[i, 0], o0, scale, nmax)) << 2)
                | (_spread3(_quantise(pos[i, 1], o1, scale, nmax)) << 1)
                | _spread3(_quantise(pos[i, 2], o2, scale, nmax))
            )
    elif ndim == 2:
        for i in range(n):
            keys[i] = (_spread2(_quantise(pos[i, 0], o0, scale, nmax)) << 1) | _spread2(
                _quantise(pos[i, 1], o1, scale, nmax)
            )
    else:
        for i in range(n):
            keys[i] = _quantise(pos[i, 0], o0, scale, nmax)
    return keys


@njit(cache=True, inline="always")
def bit_length(x):
    """Number of bits of a non-negative int64 (0 for 0)."""
    b = 0
    if x >> 32:
        x >>= 32
        b += 32
    if x >> 16:
        x >>= 16
        b += 16
    if x >> 8:
        x >>= 8
        b += 8
    if x >> 4:
        x >>= 4
        b += 4
    if x >> 2:
        x >>= 2
        b += 2
    if x >> 1:
        x >>= 1
        b += 1
    return b + x


@njit(cache=True)
def _common_level(ka, kb, ndim, max_level):
    """Number of leading ``ndim``-bit digits shared by keys ``ka`` and ``kb`` (capped at max_level)."""
    x = ka ^ kb
    if x == 0:
        return max_level
    b = bit_length(x) - 1  # position of the highest set bit
    total = ndim * max_level
    lev = (total - 1 - b) // ndim
    lev = min(lev, max_level)
    return lev


@njit(cache=True)
def _lower_bound(keys, lo, hi, v):
    """First index in [lo, hi) with keys[index] >= v (keys sorted ascending)."""
    while lo < hi:
        mid = (lo + hi) >> 1
        if keys[mid] < v:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True)
def gather_sorted(keys, pos, order):
    """``keys[order]`` and ``pos[order]`` in one pass (contiguous copies)."""
    n = order.shape[0]
    ks = np.empty(n, dtype=np.int64)
    ps = np.empty((n, 3))
    for i in range(n):
        j = order[i]
        ks[i] = keys[j]
        ps[i, 0] = pos[j, 0]
        ps[i, 1] = pos[j, 1]
        ps[i, 2] = pos[j, 2]
    return ks, ps


@njit(cache=True)
def refit_bounds(pos_s, first_child, start, count, parent):
    """Tight bounding boxes (bmin, bmax) of every node for positions ``pos_s`` in tree order, bottom-up (the last
    step of :func:`build_nodes`, and of a refit for particles that have moved since the tree was built)."""
    m = first_child.shape[0]
    bmin = np.full((m, 3), np.inf)
    bmax = np.full((m, 3), -np.inf)
    for node in range(m - 1, -1, -1):
        if first_child[node] < 0:
            for j in range(start[node], start[node] + count[node]):
                for a in range(3):
                    x = pos_s[j, a]
                    bmin[node, a] = min(bmin[node, a], x)
                    bmax[node, a] = max(bmax[node, a], x)
        p = parent[node]
        if p >= 0:
            for a in range(3):
                bmin[p, a] = min(bmin[p, a], bmin[node, a])
                bmax[p, a] = max(bmax[p, a], bmax[node, a])
    return bmin, bmax


@njit(cache=True)
def build_nodes(keys, pos, ndim, origin, root_half, max_level, leaf_size):
    """Build the pre-ordered, compressed tree from sorted Morton keys.

    Parameters
    ----------
    keys : (N,) int64, sorted ascending
    pos : (N, 3) float64, positions in the same (sorted) order (the integer coordinates of a node's
        corner are recomputed from its first particle exactly as in :func:`morton_keys`)
    ndim, origin, root_half, max_level : as in :func:`morton_keys`
    leaf_size : int
        Nodes with at most this many particles are leaves.

    Returns
    -------
    center (M,3), half (M,), first_child (M,), next (M,), start (M,), count (M,), parent (M,),
    level (M,), bmin (M,3), bmax (M,3), particle_leaf (N,)
    """
    n = keys.shape[0]
    # at most 2 n nodes (every internal node but the root has >= 2 daughters); np.empty does not
    # touch the memory, and every field of every node is written below
    cap = 2 * n + 1
    center = np.empty((cap, 3))
    half = np.empty(cap)
    first_child = np.empty(cap, dtype=np.int64)
    start = np.empty(cap, dtype=np.int64)
    count = np.empty(cap, dtype=np.int64)
    parent = np.empty(cap, dtype=np.int64)
    level = np.empty(cap, dtype=np.int64)
    particle_leaf = np.empty(n, dtype=np.int64)

    nchild = 1 << ndim
    total_bits = ndim * max_level
    stack_cap = 16 + max_level * nchild
    st_s = np.empty(stack_cap, dtype=np.int64)
    st_e = np.empty(stack_cap, dtype=np.int64)
    st_l = np.empty(stack_cap, dtype=np.int64)
    st_p = np.empty(stack_cap, dtype=np.int64)
    bounds = np.empty(nchild + 1, dtype=np.int64)
    unit = 2.0 * root_half / float(np.int64(1) << max_level)
    nmax = np.int64(1) << max_level
    qscale = float(nmax) / (2.0 * root_half)

    sp = 0
    st_s[0] = 0
    st_e[0] = n
    st_l[0] = 0
    st_p[0] = -1
    sp = 1
    m = 0
    while sp > 0:
        sp -= 1
        s = st_s[sp]
        e = st_e[sp]
        lev = st_l[sp]
        node = m
        m += 1
        start[node] = s
        count[node] = e - s
        parent[node] = st_p[sp]
        level[node] = lev
        sh = max_level - lev
        cell = np.int64(1) << sh
        for a in range(3):
            center[node, a] = 0.0
        for a in range(ndim):
            corner = (_quantise(pos[s, a], origin[a], qscale, nmax) >> sh) << sh
            center[node, a] = origin[a] + (float(corner) + 0.5 * float(cell)) * unit
        half[node] = root_half * (0.5**lev)
        first_child[node] = -1
        if e - s <= leaf_size or lev >= max_level:
            for j in range(s, e):
                particle_leaf[j] = node
            continue
        # split by digit lev + 1
        shift = total_bits - ndim * (lev + 1)
        prefix = (keys[s] >> (shift + ndim)) << (shift + ndim)
        bounds[0] = s
        lo = s
        for v in range(1, nchild):
            thr = prefix | (np.int64(v) << shift)
            lo = _lower_bound(keys, lo, e, thr)
            bounds[v] = lo
        bounds[nchild] = e
        first_child[node] = node + 1
        # push non-empty daughters in reverse so the first one is popped next (gets index node + 1)
        for v in range(nchild - 1, -1, -1):
            a0 = bounds[v]
            a1 = bounds[v + 1]
            if a1 > a0:
                cl = _common_level(keys[a0], keys[a1 - 1], ndim, max_level)
                cl = max(cl, lev + 1)  # always true for sorted keys; defensive
                st_s[sp] = a0
                st_e[sp] = a1
                st_l[sp] = cl
                st_p[sp] = node
                sp += 1

    # subtree sizes -> node_next (pre-order: children have larger indices than parents)
    size = np.ones(m, dtype=np.int64)
    for node in range(m - 1, 0, -1):
        size[parent[node]] += size[node]
    nxt = np.empty(m, dtype=np.int64)
    for node in range(m):
        j = node + size[node]
        nxt[node] = j if j < m else -1

    # tight bounding boxes, bottom-up
    bmin, bmax = refit_bounds(pos, first_child[:m], start[:m], count[:m], parent[:m])

    return (
        center[:m].copy(),
        half[:m].copy(),
        first_child[:m].copy(),
        nxt,
        start[:m].copy(),
        count[:m].copy(),
        parent[:m].copy(),
        level[:m].copy(),
        bmin,
        bmax,
        particle_leaf,
    )


@njit(cache=True, parallel=True)
def gather_rows(pos, order):
    """pos[order] (tree order) in one parallel pass."""
    out = np.empty((order.shape[0], 3))
    for k in numba.prange(order.shape[0]):
        j = order[k]
        out[k, 0] = pos[j, 0]
        out[k, 1] = pos[j, 1]
        out[k, 2] = pos[j, 2]
    return out


@njit(cache=True)
def wrap_positions(pos, box, ndim):
    """Copy of ``pos`` with the used axes wrapped into ``[0, box[a])`` (result never equals box[a])."""
    n = pos.shape[0]
    out = pos.copy()
    for i in range(n):
        for a in range(ndim):
            L = box[a]
            x = out[i, a]
            if x < 0.0 or x >= L:
                x = x - L * np.floor(x / L)
                if x >= L:  # round-off for tiny negative x
                    x = 0.0
                x = max(x, 0.0)
                out[i, a] = x
    return out


def _as_box(box, ndim: int) -> np.ndarray:
    """Periodic lengths (3,) from a scalar or a vector; unused axes 0."""
    b = np.zeros(3)
    arr = np.asarray(box, dtype=np.float64)
    if arr.ndim == 0:
        b[:ndim] = float(arr)
    else:
        arr = arr.reshape(-1)
        if arr.shape[0] < ndim:
            raise ValueError(f"box needs at least {ndim} components, got {arr.shape[0]}")
        b[:ndim] = arr[:ndim]
    return b


def build_tree_arrays(pos, ndim: int, box, periodic: bool, leaf_size: int) -> dict:
    """The fields of :class:`eunha.tree.Tree` for :func:`eunha.tree.build_tree` (see there), as a dict."""
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise ValueError(f"pos must have shape (N, 3), got {pos.shape}")
    if ndim not in (1, 2, 3):
        raise ValueError(f"ndim must be 1, 2 or 3, got {ndim}")
    if leaf_size < 1:
        raise ValueError("leaf_size must be >= 1")
    n = pos.shape[0]
    if n == 0:
        raise ValueError("cannot build a tree of zero particles")
    if not np.all(np.isfinite(pos)):
        raise ValueError("positions must be finite")
    max_level = MAX_LEVEL[ndim]
    origin = np.zeros(3)
    if periodic:
        if box is None:
            raise ValueError("periodic=True needs box")
        boxk = _as_box(box, ndim)
        if np.any(boxk[:ndim] <= 0.0):
            raise ValueError("periodic box lengths must be > 0")
        pos_w = wrap_positions(pos, boxk, ndim)
        root_half = 0.5 * float(np.max(boxk[:ndim]))
    else:
        boxk = np.zeros(3) if box is None else _as_box(box, ndim)
        pos_w = pos
        lo = pos[:, :ndim].min(axis=0)
        hi = pos[:, :ndim].max(axis=0)
        side = float(np.max(hi - lo))
        scale = float(np.max(np.abs(pos[:, :ndim])))
        if side <= 0.0:
            side = max(scale, 1.0)
        side *= 1.0 + 1e-9
        origin[:ndim] = lo
        root_half = 0.5 * side
    keys = morton_keys(pos_w, ndim, origin, root_half, max_level)
    if ndim == 1:
        # the key is a monotone function of x, so sorting by x itself is a valid Morton order
        # (and makes tree.pos[:, 0] exactly non-decreasing, which the 1D kNN relies on)
        order = np.argsort(pos_w[:, 0], kind="stable").astype(np.int64)
    else:
        order = np.argsort(keys, kind="stable").astype(np.int64)
    keys_s, pos_s = gather_sorted(keys, pos_w, order)
    (center, half, first_child, nxt, start, count, parent, level, bmin, bmax, pleaf) = build_nodes(
        keys_s, pos_s, ndim, origin, root_half, max_level, int(leaf_size)
    )
    logger.debug("built tree: %d particles, %d nodes, ndim=%d", n, center.shape[0], ndim)
    return dict(
        ndim=int(ndim),
        periodic=bool(periodic),
        box=boxk,
        order=order,
        pos=pos_s,
        node_center=center,
        node_half=half,
        node_first_child=first_child,
        node_next=nxt,
        node_start=start,
        node_count=count,
        node_parent=parent,
        leaf_size=int(leaf_size),
        node_level=level,
        node_bmin=bmin,
        node_bmax=bmax,
        particle_leaf=pleaf,
    )
