"""A casadi function of one interval, evaluated over many intervals in place on numpy arrays."""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from contextlib import AbstractContextManager
from functools import cache

import casadi as ca
import numpy as np


def evaluation_threads() -> int:
    """Threads that evaluate a Buffered function's chunks: HTC_PLAN_THREADS, else the cores this
    process may use, at most 4 (the studies' single-threaded workers set 1: one plan per core)."""
    try:
        return max(1, int(os.environ["HTC_PLAN_THREADS"]))
    except (KeyError, ValueError):
        return max(1, min(4, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1))


def sole_blas_thread() -> AbstractContextManager:
    """numpy's BLAS limited to one thread, and restored after (threadpoolctl): the interior-point
    method's numpy BLAS calls are small (dot products), and OpenBLAS's idle threads spin for a
    while after each one, taking the cores from the evaluation threads (the ten-minute sequence's
    solve 1.80 → 1.62 s, median of four runs each, on two cores). The libraries are found once a
    process (_blas): finding them reads the process's maps, 0.7 ms a call, as much as a
    follower's whole tracking solve."""
    return _blas().limit(limits=1, user_api="blas")


@cache
def _blas():  # noqa: ANN202 - threadpoolctl's ThreadpoolController
    """The BLAS libraries of this process when its first solve starts: numpy's. scipy's LAPACK
    (the banded Cholesky's, with an OpenBLAS of its own) is loaded at the first factorisation,
    after it, and keeps its threads: held to one too, the verification plan took 3.4 % longer
    as a whole command (248.7 against 240.5 ms, interleaved) and the ten-minute sequence no less
    (benchmarks/RESULTS.md). Where the host
    process loaded scipy's LAPACK before, it is held too (the same plans, a little slower)."""
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


_POOL: dict[int, ThreadPoolExecutor] = {}
if hasattr(os, "register_at_fork"):  # a forked child has none of the parent's threads: a pool of its own
    os.register_at_fork(after_in_child=_POOL.clear)


def _pool(threads: int) -> ThreadPoolExecutor:
    if threads not in _POOL:
        _POOL[threads] = ThreadPoolExecutor(threads, thread_name_prefix="htc-plan-eval")
    return _POOL[threads]


class Buffered:
    """A casadi function of one interval evaluated over N intervals in place on numpy arrays (no
    conversions): inputs and outputs are (N, size) arrays, row k holding interval k's values;
    trailing inputs given as constants are set once for every interval.

    Mapped in chunks of at most CHUNK intervals, since building a map costs more than linearly in
    its width, as many of equal width for each thread; the chunks are evaluated on `threads`
    threads, the calling one among them (default evaluation_threads(); casadi's compiled and
    virtual-machine evaluation release the GIL, but a cheap function's chunks are faster on one:
    the threads' hand-overs of the GIL cost more than they share). With reuse, a call returns its
    output arrays themselves, valid until the next call but one (two sets alternate), not copies."""

    CHUNK = 500

    def __init__(self, fn: ca.Function, n: int, constants: list[np.ndarray] | None = None,
                 reuse: bool = False, threads: int | None = None) -> None:
        self.inputs = [np.zeros((n, fn.nnz_in(i))) for i in range(fn.n_in())]
        for dst, value in zip(self.inputs[len(self.inputs) - len(constants or []):], constants or [], strict=True):
            dst[...] = value  # the trailing inputs, the same for every interval, set once
        self.reuse = reuse
        sets = 2 if reuse else 1
        # empty: every entry is written by each call (zeroed pages would cost their first write twice)
        self._outputs = [[np.empty((n, fn.nnz_out(i))) for i in range(fn.n_out())] for _ in range(sets)]
        self._turn = 0
        maps: dict[int, ca.Function] = {}
        self._calls: list[list[tuple]] = [[] for _ in range(sets)]
        wanted = max(1, evaluation_threads() if threads is None else threads)
        count = -(-n // self.CHUNK)
        count = -(-count // wanted) * wanted  # as many chunks for each thread
        width = -(-n // count) if n else 1  # equal (1,200 intervals on two threads: 4 of 300, not 500, 500, 200)
        for start in range(0, n, width):
            stop = min(n, start + width)
            width = stop - start
            if width not in maps:
                maps[width] = fn.map(width)
            for outputs, calls in zip(self._outputs, self._calls, strict=True):
                buffer, evaluate = maps[width].buffer()
                for i, a in enumerate(self.inputs):
                    buffer.set_arg(i, memoryview(a[start:stop].reshape(-1)))
                for i, a in enumerate(outputs):
                    buffer.set_res(i, memoryview(a[start:stop].reshape(-1)))
                calls.append((buffer, evaluate))
        self.threads = min(wanted, len(self._calls[0]))

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        for dst, src in zip(self.inputs, args, strict=False):  # the leading inputs; constants stay
            dst[...] = src
        calls, outputs = self._calls[self._turn], self._outputs[self._turn]
        self._turn = (self._turn + 1) % len(self._calls)
        if self.threads > 1:
            parts = [calls[i::self.threads] for i in range(self.threads)]
            others = [_pool(self.threads - 1).submit(_evaluate, part) for part in parts[1:]]
            failed = _evaluate(parts[0])  # this thread evaluates a part too: one hand-over fewer
            failed = any([f.result() for f in others]) or failed  # every part done before any returns
        else:
            failed = _evaluate(calls)
        if failed:
            raise FloatingPointError("stage function evaluation failed")
        return list(outputs) if self.reuse else [a.copy() for a in outputs]


def _evaluate(calls: list[tuple]) -> bool:
    """Evaluate each (buffer, evaluate) pair; True if any failed."""
    failed = False
    for buffer, evaluate in calls:
        evaluate()
        failed |= buffer.ret() != 0
    return failed
