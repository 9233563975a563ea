"""Thread control for numba kernels.

A numba ``parallel=True`` region costs a thread-pool launch: tens of microseconds on an idle machine, but
milliseconds when the other cores are busy (measured here: 3 ms per launch with 2 threads on a loaded 2-core
machine, 1 us with 1 thread).  Steps with few active particles (individual time steps, small 1D runs) would pay
that several times per step, so kernels on small inputs run on one thread.  Every kernel in eunha gives
bitwise-identical results for any thread count (tested), so this changes speed only.
"""

from __future__ import annotations

from contextlib import contextmanager

import numba

__all__ = ["threads_for", "SERIAL_BELOW"]

#: work items (targets x neighbours, or targets) below which a kernel runs on one thread
SERIAL_BELOW = 20_000


@contextmanager
def threads_for(work: int):
    """Run the enclosed numba calls on one thread if ``work`` < :data:`SERIAL_BELOW`."""
    if work >= SERIAL_BELOW:
        yield
        return
    old = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(old)
