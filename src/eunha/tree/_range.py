"""Range (ball) search on the oct-sibling tree: all j with ``r_ij < h_i`` (gather) or ``r_ij < max(h_i, h_j)``
(symmetric), as CSR lists (numba kernels and their driver :func:`neighbour_lists`, behind
:func:`eunha.tree.neighbours_within`).

One walk per super-group collects every particle that can be a neighbour of one of its targets, sorted once by
original index (:func:`_sort_by_id`), filtered per group and per target by order-preserving compactions,
written in one pass to per-chunk buffers (:func:`_nw_chunk`) and copied to CSR (:func:`csr_assemble_parallel`).
The pair test compares squared distances with the thresholds of :func:`support_sq`, which is exactly
``sqrt(d2) < h``.  Chunks (``NW_CHUNK_TARGETS`` targets) do not depend on the thread count; the parallel
drivers have serial twins for small calls.  Walk structure, pruning slack and minimum image:
:mod:`eunha.tree._common`.
"""

# ruff: noqa: FURB136, PLR1730  (explicit selects keep the numba hot loops branch-free)
from __future__ import annotations

import logging

import numba
import numpy as np
from numba import njit, prange

from ._build import bit_length
from ._common import PRUNE_REL, _mi_abs, abs_slack, axis_periods, group_bounds, node_boxes, tree_targets

__all__ = [
    "NW_CHUNK_TARGETS",
    "NW_GROUP_MAX",
    "NW_GROUP_PMAX",
    "NW_SUPER_MAX",
    "NW_SUPER_PMAX",
    "chunk_bounds",
    "csr_assemble_parallel",
    "csr_assemble_serial",
    "neighbour_lists",
    "node_hmax",
    "node_hmax_kernel",
    "node_target_count",
    "nw_chunks_parallel",
    "nw_chunks_serial",
    "nw_job",
    "support_sq",
]

logger = logging.getLogger("eunha.tree")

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
def node_target_count(tgt, particle_leaf, parent, m):
    """Number of targets (tree indices ``tgt``) in each of the ``m`` nodes, bottom-up."""
    tc = np.zeros(m, dtype=np.int64)
    for t in range(tgt.shape[0]):
        tc[particle_leaf[tgt[t]]] += 1
    for node in range(m - 1, 0, -1):
        tc[parent[node]] += tc[node]
    return tc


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
def _nw_gather(c0, c1, c2, e0, e1, e2, hs2, job, sx, sy, sz, sh, sid):
    """Candidates of a super-group of box (c, e) whose targets have squared radii <= hs2.

    Opens every node whose bounding box is within ``sqrt(hs2)`` (gather) or
    ``max(sqrt(hs2), hmax[node])`` (symmetric) of the box; keeps the particles j of opened leaves
    within ``sqrt(hs2)`` / ``sqrt(max(hs2, h2_j))`` of the box (all with the conservative slack), in
    tree order, as SoA (x, y, z, h2, original index).  ``h2_tree`` are the squared pair thresholds
    of :func:`support_sq`; ``job`` is the tuple of :func:`nw_job`.  Returns the number kept; a value
    > len(sx) means the buffers are too small (nothing valid).
    """
    (_cs, _ss, _gs, _tg, symmetric, _ws, _re, h2_tree, hmax, pos, bc, be, first_child, nxt, start, count,
     order, Lw, abs2) = job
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


