"""Oct-sibling tree (binary / quad / oct tree in 1D / 2D / 3D) and exact neighbour searches.

The tree is shared by gravity and SPH (paper Sect. 3.3: the N nearest neighbours are found by a
direct, non-iterative search on the oct-sibling tree, with no trial smoothing length and no
predict-correct iteration).  Everything here is a thin Python front end; the work is done in numba
kernels (:mod:`eunha.tree._build`, :mod:`eunha.tree._walk`).

Conventions
-----------
* Positions are (N, 3) float64; 1D / 2D runs leave the unused components zero and pass ``ndim``.
* Periodic boxes: ``box`` gives the periodic length of every used axis; positions are wrapped into
  ``[0, L)`` and distances are minimum-image per axis.
* Lengths are in whatever (comoving) units the positions are given in.
* ``knn`` counts the particle itself (distance 0) as the first neighbour, so the SPH smoothing length
  ``h_i = dist[i, k - 1]`` is the distance to the k-th nearest particle *counting i itself*, i.e. the
  radius of compact support of the kernel (GADGET convention: ``W(r, h) = 0`` for ``r >= h``).
"""

from __future__ import annotations

import logging
from typing import NamedTuple

import numba
import numpy as np

from ._build import MAX_LEVEL, build_nodes, gather_sorted, morton_keys, wrap_positions
from ._walk import (
    GROUP_MAX,
    NW_CHUNK_TARGETS,
    NW_GROUP_MAX,
    NW_GROUP_PMAX,
    NW_SUPER_MAX,
    NW_SUPER_PMAX,
    PRUNE_ABS,
    SUPER_MAX,
    chunk_bounds,
    csr_assemble_parallel,
    csr_assemble_serial,
    group_bounds,
    knn_groups_kernel,
    knn_groups_serial,
    knn_line_kernel,
    knn_points_kernel,
    line_is_sorted,
    min_image,
    node_hmax_kernel,
    node_target_count,
    nw_chunks_parallel,
    nw_chunks_serial,
    scatter_rows,
    support_sq,
)

__all__ = [
    "Tree",
    "build_tree",
    "knn",
    "knn_points",
    "min_image",
    "neighbours_within",
    "tree_node_hmax",
]

logger = logging.getLogger(__name__)


class Tree(NamedTuple):
    """Oct-sibling tree stored as plain arrays (so numba kernels can take the fields).

    Nodes are numbered in depth-first pre-order: node 0 is the root, the first daughter of an internal
    node ``i`` is ``i + 1`` (``node_first_child[i]``), and ``node_next[i]`` is the node to visit when
    ``i`` is not opened (next sibling, or the parent's ``next`` for the last daughter, -1 at the end).
    A full walk is therefore the stackless loop::

        node = 0
        while node != -1:
            if open(node):
                if node_first_child[node] >= 0: node = node_first_child[node]
                else: process particles node_start..node_start+node_count; node = node_next[node]
            else:
                node = node_next[node]

    In 1D the particles are sorted by x itself (a valid Morton order, since the key is monotone in x),
    so ``pos[:, 0]`` is non-decreasing.

    Daughters of a node are the non-empty ``2**ndim`` sub-cells of its cubic cell, each *compressed* to
    the smallest Morton cell still holding all of its particles (chains of single daughters are
    collapsed), so a daughter's ``node_half`` may be less than half its parent's.  Only the root may have
    a single daughter.  A leaf holds at most ``leaf_size`` particles, except at the maximum depth
    (``MAX_LEVEL[ndim]`` bits per axis: exact or near duplicates), where it holds them all.

    Fields
    ------
    ndim : int
        1, 2 or 3; a node has up to ``2**ndim`` daughters.
    periodic : bool
    box : (3,) float64
        Periodic length per axis (only used if ``periodic``; unused axes are 0).
    order : (N,) int64
        ``order[k]`` = original index of the k-th particle in tree (Morton) order.
    pos : (N, 3) float64
        Positions in tree order (wrapped into ``[0, L)`` if periodic).
    node_center : (M, 3) float64
        Geometric centre of the cubic cell (0 on unused axes).
    node_half : (M,) float64
        Half side length of the cubic cell.
    node_first_child : (M,) int64
        First daughter, -1 for a leaf.
    node_next : (M,) int64
        Node visited when this one is not opened; -1 ends the walk.
    node_start, node_count : (M,) int64
        Contiguous range of the node's particles in tree order.
    node_parent : (M,) int64
        -1 for the root.
    leaf_size : int
    node_level : (M,) int64
        Depth of the node's cell: ``node_half = root_half / 2**node_level``.
    node_bmin, node_bmax : (M, 3) float64
        Tight axis-aligned bounding box of the node's particles (used to prune the walks).
    particle_leaf : (N,) int64
        Leaf holding the particle at tree position k.
    """

    ndim: int
    periodic: bool
    box: np.ndarray
    order: np.ndarray
    pos: np.ndarray
    node_center: np.ndarray
    node_half: np.ndarray
    node_first_child: np.ndarray
    node_next: np.ndarray
    node_start: np.ndarray
    node_count: np.ndarray
    node_parent: np.ndarray
    leaf_size: int
    node_level: np.ndarray
    node_bmin: np.ndarray
    node_bmax: np.ndarray
    particle_leaf: np.ndarray


