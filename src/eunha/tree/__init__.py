"""Oct-sibling tree (binary / quad / oct tree in 1D / 2D / 3D) and exact neighbour searches.

The tree is shared by gravity and SPH (paper Sect. 3.3: the N nearest neighbours are found by a
direct, non-iterative search on the oct-sibling tree, with no trial smoothing length and no
predict-correct iteration).  Everything here is a thin Python front end; the work is done in numba
kernels and their drivers: :mod:`eunha.tree._build` (the tree), :mod:`eunha.tree._knn` (exact k nearest
neighbours), :mod:`eunha.tree._range` (range / symmetric neighbour search within h) and
:mod:`eunha.tree._common` (what the searches share: pruning slack, minimum image, target groups).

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

from typing import NamedTuple

import numpy as np

from ._build import _as_box, build_tree_arrays, gather_rows, refit_bounds, wrap_positions
from ._common import min_image, tree_targets
from ._knn import knn_points_search, knn_search
from ._range import NW_CHUNK_TARGETS, neighbour_lists, node_hmax

__all__ = [
    "Tree",
    "build_tree",
    "knn",
    "knn_points",
    "min_image",
    "neighbours_within",
    "refit_tree",
    "tree_node_hmax",
    "tree_ordered",
]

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
    inverse : (N,) int64
        Tree position of every particle (the inverse permutation of ``order``).
    node_box_center, node_box_half : (M, 3) float64
        Centre and half extent of the bounding boxes (what the walks prune with).  The last three fields are
        derived, set by :func:`build_tree` and :func:`refit_tree` (None in a Tree made by hand: then the
        searches compute them per call).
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
    inverse: np.ndarray | None = None
    node_box_center: np.ndarray | None = None
    node_box_half: np.ndarray | None = None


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
    arrays = build_tree_arrays(pos, ndim, box, periodic, leaf_size)
    order = arrays["order"]
    inverse = np.empty_like(order)
    inverse[order] = np.arange(order.shape[0], dtype=np.int64)
    bmin, bmax = arrays["node_bmin"], arrays["node_bmax"]
    return Tree(**arrays, inverse=inverse, node_box_center=0.5 * (bmin + bmax), node_box_half=0.5 * (bmax - bmin))


def refit_tree(tree: Tree, pos: np.ndarray, box=None, wrapped: bool = False) -> Tree:
    """The tree of the same particles at new positions, without rebuilding it: the particle order, the nodes and
    their nesting are kept, ``pos`` (original order, as given to :func:`build_tree`) is wrapped and gathered into
    tree order and every node's bounding box ``node_bmin``/``node_bmax`` is recomputed (O(N), no sort).

    The neighbour searches (:func:`knn`, :func:`neighbours_within`) prune with the bounding boxes only, so their
    results on a refitted tree are exact; they cost more the farther particles have moved from the cells they
    were sorted into (a particle that crosses a periodic boundary stretches its leaf's box across the box, which
    is still correct: such a leaf is simply opened more often).  ``node_center``/``node_half`` still describe the
    cells of the build (gravity's opening criteria need them and always get a fresh tree).  Not for 1D trees,
    whose kNN relies on ``pos[:, 0]`` being sorted.  ``box``: the periodic lengths now (cosmological runs search
    in the physical frame, whose box grows with a); default the tree's.  ``wrapped``: the caller guarantees
    ``0 <= pos < box`` on the periodic axes (the integrator's drift wraps), which saves a copy.
    """
    if tree.ndim == 1:
        raise ValueError("1D trees are rebuilt, not refitted (the 1D kNN needs sorted positions)")
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    if pos.shape != tree.pos.shape:
        raise ValueError(f"refit_tree: {pos.shape[0]} positions for a tree of {tree.pos.shape[0]} particles")
    boxk = tree.box if box is None else _as_box(box, tree.ndim)
    if tree.periodic and not wrapped:
        pos = wrap_positions(pos, boxk, tree.ndim)
    pos_s = gather_rows(pos, tree.order)
    bmin, bmax = refit_bounds(pos_s, tree.node_first_child, tree.node_start, tree.node_count, tree.node_parent)
    return tree._replace(pos=pos_s, box=boxk, node_bmin=bmin, node_bmax=bmax, node_box_center=0.5 * (bmin + bmax),
                         node_box_half=0.5 * (bmax - bmin))


# Below this many (targets x k) the kNN runs serially (a parallel launch costs more than it saves on
# small calls, and stalls on a loaded machine); results do not depend on it.
_KNN_PARALLEL_MIN = 1 << 16


def knn(tree: Tree, k: int, targets=None, dist_cols: int | None = None) -> tuple[np.ndarray, np.ndarray]:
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
    dist_cols : int, optional
        Return only the last ``dist_cols`` columns of ``dist`` (the largest distances; SPH needs the k-th and
        its two neighbours for h and ties), which saves ``8 (k - dist_cols)`` bytes per target.

    Returns
    -------
    dist : (n, k) float64 (or (n, dist_cols): columns k - dist_cols .. k - 1)
        Ascending (minimum-image if periodic) distances; ``dist[:, 0] == 0``.  The SPH smoothing
        length is ``h_i = dist[i, k - 1]``: the distance to the k-th nearest particle counting i itself,
        i.e. the kernel's radius of compact support (GADGET convention, ``W = 0`` for ``r >= h``).
    idx : (n, k) int32 (int64 if N >= 2^31)
        Original indices; ``idx[:, 0]`` is the target itself (even with exact duplicates).  Among
        particles at exactly the same distance as the k-th one, which are returned is unspecified.

    Raises
    ------
    ValueError
        If ``k < 1`` or ``k > N``.
    """
    return knn_search(tree, k, targets, _KNN_PARALLEL_MIN, dist_cols)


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
    return knn_points_search(tree, points, k)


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
    return node_hmax(tree, h)


# The range search runs serially below this much estimated work, (targets x expected list length)
# + 256 per super-group walk: a parallel launch costs more than it saves on small calls (and
# stalls for milliseconds on a loaded machine).  Results do not depend on it.
_NW_PARALLEL_MIN = 1 << 16
# Output slots reserved per target before the first call (then 1.25 x the last mean + 8); a chunk
# that does not fit is simply repeated into a second buffer, so this only affects speed.
_NW_EST0 = 96
_nw_est = {"symmetric": _NW_EST0, "gather": _NW_EST0}


def tree_ordered(tree: Tree, targets) -> np.ndarray:
    """``targets`` (original indices) reordered along the tree (Morton) order.

    The searches take their targets in this order anyway; given them so, :func:`neighbours_within` returns its
    lists without the copy into the callers' order (rows follow ``targets`` either way), and consecutive targets
    are neighbours in space (cache locality for the loops over the lists)."""
    targets = np.asarray(targets, dtype=np.int64).reshape(-1)
    _, rows = tree_targets(tree, targets)
    return targets[rows]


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
    indices : (offsets[-1],) int32 (int64 if N >= 2^31)
        Neighbours of the t-th target are ``indices[offsets[t]:offsets[t + 1]]``: original indices,
        sorted ascending, always including the target itself.  Distances are minimum-image if
        periodic.  The pair test is exactly ``r_ij < max(h_i, h_j)`` (resp. ``r_ij < h_i``) for
        ``r_ij = sqrt(sum_a dx_a^2)`` computed as :func:`knn` reports it, so with ``h`` from
        ``knn`` the k-th neighbour (at ``r = h``) is outside the particle's own radius; it is
        evaluated on squared distances against the thresholds of
        :func:`eunha.tree._range.support_sq` (no square root per pair).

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
    number of threads) and then copied to CSR order, or, when the targets come in tree order
    (:func:`tree_ordered`), compacted in place.  Super-groups with only a few targets (sparse
    target subsets) sort each short list instead of the candidates.

    Speed (benchmarks/neighbours.py, one core, h from the kNN): ~2e6 targets/s at 32 neighbours
    and ~1.2-1.6e6 at 64 (6-9x the former one-walk-per-target search), ~1e6 for a spatially
    compact 10% subset, ~5e5 for a random 10% subset (2-2.5x; each sparse target needs its own
    neighbourhood walked); ~0.3 ms for a 1D line of 3000 particles with 8 neighbours.
    """
    return neighbour_lists(tree, h, targets, symmetric, _nw_est, _NW_PARALLEL_MIN, NW_CHUNK_TARGETS)