@njit(cache=True, parallel=True)
def support_sq(h):
    """Squared pair thresholds: ``y_i`` = the smallest float64 with ``sqrt(y_i) >= h_i``.

    Since the correctly rounded ``sqrt`` is monotone, ``d2 < y_i`` holds exactly when
    ``sqrt(d2) < h_i``: comparing squared distances with ``y`` decides ``r_ij < h_i`` for the
    distance ``r_ij = sqrt(sum dx^2)`` as :func:`eunha.tree.knn` reports it (so the k-th nearest
    particle, at ``r = h``, is never inside its own radius), without a square root per pair.

    For normal h, ``sqrt(fl(h^2)) == h`` and the floats whose square root rounds to h span less
    than two float spacings below ``fl(h^2)``, so y is ``fl(h^2)`` or one of the two floats below it
    (the previous floats by ``nextafter``); anything else (tiny / huge / non-positive / non-finite h,
    or a failed check) goes through :func:`_support_sq_slow`.  ``h <= 0`` gives 0 (only the particle
    itself), ``h = inf`` gives inf, NaN gives NaN.  One pass, parallel over the particles.
    """
    n = h.shape[0]
    out = np.empty(n)
    for i in prange(n):
        hi = h[i]
        y0 = hi * hi
        y1 = np.nextafter(y0, -np.inf)
        y2 = np.nextafter(y1, -np.inf)
        s1 = np.sqrt(y1) < hi
        s2 = np.sqrt(y2) < hi
        if (hi > 1e-150) & (hi < 1e150) & (np.sqrt(y0) >= hi) & (s1 | s2):
            out[i] = y0 if s1 else (y1 if s2 else y2)
        else:
            out[i] = _support_sq_slow(hi)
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
def _nw_scratch(mcap):
    """Scratch of one range-search chunk (:func:`_nw_chunk`) for ``mcap`` candidates, each as SoA
    (x, y, z, h2, id): the super-group's candidates (s*), the sort buffer (t*), a group's list (g*),
    and the work arrays tmp, ka, kb of the filters and of :func:`_sort_by_id`."""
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
    return sx, sy, sz, sh, sid, tx, ty, tz, th, tid, gx, gy, gz, gh, gid, tmp, ka, kb


@njit(cache=True)
def _nw_chunk(ch, job, buf, base, cap, tbeg, tcnt):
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
    The one body of both drivers (:func:`nw_chunks_parallel`, :func:`nw_chunks_serial`); ``job`` is the
    tuple of :func:`nw_job`.
    """
    (cstart, sstart, gstart, tgt, symmetric, want_sorted, row_est, h2_tree, hmax, pos, bc, be, first_child,
     nxt, start, count, order, Lw, abs2) = job
    mcap = _NW_CAP0
    (
        sx, sy, sz, sh, sid, tx, ty, tz, th, tid, gx, gy, gz, gh, gid, tmp, ka, kb
    ) = _nw_scratch(mcap)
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
            m = _nw_gather(c0, c1, c2, e0, e1, e2, hs2, job, sx, sy, sz, sh, sid)
            if m <= mcap:
                break
            mcap = 2 * m
            (
                sx, sy, sz, sh, sid, tx, ty, tz, th, tid, gx, gy, gz, gh, gid, tmp, ka, kb
            ) = _nw_scratch(mcap)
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


def nw_job(cstart, sstart, gstart, tgt, symmetric, want_sorted, row_est, geo):
    """The arguments of the range search as one tuple (``geo``: h2_tree, hmax, pos, bc, be, first_child,
    next, start, count, order, Lw, abs2), for :func:`nw_chunks_parallel` / :func:`nw_chunks_serial`."""
    return (cstart, sstart, gstart, tgt, symmetric, want_sorted, row_est, *geo)


@njit(cache=True, parallel=True)
def nw_chunks_parallel(chunks, job, buf, cbase, ccap, tbeg, tcnt, cneed):
    """Run :func:`_nw_chunk` for the chunks ``chunks`` in parallel; ``cneed[ch]`` = entries needed."""
    for q in prange(chunks.shape[0]):
        ch = chunks[q]
        cneed[ch] = _nw_chunk(ch, job, buf, cbase[ch], ccap[ch], tbeg, tcnt)


@njit(cache=True)
def nw_chunks_serial(chunks, job, buf, cbase, ccap, tbeg, tcnt, cneed):
    """Serial twin of :func:`nw_chunks_parallel` (no thread start-up cost for small calls)."""
    for q in range(chunks.shape[0]):
        ch = chunks[q]
        cneed[ch] = _nw_chunk(ch, job, buf, cbase[ch], ccap[ch], tbeg, tcnt)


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


@njit(cache=True, inline="always")
def _csr_copy_row(t, rows, offsets, tbeg, tcnt, buf, buf2, indices):
    """Copy target ``t``'s list ``B[tbeg[t]:tbeg[t]+tcnt[t]]`` (B = ``buf`` then ``buf2``) to its CSR row."""
    n1 = buf.shape[0]
    d = offsets[rows[t]]
    s = tbeg[t]
    if s < n1:
        for a in range(tcnt[t]):
            indices[d + a] = buf[s + a]
    else:
        for a in range(tcnt[t]):
            indices[d + a] = buf2[s - n1 + a]