def _as_box(box, ndim: int) -> np.ndarray:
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


def build_tree(
    pos: np.ndarray,
    *,
    ndim: int = 3,
    box=None,
    periodic: bool = False,
    leaf_size: int = 8,
) -> Tree:
    """Build the oct-sibling tree of a particle set.

    Particles are sorted along a Morton (Z-order) curve over the ``ndim`` used axes and the sorted
    array is cut into nested cubic cells (O(N log N), numba).  The root (node 0) is a cube covering all
    particles: the bounding cube of the particles, or ``[0, max L)`` per used axis if periodic.

    Parameters
    ----------
    pos : (N, 3) float64
        Positions (unused components zero in 1D / 2D).
    ndim : {1, 2, 3}
        Number of used axes.
    box : float or (3,) array, optional
        Periodic lengths; required if ``periodic``.  Only the first ``ndim`` components are used.
    periodic : bool
        Wrap positions into ``[0, L)`` and use minimum-image distances.
    leaf_size : int
        Maximum particles per leaf (except at the maximum depth, see :class:`Tree`).

    Returns
    -------
    Tree
    """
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
    return Tree(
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


def _abs_slack(tree: Tree, extra_scale: float = 0.0) -> float:
    """Absolute slack on squared pruning radii: PRUNE_ABS * (coordinate scale)^2."""
    s = float(np.max(np.abs(tree.node_bmin[0]))) + float(np.max(np.abs(tree.node_bmax[0])))
    if tree.periodic:
        s += float(np.max(tree.box))
    s = max(s, extra_scale)
    return PRUNE_ABS * s * s


def _node_boxes(tree: Tree):
    """Centre and half extent of the nodes' bounding boxes."""
    bc = 0.5 * (tree.node_bmin + tree.node_bmax)
    be = 0.5 * (tree.node_bmax - tree.node_bmin)
    return bc, be


def _axis_periods(tree: Tree) -> np.ndarray:
    """Period of every axis for the branch-free minimum image: L if periodic, else inf."""
    lw = np.full(3, np.inf)
    if tree.periodic:
        lw[: tree.ndim] = tree.box[: tree.ndim]
    return lw


def _inverse_order(tree: Tree) -> np.ndarray:
    inv = np.empty_like(tree.order)
    inv[tree.order] = np.arange(tree.order.shape[0], dtype=np.int64)
    return inv


def _tree_targets(tree: Tree, targets):
    """Tree positions of the targets, sorted for locality, and the output row of each.

    The inverse permutation is only computed for an explicit target list; ``rows`` may be
    ``tree.order`` itself (read only).
    """
    n = tree.order.shape[0]
    if targets is None:
        return np.arange(n, dtype=np.int64), tree.order
    targets = np.asarray(targets, dtype=np.int64).reshape(-1)
    if targets.size and (targets.min() < 0 or targets.max() >= n):
        raise IndexError("targets out of range")
    tp = _inverse_order(tree)[targets]
    srt = np.argsort(tp, kind="stable")
    return np.ascontiguousarray(tp[srt]), srt.astype(np.int64)


# Below this many (targets x k) the kNN runs serially (a parallel launch costs more than it saves on
# small calls, and stalls on a loaded machine); results do not depend on it.
_KNN_PARALLEL_MIN = 1 << 16


def knn(tree: Tree, k: int, targets=None) -> tuple[np.ndarray, np.ndarray]:
    """Exact k nearest neighbours of tree particles, counting the particle itself.

    The search is a direct, exact search on the tree (no trial smoothing length and no
    predict-correct iteration on h, paper Sect. 3.3).  Targets are processed in tree order, in
    *groups* (the largest nodes with at most ``GROUP_MAX`` targets) nested in *super-groups* (at most
    ``SUPER_MAX``):

    1. seed: for each group, the k-th nearest distance from the centre of its box among the particles
       of the smallest node holding >= k particles is an upper bound; the group radius ``R1`` is a
       fixed fraction of it;
    2. one stackless oct-sibling walk per super-group collects every particle in leaves whose
       bounding box is within ``max R1`` of the super-group's box; each group keeps those within its
       own ``R1`` of its own box;
    3. per target, the k smallest candidate distances are selected exactly (threshold bisection on
       the candidate distances, compaction, sort).  If fewer than k candidates lie within ``R1`` (a
       few per cent of targets), the k-th candidate distance is a strict upper bound and the
       selection is redone on a candidate set that is complete within that bound.

    The result never depends on the seed radius (only the speed does): every reported set is the exact
    set of the k nearest particles, up to the choice among ties at the k-th distance.  Cost
    O(N log N); 4-6x the speed of ``scipy.spatial.cKDTree.query`` at k = 32 and 64 on
    32^3 and 64^3 periodic sets (benchmarks/neighbours.py).

    In 1D (tree positions sorted by x, unused components zero) the search is instead an exact merge
    of the four runs along the line in which the minimum-image distance grows (right / left, direct /
    across the periodic boundary): O(k) per target, with the same distances as the walk.  Calls with
    fewer than ``_KNN_PARALLEL_MIN`` (targets x k) run on one thread; results never depend on the
    number of threads.

    Parameters
    ----------
    tree : Tree
    k : int
        Number of neighbours *including the particle itself*.
    targets : (n,) int array, optional
        Original indices of the query particles (default: all, in original order).

    Returns
    -------
    dist : (n, k) float64
        Ascending (minimum-image if periodic) distances; ``dist[:, 0] == 0``.  The SPH smoothing
        length is ``h_i = dist[i, k - 1]``: the distance to the k-th nearest particle counting i itself,
        i.e. the kernel's radius of compact support (GADGET convention, ``W = 0`` for ``r >= h``).
    idx : (n, k) int64
        Original indices; ``idx[:, 0]`` is the target itself (even with exact duplicates).  Among
        particles at exactly the same distance as the k-th one, which are returned is unspecified.

    Raises
    ------
    ValueError
        If ``k < 1`` or ``k > N``.
    """
    n = tree.order.shape[0]
    k = int(k)
    if k < 1 or k > n:
        raise ValueError(f"k must be in [1, N={n}], got {k}")
    tgt, rows = _tree_targets(tree, targets)
    nt = tgt.shape[0]
    dist = np.empty((nt, k))
    idx = np.empty((nt, k), dtype=np.int64)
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
            float(_axis_periods(tree)[0]),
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
        *_node_boxes(tree),
        tree.node_first_child,
        tree.node_next,
        tree.node_start,
        tree.node_count,
        tree.node_parent,
        tree.order,
        _axis_periods(tree),
        _abs_slack(tree),
    )
    if nt * k < _KNN_PARALLEL_MIN or numba.get_num_threads() == 1:
        knn_groups_serial(
            sstart, gstart, gnode, tgt, k, *geo, dist, idx, rows, max_groups, max_gsize, tree.ndim
        )
        return dist, idx
    # results are written in tree order (sequential, cache friendly) and then scattered to rows
    buf_d = np.empty((nt, k))
    buf_i = np.empty((nt, k), dtype=np.int64)
    knn_groups_kernel(
        sstart,
        gstart,
        gnode,
        tgt,
        k,
        *geo,
        buf_d,
        buf_i,
        np.arange(nt, dtype=np.int64),
        max_groups,
        max_gsize,
        tree.ndim,
    )
    scatter_rows(buf_d, buf_i, rows, dist, idx)
    return dist, idx


