"""Exact neighbour searches on the oct-sibling tree against scipy's cKDTree and brute force."""

import numba
import numpy as np
import pytest
from scipy.spatial import cKDTree

import eunha.tree
from eunha.tree import build_tree, knn, knn_points, neighbours_within, tree_ordered

# The k-th distance must agree with cKDTree to round-off: both compute sqrt(sum dx^2) in float64.
DIST_RTOL = 1e-12
# Two distances closer than this (relative) are treated as a tie at the k-th neighbour.
TIE_RTOL = 1e-12

SEED = 20240611


def _particles(kind, n, ndim, rng, box):
    """Uniform random, clustered (Plummer blobs) or regular-lattice particle sets in [0, box)."""
    pos = np.zeros((n, 3))
    if kind == "uniform":
        pos[:, :ndim] = rng.random((n, ndim)) * box
    elif kind == "clustered":
        nb = 3
        centres = rng.random((nb, ndim)) * box
        which = rng.integers(0, nb, n)
        # Plummer radii (truncated) in random directions
        a = 0.03 * box
        u = rng.uniform(0.0, 0.95, n)
        r = a / np.sqrt(u ** (-2.0 / 3.0) - 1.0)
        v = rng.standard_normal((n, ndim))
        v /= np.linalg.norm(v, axis=1)[:, None]
        pos[:, :ndim] = centres[which] + r[:, None] * v
    elif kind == "lattice":
        side = round(n ** (1.0 / ndim))
        g = (np.arange(side) + 0.5) * (box / side)
        grids = np.meshgrid(*([g] * ndim), indexing="ij")
        lat = np.stack([q.ravel() for q in grids], axis=1)
        pos = np.zeros((lat.shape[0], 3))
        pos[:, :ndim] = lat
    else:
        raise ValueError(kind)
    return pos


def _wrap(pos, ndim, box):
    out = pos[:, :ndim].copy()
    out = np.mod(out, box)
    out[out >= box] = 0.0
    return out


def _reference_knn(pos, ndim, box, periodic, k, queries=None):
    data = _wrap(pos, ndim, box) if periodic else pos[:, :ndim]
    kd = cKDTree(data, boxsize=box if periodic else None)
    q = data if queries is None else (_wrap(queries, ndim, box) if periodic else queries[:, :ndim])
    d, i = kd.query(q, k)
    return d.reshape(len(q), k), i.reshape(len(q), k)


def _check_knn(dist, idx, dref, iref, k):
    """k-th distances equal; sets equal up to ties at the k-th distance."""
    assert dist.shape == dref.shape and idx.shape == iref.shape
    assert np.all(np.diff(dist, axis=1) >= 0.0)
    np.testing.assert_allclose(dist[:, -1], dref[:, -1], rtol=DIST_RTOL, atol=1e-300)
    np.testing.assert_allclose(dist, dref, rtol=DIST_RTOL, atol=1e-14)
    rk = dref[:, -1:]
    strict = dref < rk * (1.0 - TIE_RTOL)
    for n in range(dist.shape[0]):
        ours = idx[n]
        assert len(set(ours.tolist())) == k, "duplicate neighbour"
        closer_ref = set(iref[n][strict[n]].tolist())
        closer_ours = set(ours[dist[n] < rk[n, 0] * (1.0 - TIE_RTOL)].tolist())
        assert closer_ours == closer_ref
        # the rest of ours are ties at the k-th distance
        rest = dist[n][dist[n] >= rk[n, 0] * (1.0 - TIE_RTOL)]
        np.testing.assert_allclose(rest, rk[n, 0], rtol=TIE_RTOL)


KNN_CASES = [
    (kind, ndim, periodic)
    for kind in ("uniform", "clustered", "lattice")
    for ndim in (1, 2, 3)
    for periodic in (False, True)
]


@pytest.mark.parametrize("kind,ndim,periodic", KNN_CASES)
def test_knn_against_ckdtree(kind, ndim, periodic):
    rng = np.random.default_rng(SEED + 7 * ndim + periodic)
    box = 3.0
    n = {1: 729, 2: 1024, 3: 1000}[ndim]  # perfect powers for the lattices
    pos = _particles(kind, n, ndim, rng, box)
    n = pos.shape[0]
    k = {1: 12, 2: 23, 3: 30}[ndim]  # inside a lattice shell: ties at the k-th distance
    tree = build_tree(pos, ndim=ndim, box=box, periodic=periodic, leaf_size=8)
    dist, idx = knn(tree, k)
    dref, iref = _reference_knn(pos, ndim, box, periodic, k)
    # the particle itself comes first at distance 0
    assert np.all(idx[:, 0] == np.arange(n))
    assert np.all(dist[:, 0] == 0.0)
    _check_knn(dist, idx, dref, iref, k)
    # a subset of targets, in scrambled order with a repeat
    targets = rng.permutation(n)[:50]
    targets[-1] = targets[0]
    d2, i2 = knn(tree, k, targets)
    np.testing.assert_array_equal(d2, dist[targets])
    np.testing.assert_array_equal(i2, idx[targets])


