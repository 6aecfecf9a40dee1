"""The command's heap setting: taken on glibc, fewer page faults for it, a no-op elsewhere
(src/htc_plan/heap.py)."""

from __future__ import annotations

import platform
import subprocess
import sys

import pytest

from htc_plan import heap


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="the thresholds are glibc's")
def test_glibc_takes_the_thresholds():
    """In a fresh process (this one's allocator left as it is): mallopt says it took the value,
    and a large array allocated, freed and allocated again still works."""
    code = ("from htc_plan.heap import keep_heap; import numpy as np; assert keep_heap();"
            "a = np.ones(2**24); del a; b = np.ones(2**24); assert b.sum() == 2**24")
    subprocess.run([sys.executable, "-c", code], check=True)


LOOP = """
import resource, sys
import numpy as np
if sys.argv[1] == "kept":
    from htc_plan.heap import keep_heap
    assert keep_heap()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(40):  # arrays of 16 MB made and freed, as a solver's iterations make them
    a = np.ones(2_000_000)
    b = a * 2.0
    del a, b
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="the thresholds are glibc's")
def test_the_kept_heap_does_not_fault_its_pages_in_again():
    """What the setting is for: 40 rounds of 16 MB arrays fault ~4,000 pages each round by
    glibc's defaults (each a mapping of its own, or the heap's top given back), and once in all
    with the heap kept (page faults counted by the kernel, not timed)."""
    def faults(mode: str) -> int:
        out = subprocess.run([sys.executable, "-c", LOOP, mode], capture_output=True, text=True, check=True)
        return int(out.stdout)

    kept, default = faults("kept"), faults("default")
    assert kept < 4_000 < 10_000 < default, (kept, default)


def test_elsewhere_nothing_is_set(monkeypatch):
    """A C library without mallopt (macOS's, musl's where it lacks it): False, no exception."""
    monkeypatch.setattr(heap.ctypes, "CDLL", lambda name: object())
    assert heap.keep_heap() is False
