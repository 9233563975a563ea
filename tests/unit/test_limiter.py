"""Saitoh & Makino time-step limiter: wake-ups get exactly the kick of the step they actually take."""

import numpy as np

from eunha.timestep.clock import Clock
from eunha.timestep.limiter import limit_and_wake, wake_up

DT_BASE = 1e-3


def test_woken_particle_gets_the_kick_of_the_shortened_step():
    # one particle with a step of 64 ticks starting at 0, woken at tick 8 with an allowed bin of 2 (4 ticks)
    x0 = np.array([[0.3, -0.2, 0.1]])
    v0 = np.array([[1.0, 2.0, -0.5]])
    a0 = np.array([[0.7, -1.3, 2.1]])
    a1 = np.array([[-0.4, 0.9, 1.5]])
    A0, dA0, dA1 = np.array([2.0]), np.array([0.25]), np.array([0.5])
    ti_begin, ti_end, time_bin = np.array([0]), np.array([64]), np.array([6], dtype=np.int8)
    vel = v0 + a0 * 32 * DT_BASE  # first half kick over the original step
    entropy = A0 + dA0 * 32 * DT_BASE
    pos = x0 + vel * 8 * DT_BASE  # drifted to tick 8 with the old half-step velocity
    wake_up(np.array([0]), np.array([2]), 8, 0.0, DT_BASE, Clock(), pos, vel, a0.copy(), None,
            [(entropy, dA0.copy())], ti_begin, ti_end, time_bin)
    assert ti_end[0] == 12 and time_bin[0] == 2  # first multiple of 4 ticks after tick 8
    # drift to the new end and do the second half kick with the new acceleration
    pos = pos + vel * 4 * DT_BASE
    vel = vel + a1 * 6 * DT_BASE
    entropy = entropy + dA1 * 6 * DT_BASE
    L = 12 * DT_BASE
    np.testing.assert_allclose(vel, v0 + 0.5 * (a0 + a1) * L, rtol=0, atol=1e-15)  # trapezoidal kick over 12 ticks
    np.testing.assert_allclose(pos, x0 + (v0 + a0 * L / 2) * L, rtol=0, atol=1e-15)  # KDK drift over 12 ticks
    np.testing.assert_allclose(entropy, A0 + 0.5 * (dA0 + dA1) * L, rtol=0, atol=1e-15)


def _limit(act, rows, offsets, nb, time_bin, new_bin, n):
    slot, allowed = np.full(n, -1, dtype=np.int32), np.full(n, 127, dtype=np.int8)  # the dtypes of criteria.py
    out = limit_and_wake(act, rows, offsets, nb, time_bin, new_bin, 2, slot, allowed)
    assert np.all(slot == -1) and np.all(allowed == 127)  # the scratch arrays are restored
    return out


def test_limit_and_wake_targets():
    # particles 0 (active, new bin 1) and neighbours 1 (inactive, bin 6) and 2 (inactive, bin 3)
    act, rows = np.array([0]), np.array([0])
    offsets = np.array([0, 3])
    nb = np.array([0, 1, 2], dtype=np.int32)
    time_bin = np.array([5, 6, 3], dtype=np.int8)
    capped, _, _ = _limit(act, rows, offsets, nb, time_bin, np.array([4]), 3)
    assert capped[0] == 4  # 4 <= (neighbour bin 3) + 2: unchanged
    capped, _, _ = _limit(act, rows, offsets, nb, time_bin, np.array([9]), 3)
    assert capped[0] == 5  # bin 9 capped at min neighbour bin (3) + 2
    _, woken, allowed = _limit(act, rows, offsets, nb, time_bin, np.array([1]), 3)
    assert list(woken) == [1] and list(allowed) == [3]  # 6 > 1 + 2 is woken, 3 <= 3 is not


def test_limiter_rows_in_any_order_and_active_chains():
    # active 0, 1, 3 with lists in the order (3, 0, 1): 1's cap comes from 0's capped bin (Gauss-Seidel)
    act = np.array([0, 1, 3])
    list_targets = np.array([3, 0, 1])
    offsets = np.array([0, 2, 4, 6])
    nb = np.array([3, 4, 0, 2, 1, 0], dtype=np.int32)  # 3: {4}; 0: {2}; 1: {0}
    rows = np.argsort(list_targets, kind="stable")
    time_bin = np.array([9, 9, 1, 9, 8, 9], dtype=np.int8)
    capped, woken, allowed = _limit(act, rows, offsets, nb, time_bin, np.array([7, 9, 2]), 6)
    assert list(capped) == [3, 5, 2]  # 0: bin(2) + 2 = 3; 1: 3 + 2 = 5; 3: 2 (its neighbour 4 has 8)
    assert list(woken) == [4] and list(allowed) == [4]  # 4 (bin 8) listed by 3 (new bin 2): allowed 4


def test_limiter_caps_reach_the_end_of_a_chain():
    # active 0..3 in a chain 0-1-2-3 whose end neighbours an inactive particle of bin 0: the caps must reach
    # every link (bins 8, 6, 4, 2), whatever order the lists come in (two in-order passes would stop early)
    act = np.arange(4)
    nb = np.array([0, 1, 1, 0, 2, 2, 1, 3, 3, 2, 4], dtype=np.int32)
    offsets = np.array([0, 2, 5, 8, 11])
    time_bin = np.array([9, 9, 9, 9, 0], dtype=np.int8)
    for order in ([0, 1, 2, 3], [3, 2, 1, 0], [2, 0, 3, 1]):
        perm = np.array(order)  # row r of the permuted lists holds particle perm[r]
        counts = np.diff(offsets)[perm]
        off = np.concatenate(([0], np.cumsum(counts)))
        flat = np.concatenate([nb[offsets[i]:offsets[i + 1]] for i in perm])
        rows = np.argsort(perm, kind="stable")
        capped, woken, _ = _limit(act, rows, off, flat, time_bin, np.full(4, 9), 5)
        assert list(capped) == [8, 6, 4, 2] and woken.size == 0


def test_limiter_wakes_many_neighbours():
    # one active particle (new bin 0) listing 600 inactive ones of bin 5: all are woken with allowed bin 2
    # (more than the wake pass's first buffer of 256, so its growth is exercised too)
    n = 601
    act, rows = np.array([0]), np.array([0])
    nb = np.arange(n, dtype=np.int32)
    offsets = np.array([0, n])
    time_bin = np.full(n, 5, dtype=np.int8)
    capped, woken, allowed = _limit(act, rows, offsets, nb, time_bin, np.array([0]), n)
    assert capped[0] == 0 and woken.tolist() == list(range(1, n)) and np.all(allowed == 2)