def test_lattice_has_ties():
    """Guard that the lattice cases above really exercise ties at the k-th distance."""
    box, n, k = 3.0, 1000, 30
    pos = _particles("lattice", n, 3, np.random.default_rng(0), box)
    tree = build_tree(pos, box=box, periodic=True)
    dist, _ = knn(tree, k)
    d_all, _ = _reference_knn(pos, 3, box, True, k + 10)
    # in a simple cubic lattice the 28th..33rd neighbours sit at 2 spacings: a 6-fold tie
    assert np.all(np.isclose(d_all[:, k - 1], d_all[:, k], rtol=1e-12))
    np.testing.assert_allclose(dist[:, -1], 2 * box / 10, rtol=DIST_RTOL)


@pytest.mark.parametrize("ndim,periodic", [(1, True), (2, False), (3, True), (3, False)])
def test_knn_points(ndim, periodic):
    rng = np.random.default_rng(SEED + 3)
    box = 2.0
    pos = _particles("clustered", 1200, ndim, rng, box)
    tree = build_tree(pos, ndim=ndim, box=box, periodic=periodic)
    q = np.zeros((300, 3))
    q[:, :ndim] = rng.uniform(-0.5, box + 0.5, (300, ndim))  # some outside the box / the particles
    q[:20] = pos[:20]  # queries at particle positions: nothing excluded
    k = 17
    dist, idx = knn_points(tree, q, k)
    dref, iref = _reference_knn(pos, ndim, box, periodic, k, queries=q)
    _check_knn(dist, idx, dref, iref, k)
    assert np.all(dist[:20, 0] == 0.0)


def test_knn_degenerate():
    rng = np.random.default_rng(SEED)
    # N = 1
    t = build_tree(np.array([[0.1, 0.2, 0.3]]))
    d, i = knn(t, 1)
    assert d.tolist() == [[0.0]] and i.tolist() == [[0]]
    with pytest.raises(ValueError):
        knn(t, 2)
    # exact duplicates: many particles at one position, the target itself still comes first
    pos = rng.random((300, 3))
    pos[:40] = pos[0]
    t = build_tree(pos, leaf_size=4)
    d, i = knn(t, 16)
    assert np.all(i[:, 0] == np.arange(300))
    assert np.all(d[:40] == 0.0)
    assert np.all(np.isin(i[:40], np.arange(40)))
    dref, iref = _reference_knn(pos, 3, 1.0, False, 16)
    _check_knn(d[40:], i[40:], dref[40:], iref[40:], 16)
    # all particles in a tiny region far from the origin
    pos = 1e3 + 1e-7 * rng.random((400, 3))
    t = build_tree(pos)
    d, i = knn(t, 10)
    # reference on shifted copies (the shift is exact, so are the differences)
    dref, iref = _reference_knn(pos - 1e3, 3, 1.0, False, 10)
    _check_knn(d, i, dref, iref, 10)
    # k = N: everything
    pos = rng.random((20, 3))
    t = build_tree(pos, periodic=True, box=1.0)
    d, i = knn(t, 20)
    assert np.all(np.sort(i, axis=1) == np.arange(20))


def _brute_within(pos, ndim, box, periodic, h, symmetric):
    d = pos[:, None, :ndim] - pos[None, :, :ndim]
    if periodic:
        d = np.where(d > 0.5 * box, d - box, np.where(d < -0.5 * box, d + box, d))
    r = np.sqrt((d**2).sum(-1))
    hh = np.maximum(h[:, None], h[None, :]) if symmetric else h[:, None]
    return (r < hh) | np.eye(len(h), dtype=bool)