@njit(cache=True, parallel=True)
def csr_assemble_parallel(rows, tbeg, tcnt, buf, buf2):
    """CSR (offsets, indices) with row ``rows[t]`` = ``B[tbeg[t]:tbeg[t]+tcnt[t]]``, where B is the
    concatenation of ``buf`` and ``buf2`` (the latter holds the chunks that were repeated)."""
    offsets = _csr_offsets(rows, tcnt)
    indices = np.empty(offsets[-1], dtype=buf.dtype)  # int32 while N < 2^31
    for t in prange(rows.shape[0]):
        _csr_copy_row(t, rows, offsets, tbeg, tcnt, buf, buf2, indices)
    return offsets, indices


@njit(cache=True)
def csr_compact_in_place(tbeg, tcnt, buf):
    """CSR offsets of rows ``t`` = ``buf[tbeg[t]:tbeg[t]+tcnt[t]]`` with the rows moved left into ``buf[:offsets[-1]]``
    in place (rows in target order, ``tbeg`` increasing with ``offsets[t] <= tbeg[t]``: every move goes left, so a
    forward copy is safe).  Serial: the moves overlap."""
    nt = tbeg.shape[0]
    offsets = np.empty(nt + 1, dtype=np.int64)
    offsets[0] = 0
    for t in range(nt):
        d = offsets[t]
        s = tbeg[t]
        c = tcnt[t]
        if s != d:
            for a in range(c):
                buf[d + a] = buf[s + a]
        offsets[t + 1] = d + c
    return offsets


@njit(cache=True)
def csr_assemble_serial(rows, tbeg, tcnt, buf, buf2):
    """Serial twin of :func:`csr_assemble_parallel`."""
    offsets = _csr_offsets(rows, tcnt)
    indices = np.empty(offsets[-1], dtype=buf.dtype)  # int32 while N < 2^31
    for t in range(rows.shape[0]):
        _csr_copy_row(t, rows, offsets, tbeg, tcnt, buf, buf2, indices)
    return offsets, indices


# ------------------------------------------------------------------------------------------------
# drivers (called by eunha.tree.tree_node_hmax / neighbours_within)
# ------------------------------------------------------------------------------------------------
@njit(cache=True)
def _is_identity(rows):
    for t in range(rows.shape[0]):
        if rows[t] != t:
            return False
    return True


def node_hmax(tree, h: np.ndarray) -> np.ndarray:
    """:func:`eunha.tree.tree_node_hmax` (see there)."""
    h = np.asarray(h, dtype=np.float64).reshape(-1)
    if h.shape[0] != tree.order.shape[0]:
        raise ValueError("h must have one entry per particle")
    h_tree = np.ascontiguousarray(h[tree.order])
    return node_hmax_kernel(
        h_tree, tree.node_first_child, tree.node_start, tree.node_count, tree.node_parent
    )


