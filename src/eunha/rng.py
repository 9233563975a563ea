"""Counter-based random numbers: a value for (stream key, particle ID, counter) with no state.

Subgrid models draw their random numbers from the particle ID and the integer time of the step (the counter),
hashed with a stream key (model and seed), so that a draw does not depend on the number of threads, on the
order in which particles are processed, on the MPI domain a particle lives in, or on a restart: the same
particle at the same step always gets the same number (the idea of Salmon et al. 2011's counter-based
generators; the mixing function is SplitMix64, Steele, Lea & Flood 2014, whose output passes BigCrush).

    u = splitmix64(key XOR splitmix64(id XOR splitmix64(counter))) >> 11  * 2^-53      in [0, 1)
"""

from __future__ import annotations

import zlib

import numpy as np
from numba import njit, prange

__all__ = ["uniforms", "stream_key"]


@njit(cache=True, inline="always")
def _splitmix64(z):
    z = z + np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit(cache=True, parallel=True)
def _uniforms(ids, counters, key):
    n = ids.shape[0]
    out = np.empty(n)
    k = np.uint64(key)
    for i in prange(n):
        z = _splitmix64(k ^ _splitmix64(np.uint64(ids[i]) ^ _splitmix64(np.uint64(counters[i]))))
        out[i] = np.float64(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)
    return out


def stream_key(name: str, seed: int) -> int:
    """A 63-bit stream key from a stream's name (e.g. ``"star_formation"``) and the run's seed."""
    return (zlib.crc32(name.encode()) << 31 ^ (int(seed) & 0x7FFFFFFF)) & 0x7FFFFFFFFFFFFFFF


def uniforms(ids, counters, key: int) -> np.ndarray:
    """One uniform number in [0, 1) per particle: a function of (key, ID, counter) only.

    Parameters
    ----------
    ids : particle IDs (non-negative integers).
    counters : one integer per particle (the integer time of the step), or a scalar.
    key : stream key (:func:`stream_key`).
    """
    ids = np.ascontiguousarray(ids, dtype=np.int64)
    counters = np.ascontiguousarray(np.broadcast_to(np.asarray(counters, dtype=np.int64), ids.shape))
    if ids.size and ids.min() < 0:
        raise ValueError("counter-based random numbers need non-negative particle IDs")
    return _uniforms(ids, counters, np.int64(key))