@pytest.mark.parametrize("ndim", [1, 2, 3])
@pytest.mark.parametrize("periodic", [False, True])
def test_neighbours_within_brute_force(ndim, periodic):
    rng = np.random.default_rng(SEED + ndim)
    box = 1.0
    n = 600
    pos = _particles("clustered", n, ndim, rng, box)
    tree = build_tree(pos, ndim=ndim, box=box, periodic=periodic)
    # wrapped positions as the tree sees them (what the distances are computed from)
    pw = np.empty_like(tree.pos)
    pw[tree.order] = tree.pos
    # smoothing lengths from the exact kNN, scattered by a factor 2 so gather != scatter
    dist, _ = knn(tree, 8 * ndim)
    h = dist[:, -1] * rng.uniform(0.5, 2.0, n)
    targets = rng.permutation(n)[:200]
    for symmetric in (True, False):
        ref = _brute_within(pw, ndim, box, periodic, h, symmetric)
        off, ind = neighbours_within(tree, h, symmetric=symmetric)
        assert off.dtype == np.int64 and ind.dtype == np.int32 and off.shape == (n + 1,)  # int32 below 2^31
        for t in range(n):
            np.testing.assert_array_equal(ind[off[t] : off[t + 1]], np.flatnonzero(ref[t]))
        off2, ind2 = neighbours_within(tree, h, targets=targets, symmetric=symmetric)
        for q, t in enumerate(targets):
            np.testing.assert_array_equal(ind2[off2[q] : off2[q + 1]], np.flatnonzero(ref[t]))
    # symmetric lists really are symmetric, and contain more than the gather ones
    off, ind = neighbours_within(tree, h, symmetric=True)
    offg, _ = neighbours_within(tree, h, symmetric=False)
    assert off[-1] > offg[-1]
    pairs = {(t, j) for t in range(n) for j in ind[off[t] : off[t + 1]]}
    assert all((j, t) in pairs for (t, j) in pairs)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 numba threads")
@pytest.mark.parametrize("force_parallel", [False, True])
def test_thread_count_invariance(monkeypatch, force_parallel):
    """Identical results for 1 and 2 threads, on the serial small-call paths and (forced) on the
    parallel ones, including a target subset and the gather mode."""
    if force_parallel:
        monkeypatch.setattr(eunha.tree, "_NW_PARALLEL_MIN", 0)
        monkeypatch.setattr(eunha.tree, "_KNN_PARALLEL_MIN", 0)
    rng = np.random.default_rng(SEED + 99)
    box = 1.0
    pos = _particles("clustered", 3000, 3, rng, box)
    sub = rng.permutation(3000)[:700]
    old = numba.get_num_threads()
    results = []
    try:
        for nthreads in (1, 2):
            numba.set_num_threads(nthreads)
            tree = build_tree(pos, box=box, periodic=True)
            d, i = knn(tree, 32)
            dp, ip = knn_points(tree, pos[:100] + 0.001, 20)
            off, ind = neighbours_within(tree, d[:, -1], symmetric=True)
            offs, inds = neighbours_within(tree, d[:, -1], targets=sub, symmetric=True)
            offg, indg = neighbours_within(tree, d[:, -1], targets=sub, symmetric=False)
            results.append((d, i, dp, ip, off, ind, offs, inds, offg, indg))
    finally:
        numba.set_num_threads(old)
    for a, b in zip(results[0], results[1]):
        np.testing.assert_array_equal(a, b)


def _check_lists(off, ind, ref, targets):
    assert off.dtype == np.int64 and ind.dtype == np.int32
    assert off.shape == (len(targets) + 1,) and off[0] == 0 and off[-1] == ind.shape[0]
    for q, t in enumerate(targets):
        np.testing.assert_array_equal(ind[off[q] : off[q + 1]], np.flatnonzero(ref[t]))


@pytest.mark.parametrize("storage", ["tree_order", "shuffled"])
@pytest.mark.parametrize("n", [50, 1500])
def test_neighbours_within_storage_order(storage, n):
    """Rows are sorted ascending whether the particles are stored in tree order (the candidates
    then come ascending and are not sorted) or shuffled (insertion sort for short candidate lists,
    radix sort for long ones); zero radii keep only the particle itself (gather)."""
    rng = np.random.default_rng(SEED + n)
    box = 1.0
    pos = _particles("uniform", n, 3, rng, box)
    order = build_tree(pos, box=box, periodic=True).order
    pos = pos[order] if storage == "tree_order" else pos[rng.permutation(n)]
    tree = build_tree(pos, box=box, periodic=True)
    if storage == "tree_order":
        assert np.array_equal(tree.order, np.arange(n))
    pw = np.empty_like(tree.pos)
    pw[tree.order] = tree.pos
    h = knn(tree, 20)[0][:, -1] * rng.uniform(0.7, 1.5, n)
    h[:5] = 0.0
    targets = np.arange(n)
    for symmetric in (True, False):
        ref = _brute_within(pw, 3, box, True, h, symmetric)
        off, ind = neighbours_within(tree, h, symmetric=symmetric)
        _check_lists(off, ind, ref, targets)
    off, ind = neighbours_within(tree, h, symmetric=False)
    assert all(off[t + 1] - off[t] == 1 and ind[off[t]] == t for t in range(5))