def neighbour_lists(
    tree, h: np.ndarray, targets, symmetric: bool, est_cache: dict, parallel_min: int, chunk_targets: int
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`eunha.tree.neighbours_within` (see there).

    ``est_cache`` holds the output slots reserved per target (keys ``"symmetric"``, ``"gather"``; updated to
    1.25 x this call's mean list length + 8); the search runs serially below ``parallel_min`` estimated work;
    ``chunk_targets`` targets per work chunk.  None of them changes the result.
    """
    h = np.asarray(h, dtype=np.float64).reshape(-1)
    n = tree.order.shape[0]
    if h.shape[0] != n:
        raise ValueError("h must have one entry per particle")
    tgt, rows = tree_targets(tree, targets)
    nt = tgt.shape[0]
    if nt == 0:
        return np.zeros(1, dtype=np.int64), np.empty(0, dtype=np.int32 if n < 2**31 else np.int64)
    symmetric = bool(symmetric)
    if symmetric:
        h_tree = np.ascontiguousarray(h[tree.order])
        h2_tree = support_sq(h_tree)
        hmax = node_hmax_kernel(
            h_tree, tree.node_first_child, tree.node_start, tree.node_count, tree.node_parent
        )
        del h_tree  # the walk needs only the squared thresholds (peak memory)
    else:
        # a gather search reads only the targets' own thresholds: O(targets), not O(N)
        h2_tree = np.zeros(n)
        h2_tree[tgt] = support_sq(np.ascontiguousarray(h[tree.order[tgt]]))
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
    cstart = chunk_bounds(sstart, gstart, chunk_targets)
    nch = cstart.shape[0] - 1
    ct = gstart[sstart[cstart]]  # first target of every chunk, and nt
    key = "symmetric" if symmetric else "gather"
    est = est_cache[key]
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
    parallel = work >= parallel_min and nch > 1 and numba.get_num_threads() > 1
    run = nw_chunks_parallel if parallel else nw_chunks_serial
    bc, be = node_boxes(tree)
    geo = (
        h2_tree,
        hmax,
        tree.pos,
        bc,
        be,
        tree.node_first_child,
        tree.node_next,
        tree.node_start,
        tree.node_count,
        tree.order,
        axis_periods(tree),
        abs_slack(tree),
    )
    job = nw_job(cstart, sstart, gstart, tgt, symmetric, True, row_est, geo)
    run(np.arange(nch, dtype=np.int64), job, buf, cbase, ccap, tbeg, tcnt, cneed)
    over = np.flatnonzero(cneed > ccap)
    est_next = int(1.25 * float(cneed.sum()) / nt) + 8
    if over.size == 0 and _is_identity(rows):
        # targets given in tree order (the SPH schemes pass them so): the rows already lie in output order in
        # the staging buffer, so it is compacted in place and shrunk (realloc) instead of copied to a new
        # array -- the lists' peak memory is one copy, not two
        est_cache[key] = est_next
        offsets = csr_compact_in_place(tbeg, tcnt, buf)
        buf.resize((int(offsets[-1]),), refcheck=False)
        return offsets, buf
    if over.size:
        # repeat the chunks that did not fit into a second buffer of exactly the needed size
        base2 = np.zeros(nch, dtype=np.int64)
        base2[over] = np.concatenate(([0], np.cumsum(cneed[over])[:-1]))
        cap2 = np.zeros(nch, dtype=np.int64)
        cap2[over] = cneed[over]
        buf2 = np.empty(int(cneed[over].sum()), dtype=stage)
        run(over.astype(np.int64), job, buf2, base2, cap2, tbeg, tcnt, cneed)
        for ch in over:
            tbeg[ct[ch] : ct[ch + 1]] += buf.shape[0]
        logger.debug(
            "neighbours_within: %d of %d chunks repeated (estimate %d)", over.size, nch, est
        )
    else:
        buf2 = buf[:0]
    est_cache[key] = est_next
    assemble = csr_assemble_parallel if parallel else csr_assemble_serial
    return assemble(rows, tbeg, tcnt, buf, buf2)
