"""eunha.memory: the glibc allocator tuning is applied once, can be switched off, and trimming is harmless."""

import platform

import numpy as np
import pytest

import eunha.memory as memory


@pytest.mark.skipif(platform.system() != "Linux" or platform.libc_ver()[0] != "glibc", reason="glibc only")
def test_tune_allocator_and_trim(monkeypatch):
    monkeypatch.setattr(memory, "_done", False)
    monkeypatch.setenv("EUNHA_MALLOC_TUNING", "0")
    assert memory.tune_allocator() is False  # switched off: nothing set
    monkeypatch.delenv("EUNHA_MALLOC_TUNING")
    assert memory.tune_allocator() is True and memory.tune_allocator() is True  # set once, then a no-op
    a = np.arange(10**6, dtype=np.float64)  # 8 MB: above the threshold, a mapping of its own
    del a
    memory.release_free_memory()
    b = np.ones(1000)
    assert b.sum() == 1000.0  # the heap still works after a trim