@pytest.mark.parametrize("ndim", [1, 3])
def test_neighbours_within_knn_radius(ndim):
    """With h straight from knn the k-th neighbour sits at r = h exactly: the gather list holds the
    particle and its k - 2 nearest (no ties in a uniform set), and the symmetric lists are the
    brute-force r < max(h_i, h_j) ones (r computed as knn reports it, no rounding slack)."""
    rng = np.random.default_rng(SEED + 11 * ndim)
    n, k, box = 800, 12 * ndim, 1.0
    pos = _particles("uniform", n, ndim, rng, box)
    tree = build_tree(pos, ndim=ndim, box=box, periodic=True)
    dist, idx = knn(tree, k)
    h = dist[:, -1]
    offg, indg = neighbours_within(tree, h, symmetric=False)
    assert np.all(np.diff(offg) == k - 1)
    for t in range(n):
        np.testing.assert_array_equal(indg[offg[t] : offg[t + 1]], np.sort(idx[t, : k - 1]))
    pw = np.empty_like(tree.pos)
    pw[tree.order] = tree.pos
    _check_lists(
        *neighbours_within(tree, h), _brute_within(pw, ndim, box, True, h, True), np.arange(n)
    )


def test_neighbours_within_targets_and_repeats(monkeypatch):
    """Scrambled targets with repeats, an empty target list, and chunks whose output slice is too
    small (forced by a one-slot estimate: they are repeated into a second buffer) all give the
    reference lists."""
    rng = np.random.default_rng(SEED + 5)
    n, box = 2000, 1.0
    pos = _particles("clustered", n, 3, rng, box)
    tree = build_tree(pos, box=box, periodic=False)
    h = knn(tree, 40)[0][:, -1] * rng.uniform(0.6, 1.6, n)
    ref = _brute_within(pos, 3, box, False, h, True)
    targets = rng.integers(0, n, 900)  # scrambled, with repeats
    off0, ind0 = neighbours_within(tree, h, targets=targets)
    _check_lists(off0, ind0, ref, targets)
    off, ind = neighbours_within(tree, h, targets=np.empty(0, dtype=np.int64))
    assert off.tolist() == [0] and ind.shape == (0,)
    monkeypatch.setattr(eunha.tree, "NW_CHUNK_TARGETS", 64)
    monkeypatch.setitem(eunha.tree._nw_est, "symmetric", 1)
    off1, ind1 = neighbours_within(tree, h, targets=targets)
    np.testing.assert_array_equal(off1, off0)
    np.testing.assert_array_equal(ind1, ind0)
    with pytest.raises(IndexError):
        neighbours_within(tree, h, targets=[n])
    # a sparse subset (mostly one target per super-group: rows sorted one by one)
    sparse = rng.permutation(n)[:40]
    for symmetric in (True, False):
        refs = _brute_within(pos, 3, box, False, h, symmetric)
        _check_lists(*neighbours_within(tree, h, targets=sparse, symmetric=symmetric), refs, sparse)


def test_neighbours_within_tree_ordered_targets_compact_in_place(monkeypatch):
    """Targets in tree order (the SPH schemes' order) take the in-place compaction path: the same rows as for
    the same targets in any other order, for all or a subset of the particles, and with chunks that overflow
    their slots (then the copying path)."""
    rng = np.random.default_rng(SEED + 9)
    n, box = 3000, 1.0
    pos = _particles("uniform", n, 3, rng, box)
    tree = build_tree(pos, box=box, periodic=True)
    h = knn(tree, 40)[0][:, -1] * rng.uniform(0.9, 1.1, n)
    for subset in (np.arange(n), np.sort(rng.permutation(n)[:1100])):
        ordered = tree_ordered(tree, subset)
        assert sorted(ordered.tolist()) == subset.tolist()
        for symmetric in (True, False):
            ref = _brute_within(pos, 3, box, True, h, symmetric)
            neighbours_within(tree, h, targets=ordered, symmetric=symmetric)  # sets the slot estimate
            off, ind = neighbours_within(tree, h, targets=ordered, symmetric=symmetric)
            assert ind.base is None and ind.shape == (off[-1],)  # compacted and shrunk in place (numpy-owned)
            _check_lists(off, ind, ref, ordered)
            off_s, ind_s = neighbours_within(tree, h, targets=subset, symmetric=symmetric)
            rows = {int(t): ind_s[off_s[r]:off_s[r + 1]].tolist() for r, t in enumerate(subset)}
            assert all(ind[off[r]:off[r + 1]].tolist() == rows[int(t)] for r, t in enumerate(ordered))
    monkeypatch.setattr(eunha.tree, "NW_CHUNK_TARGETS", 64)
    monkeypatch.setitem(eunha.tree._nw_est, "symmetric", 1)
    ordered = tree_ordered(tree, np.arange(n))
    _check_lists(*neighbours_within(tree, h, targets=ordered), _brute_within(pos, 3, box, True, h, True), ordered)


