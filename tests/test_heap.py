"""The command's heap setting: taken on glibc, a no-op elsewhere (src/htc_plan/heap.py)."""

from __future__ import annotations

import platform
import subprocess
import sys

import pytest

from htc_plan import heap


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="M_TOP_PAD is glibc's")
def test_glibc_takes_the_top_pad():
    """In a fresh process (this one's allocator left as it is): mallopt says it took the value,
    and a large array allocated, freed and allocated again still works."""
    code = ("from htc_plan.heap import keep_heap; import numpy as np; assert keep_heap();"
            "a = np.ones(2**24); del a; b = np.ones(2**24); assert b.sum() == 2**24")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_elsewhere_nothing_is_set(monkeypatch):
    """A C library without mallopt (macOS's, musl's where it lacks it): False, no exception."""
    monkeypatch.setattr(heap.ctypes, "CDLL", lambda name: object())
    assert heap.keep_heap() is False