def knn_points(tree: Tree, points: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Exact k nearest tree particles of arbitrary query points (nothing excluded).

    Parameters
    ----------
    tree : Tree
    points : (N_q, 3) float64
        Query positions (unused components zero in 1D / 2D; wrapped into the box if periodic).
    k : int
        Number of neighbours, ``1 <= k <= N``.

    Returns
    -------
    dist : (N_q, k) float64
        Ascending distances (minimum image if periodic).
    idx : (N_q, k) int64
        Original particle indices.
    """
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
        *_node_boxes(tree),
        tree.node_first_child,
        tree.node_next,
        tree.node_start,
        tree.node_count,
        tree.node_parent,
        tree.order,
        _axis_periods(tree),
        _abs_slack(tree, extra),
        dist,
        idx,
        tree.ndim,
    )
    return dist, idx


def tree_node_hmax(tree: Tree, h: np.ndarray) -> np.ndarray:
    """Maximum of a per-particle radius over each node's particles.

    Parameters
    ----------
    tree : Tree
    h : (N,) float64
        Per-particle value in ORIGINAL order (e.g. the support radius).

    Returns
    -------
    (M,) float64
        ``max(h_j)`` over the particles of every node (0 if all h are <= 0).
    """
    h = np.asarray(h, dtype=np.float64).reshape(-1)
    if h.shape[0] != tree.order.shape[0]:
        raise ValueError("h must have one entry per particle")
    h_tree = np.ascontiguousarray(h[tree.order])
    return node_hmax_kernel(
        h_tree, tree.node_first_child, tree.node_start, tree.node_count, tree.node_parent
    )


# The range search runs serially below this much estimated work, (targets x expected list length)
# + 256 per super-group walk: a parallel launch costs more than it saves on small calls (and
# stalls for milliseconds on a loaded machine).  Results do not depend on it.
_NW_PARALLEL_MIN = 1 << 16
# Output slots reserved per target before the first call (then 1.25 x the last mean + 8); a chunk
# that does not fit is simply repeated into a second buffer, so this only affects speed.
_NW_EST0 = 96
_nw_est = {"symmetric": _NW_EST0, "gather": _NW_EST0}


def neighbours_within(
    tree: Tree, h: np.ndarray, targets=None, symmetric: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """All particles within the support radius of each target, as a CSR list.

    Parameters
    ----------
    tree : Tree
    h : (N,) float64
        Support radius of every particle (original order, ``h >= 0``); in SPH the smoothing length
        (``W(r, h) = 0`` for ``r >= h``).
    targets : (n,) int array, optional
        Original indices of the targets (default: all particles, original order).
    symmetric : bool
        True: all j with ``r_ij < max(h_i, h_j)`` (gather + scatter, what a symmetric SPH force loop
        needs); nodes are pruned with the per-node maximum h (:func:`tree_node_hmax`).
        False: all j with ``r_ij < h_i`` (gather only).

    Returns
    -------
    offsets : (n + 1,) int64
    indices : (offsets[-1],) int64
        Neighbours of the t-th target are ``indices[offsets[t]:offsets[t + 1]]``: original indices,
        sorted ascending, always including the target itself.  Distances are minimum-image if
        periodic.  The pair test is exactly ``r_ij < max(h_i, h_j)`` (resp. ``r_ij < h_i``) for
        ``r_ij = sqrt(sum_a dx_a^2)`` computed as :func:`knn` reports it, so with ``h`` from
        ``knn`` the k-th neighbour (at ``r = h``) is outside the particle's own radius; it is
        evaluated on squared distances against the thresholds of
        :func:`eunha.tree._walk.support_sq` (no square root per pair).

    Notes
    -----
    Targets are taken in tree order and grouped like in :func:`knn`: one stackless walk per
    *super-group* (the largest node with at most ``NW_SUPER_MAX`` particles) collects the particles
    that can be a neighbour of any of its targets (box-to-box and box-to-particle pruning with
    ``max(h_group, h_j)``, made conservative by the PRUNE slack), sorts them by original index once
    (LSD radix sort; skipped when they already come ascending, e.g. when the particles are stored in
    tree order), each *group* (``NW_GROUP_MAX``) filters them against its own box, and each target
    applies the exact pair test to its group's list.  All filters preserve order, so the rows come
    out sorted without a per-row sort.  Lists are written in one pass to per-chunk buffers (chunks of
    ``NW_CHUNK_TARGETS`` targets, independent of the thread count, so results are identical for any
    number of threads) and then copied to CSR order.  Super-groups with only a few targets (sparse
    target subsets) sort each short list instead of the candidates.

    Speed (benchmarks/neighbours.py, one core, h from the kNN): ~2e6 targets/s at 32 neighbours
    and ~1.2-1.6e6 at 64 (6-9x the former one-walk-per-target search), ~1e6 for a spatially
    compact 10% subset, ~5e5 for a random 10% subset (2-2.5x; each sparse target needs its own
    neighbourhood walked); ~0.3 ms for a 1D line of 3000 particles with 8 neighbours.
    """
    h = np.asarray(h, dtype=np.float64).reshape(-1)
    n = tree.order.shape[0]
    if h.shape[0] != n:
        raise ValueError("h must have one entry per particle")
    tgt, rows = _tree_targets(tree, targets)
    nt = tgt.shape[0]
    if nt == 0:
        return np.zeros(1, dtype=np.int64), np.empty(0, dtype=np.int64)
    symmetric = bool(symmetric)
    h_tree = np.ascontiguousarray(h[tree.order])
    if symmetric:
        hmax = node_hmax_kernel(
            h_tree, tree.node_first_child, tree.node_start, tree.node_count, tree.node_parent
        )
    else:
        hmax = np.zeros(1)
    if targets is None:
        tcount = tree.node_count
    else:
        tcount = node_target_count(
            tgt, tree.particle_leaf, tree.node_parent, tree.node_count.shape[0]
        )
    gstart, sstart, _ = group_bounds(
        tgt,
        tree.particle_leaf,
        tree.node_parent,
        tree.node_count,
        tcount,
        NW_GROUP_MAX,
        NW_GROUP_PMAX,
        NW_SUPER_MAX,
        NW_SUPER_PMAX,
    )
    cstart = chunk_bounds(sstart, gstart, NW_CHUNK_TARGETS)
    nch = cstart.shape[0] - 1
    ct = gstart[sstart[cstart]]  # first target of every chunk, and nt
    key = "symmetric" if symmetric else "gather"
    est = _nw_est[key]
    row_est = max(1, int((est - 8) / 1.25))  # the last call's mean list length
    cbase = ct[:-1] * est
    ccap = np.diff(ct) * est
    # lists are staged as int32 when the indices fit (half the memory traffic)
    stage = np.int32 if n < 2**31 else np.int64
    buf = np.empty(nt * est, dtype=stage)
    tbeg = np.empty(nt, dtype=np.int64)
    tcnt = np.empty(nt, dtype=np.int64)
    cneed = np.empty(nch, dtype=np.int64)
    work = nt * row_est + 256 * (sstart.shape[0] - 1)
    parallel = work >= _NW_PARALLEL_MIN and nch > 1 and numba.get_num_threads() > 1
    run = nw_chunks_parallel if parallel else nw_chunks_serial
    bc, be = _node_boxes(tree)
    geo = (
        support_sq(h_tree),
        hmax,
        tree.pos,
        bc,
        be,
        tree.node_first_child,
        tree.node_next,
        tree.node_start,
        tree.node_count,
        tree.order,
        _axis_periods(tree),
        _abs_slack(tree),
    )
    chunks = np.arange(nch, dtype=np.int64)
    run(
        chunks,
        cstart,
        sstart,
        gstart,
        tgt,
        symmetric,
        True,
        row_est,
        *geo,
        buf,
        cbase,
        ccap,
        tbeg,
        tcnt,
        cneed,
    )
    over = np.flatnonzero(cneed > ccap)
    if over.size:
        # repeat the chunks that did not fit into a second buffer of exactly the needed size
        base2 = np.zeros(nch, dtype=np.int64)
        base2[over] = np.concatenate(([0], np.cumsum(cneed[over])[:-1]))
        cap2 = np.zeros(nch, dtype=np.int64)
        cap2[over] = cneed[over]
        buf2 = np.empty(int(cneed[over].sum()), dtype=stage)
        run(
            over.astype(np.int64),
            cstart,
            sstart,
            gstart,
            tgt,
            symmetric,
            True,
            row_est,
            *geo,
            buf2,
            base2,
            cap2,
            tbeg,
            tcnt,
            cneed,
        )
        for ch in over:
            tbeg[ct[ch] : ct[ch + 1]] += buf.shape[0]
        logger.debug(
            "neighbours_within: %d of %d chunks repeated (estimate %d)", over.size, nch, est
        )
    else:
        buf2 = buf[:0]
    _nw_est[key] = int(1.25 * float(cneed.sum()) / nt) + 8
    assemble = csr_assemble_parallel if parallel else csr_assemble_serial
    return assemble(rows, tbeg, tcnt, buf, buf2)
