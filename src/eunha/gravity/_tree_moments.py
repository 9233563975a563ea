"""Node multipole moments on the oct-sibling tree (numba).

For every node (particle set ``P``) this computes

* ``M = sum_P m_j`` and the centre of mass ``c = sum_P m_j x_j / M``;
* the second moment about the centre of mass ``S_ab = sum_P m_j s_a s_b`` with ``s = x_j - c``
  (6 components xx, xy, xz, yy, yz, zz).  The traceless quadrupole of GADGET / Barnes-Hut codes
  is ``Q = 3 S - tr(S) I``; we keep ``S`` because the short-range (erfc-truncated) TreePM kernel
  is not harmonic, so its expansion needs the trace (see :mod:`eunha.gravity._tree_walk`);
  for the Newtonian kernel both give identical forces;
* ``bmax``: an upper bound on ``max_P |x_j - c|`` (exact for leaves, ``max(|c_child - c| +
  bmax_child)`` above);
* ``hmax``: the largest spline softening ``h`` of the node's particles.

Leaves are summed from their particles; internal nodes are combined from their daughters
bottom-up (pre-order numbering: every daughter has a larger index than its parent, so a reverse
loop visits daughters first), with the parallel-axis shift for ``S``.  Cost O(N + M).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["N_MOMENTS", "compute_moments", "node_moments"]

#: columns of the moment array: cx, cy, cz, M, Sxx, Sxy, Sxz, Syy, Syz, Szz, bmax, hmax
N_MOMENTS = 12


@njit(cache=True)
def node_moments(pos, mass, h, first_child, start, count, parent):
    """Moment array (M, 12) of every node; ``pos``, ``mass``, ``h`` in tree order."""
    m_nodes = first_child.shape[0]
    mom = np.zeros((m_nodes, N_MOMENTS))
    # pass 1: mass and centre of mass (leaves from particles, then accumulate into parents)
    for node in range(m_nodes - 1, -1, -1):
        if first_child[node] < 0:
            mt = 0.0
            sx = 0.0
            sy = 0.0
            sz = 0.0
            hm = 0.0
            for j in range(start[node], start[node] + count[node]):
                mj = mass[j]
                mt += mj
                sx += mj * pos[j, 0]
                sy += mj * pos[j, 1]
                sz += mj * pos[j, 2]
                hm = max(hm, h[j])
            mom[node, 3] = mt
            mom[node, 0] = sx
            mom[node, 1] = sy
            mom[node, 2] = sz
            mom[node, 11] = hm
        # mom[node, 0:3] holds sum m x until normalised here (daughters are complete now)
        mt = mom[node, 3]
        if mt > 0.0:
            cx = mom[node, 0] / mt
            cy = mom[node, 1] / mt
            cz = mom[node, 2] / mt
        else:  # massless node: use the geometric mean of its particles
            cx = 0.0
            cy = 0.0
            cz = 0.0
            for j in range(start[node], start[node] + count[node]):
                cx += pos[j, 0]
                cy += pos[j, 1]
                cz += pos[j, 2]
            cnt = max(count[node], 1)
            cx /= cnt
            cy /= cnt
            cz /= cnt
        p = parent[node]
        if p >= 0:
            mom[p, 3] += mt
            mom[p, 0] += mom[node, 0]
            mom[p, 1] += mom[node, 1]
            mom[p, 2] += mom[node, 2]
            mom[p, 11] = max(mom[p, 11], mom[node, 11])
        mom[node, 0] = cx
        mom[node, 1] = cy
        mom[node, 2] = cz
    # pass 2: second moments and bmax (parents' centres are final after pass 1)
    for node in range(m_nodes - 1, -1, -1):
        cx = mom[node, 0]
        cy = mom[node, 1]
        cz = mom[node, 2]
        if first_child[node] < 0:
            bm = 0.0
            for j in range(start[node], start[node] + count[node]):
                dx = pos[j, 0] - cx
                dy = pos[j, 1] - cy
                dz = pos[j, 2] - cz
                mj = mass[j]
                mom[node, 4] += mj * dx * dx
                mom[node, 5] += mj * dx * dy
                mom[node, 6] += mj * dx * dz
                mom[node, 7] += mj * dy * dy
                mom[node, 8] += mj * dy * dz
                mom[node, 9] += mj * dz * dz
                r = math.sqrt(dx * dx + dy * dy + dz * dz)
                bm = max(bm, r)
            mom[node, 10] = bm
        p = parent[node]
        if p >= 0:
            dx = cx - mom[p, 0]
            dy = cy - mom[p, 1]
            dz = cz - mom[p, 2]
            mt = mom[node, 3]
            mom[p, 4] += mom[node, 4] + mt * dx * dx
            mom[p, 5] += mom[node, 5] + mt * dx * dy
            mom[p, 6] += mom[node, 6] + mt * dx * dz
            mom[p, 7] += mom[node, 7] + mt * dy * dy
            mom[p, 8] += mom[node, 8] + mt * dy * dz
            mom[p, 9] += mom[node, 9] + mt * dz * dz
            b = math.sqrt(dx * dx + dy * dy + dz * dz) + mom[node, 10]
            mom[p, 10] = max(mom[p, 10], b)
    return mom


def compute_moments(tree, masses_tree, h_tree):
    """Moments of every node of ``tree`` (masses and spline ``h`` given in tree order)."""
    return node_moments(
        tree.pos,
        np.ascontiguousarray(masses_tree, dtype=np.float64),
        np.ascontiguousarray(h_tree, dtype=np.float64),
        tree.node_first_child,
        tree.node_start,
        tree.node_count,
        tree.node_parent,
    )