@pytest.mark.parametrize("periodic", [True, False])
@pytest.mark.parametrize("n,k", [(40, 40), (40, 31), (41, 7), (500, 12)])
def test_knn_line(periodic, n, k):
    """1D kNN by the merge of monotone runs (tree.pos is sorted by x in 1D): particles crowded at
    both ends of the box (neighbours across the periodic boundary, both ways) plus uniform ones,
    exact duplicates, k up to N (pair distances up to half the box: both branches of the minimum
    image on both sides)."""
    rng = np.random.default_rng(SEED + n + k)
    box = 2.0
    pos = np.zeros((n, 3))
    third = n // 3
    pos[:third, 0] = rng.uniform(0.0, 0.1, third)
    pos[third : 2 * third, 0] = rng.uniform(1.85, 2.0, third)
    pos[2 * third :, 0] = rng.uniform(0.0, box, n - 2 * third)  # pair distances up to L/2
    pos[1, 0] = pos[0, 0]  # exact duplicate
    tree = build_tree(pos, ndim=1, box=box, periodic=periodic)
    assert np.all(np.diff(tree.pos[:, 0]) >= 0.0)
    dist, idx = knn(tree, k)
    dref, iref = _reference_knn(pos, 1, box, periodic, k)
    assert np.all(idx[:, 0] == np.arange(n))
    _check_knn(dist[2:], idx[2:], dref[2:], iref[2:], k)  # rows 0, 1: a tie at distance 0
    assert np.all(dist[:2, :2] == 0.0) and set(idx[0, :2]) == {0, 1} == set(idx[1, :2])
    targets = rng.permutation(n)[: n // 2]
    d2, i2 = knn(tree, k, targets)
    np.testing.assert_array_equal(d2, dist[targets])
    np.testing.assert_array_equal(i2, idx[targets])


@pytest.mark.parametrize("ndim", [1, 2, 3])
def test_knn_dist_cols_are_the_last_columns(ndim):
    """knn(..., dist_cols=c) returns exactly the last c distance columns and the same indices."""
    rng = np.random.default_rng(SEED + 7)
    n = 3000
    pos = _particles("uniform", n, ndim, rng, 1.0)
    tree = build_tree(pos, ndim=ndim, box=1.0, periodic=True)
    k = {1: 5, 2: 17, 3: 33}[ndim]
    targets = rng.choice(n, 700, replace=False)
    d_full, i_full = knn(tree, k, targets)
    d_last, i_last = knn(tree, k, targets, dist_cols=3)
    assert d_last.shape == (700, 3)
    np.testing.assert_array_equal(d_last, d_full[:, k - 3:])
    np.testing.assert_array_equal(i_last, i_full)
    with pytest.raises(ValueError, match="dist_cols"):
        knn(tree, k, targets, dist_cols=k + 1)


@pytest.mark.parametrize("periodic", [True, False])
def test_refitted_tree_searches_are_exact(periodic):
    """A tree refitted to moved particles (some across the periodic boundary) gives the kNN distances and the
    neighbour sets of a tree built afresh at the new positions."""
    rng = np.random.default_rng(SEED + 8)
    n = 20000
    pos = rng.random((n, 3))
    box = 1.0 if periodic else None
    tree = build_tree(pos, ndim=3, box=box, periodic=periodic)
    moved = pos + 0.03 * rng.standard_normal(pos.shape)
    if periodic:
        moved %= 1.0
    refit = eunha.tree.refit_tree(tree, moved)
    fresh = build_tree(moved, ndim=3, box=box, periodic=periodic)
    d_r, _ = knn(refit, 33)
    d_f, _ = knn(fresh, 33)
    np.testing.assert_array_equal(d_r, d_f)
    h = d_f[:, 31].copy()
    o_r, n_r = neighbours_within(refit, h, np.arange(n), symmetric=True)
    o_f, n_f = neighbours_within(fresh, h, np.arange(n), symmetric=True)
    np.testing.assert_array_equal(o_r, o_f)
    np.testing.assert_array_equal(n_r, n_f)  # rows are sorted by index: identical lists
    with pytest.raises(ValueError, match="positions for a tree"):
        eunha.tree.refit_tree(tree, moved[:-1])
