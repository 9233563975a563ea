"""Pieces shared by the tree searches (:mod:`eunha.tree._knn`, :mod:`eunha.tree._range`).

Every walk is the flat, stackless loop over the pre-ordered nodes::

    node = 0
    while node != -1:
        if open(node):
            if leaf: process its particles; node = next[node]
            else:    node = first_child[node]
        else:
            node = next[node]

Nodes are pruned with the distance from the query point (or the group's box) to the node's tight
bounding box, given as centre ``bc`` and half extent ``be`` (:func:`node_boxes`; minimum image in
periodic boxes; the branch-free minimum image :func:`_mi_abs` takes the axis period ``Lw``
(:func:`axis_periods`), ``inf`` for a non-periodic or unused axis).  Pruning is made conservative by a
tiny slack (:data:`PRUNE_REL`, :data:`PRUNE_ABS`, :func:`abs_slack`) so that floating-point round-off
can never prune a node that holds a particle whose *computed* distance passes the test: the searches are
exact with respect to the pair distances they report.

Targets are taken in tree order (:func:`tree_targets`) and cut into groups nested in super-groups
(:func:`group_bounds`); work is cut into chunks that do not depend on the thread count, and every
``parallel`` driver has a serial twin used for small calls, so results are bitwise the same for any
thread count.

Performance notes: helpers taking arrays are kept out of per-target loops (each such call costs
atomic reference-count updates), and loop-invariant array entries such as ``Lw[a]`` are hoisted
into scalars (numba cannot tell LLVM that they do not alias the scratch arrays being written).

Public helper
-------------
:func:`min_image` (scalar, jitted) may be imported by other kernels.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = [
    "PRUNE_ABS",
    "PRUNE_REL",
    "abs_slack",
    "axis_periods",
    "group_bounds",
    "inverse_order",
    "min_image",
    "node_boxes",
    "tree_targets",
]

# Relative slack on squared pruning radii: covers the few-ulp differences between the box distance
# and a particle distance computed in another order (1e-10 >> 1e-16 round-off, costs nothing).
PRUNE_REL = 1.0e-10
# Absolute slack on squared radii in units of (coordinate scale)^2: covers the ~ulp(L) absolute
# error of coordinate differences when the radius itself is tiny.
PRUNE_ABS = 1.0e-19


# ---------------------------------------------------------------------- periodic distances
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


# ---------------------------------------------------------------------- target groups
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


# ---------------------------------------------------------------------- front-end helpers
def abs_slack(tree, extra_scale: float = 0.0) -> float:
    """Absolute slack on squared pruning radii: PRUNE_ABS * (coordinate scale)^2."""
    s = float(np.max(np.abs(tree.node_bmin[0]))) + float(np.max(np.abs(tree.node_bmax[0])))
    if tree.periodic:
        s += float(np.max(tree.box))
    s = max(s, extra_scale)
    return PRUNE_ABS * s * s


def node_boxes(tree):
    """Centre and half extent of the nodes' bounding boxes (cached in trees from build_tree / refit_tree)."""
    if getattr(tree, "node_box_center", None) is not None:
        return tree.node_box_center, tree.node_box_half
    bc = 0.5 * (tree.node_bmin + tree.node_bmax)
    be = 0.5 * (tree.node_bmax - tree.node_bmin)
    return bc, be


def axis_periods(tree) -> np.ndarray:
    """Period of every axis for the branch-free minimum image: L if periodic, else inf."""
    lw = np.full(3, np.inf)
    if tree.periodic:
        lw[: tree.ndim] = tree.box[: tree.ndim]
    return lw


def inverse_order(tree) -> np.ndarray:
    """Tree position of every particle (original index -> position in ``tree.order``; cached in trees from
    build_tree / refit_tree)."""
    if getattr(tree, "inverse", None) is not None:
        return tree.inverse
    inv = np.empty_like(tree.order)
    inv[tree.order] = np.arange(tree.order.shape[0], dtype=np.int64)
    return inv


def tree_targets(tree, targets):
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
    tp = inverse_order(tree)[targets]
    srt = np.argsort(tp, kind="stable")
    return np.ascontiguousarray(tp[srt]), srt.astype(np.int64)
