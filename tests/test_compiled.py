"""Compiled stage functions: cached by structure, equal to casadi's own evaluation, optional."""

import json
import shutil

import casadi as ca
import numpy as np
import pytest

from htc_plan.model.machine import default_machine
from htc_plan.optimal import compiled, declaration, spline

needs_cc = pytest.mark.skipif(compiled._compiler() is None, reason="no C compiler")


def stage():
    return spline.stage_casadi()[0]


@needs_cc
def test_compiled_once_then_loaded_and_equal(tmp_path, monkeypatch):
    monkeypatch.setenv("HTC_PLAN_CACHE", str(tmp_path))
    fn = stage()
    fast = compiled.compiled(fn)
    libs = list(tmp_path.glob("*.so"))
    assert len(libs) == 1 and fast.is_a("External")
    again = compiled.compiled(fn)  # the same structure: the same library, not rebuilt
    assert list(tmp_path.glob("*.so")) == libs and again.is_a("External")
    rng = np.random.default_rng(2)
    args = [rng.normal(size=fn.nnz_in(i)) for i in range(fn.n_in())]
    for a, b in zip(fn(*args), fast(*args), strict=True):
        assert np.allclose(np.array(a), np.array(b), rtol=1e-12, atol=1e-12)


@pytest.mark.slow
@needs_cc
def test_stage_functions_are_built_once_then_loaded_without_building(tmp_path, monkeypatch):
    monkeypatch.setenv("HTC_PLAN_CACHE", str(tmp_path))
    terms = declaration.Terms((1.0, 2.0, 3.0), 1e-5)
    first = spline.stage_functions(default_machine(), 10, 0.0371, terms)
    assert len(list(tmp_path.glob("*.so"))) == 2  # full and trial: machine, grid and weights are data

    def no_build(*args):
        raise AssertionError("built although its library is in the cache")

    monkeypatch.setattr(spline, "stage_casadi", no_build)
    again = spline.stage_functions(default_machine(), 12, 0.05, declaration.Terms((1.0, 1.0, 1.0), 1e-6))
    assert len(list(tmp_path.glob("*.so"))) == 2
    z = np.random.default_rng(3).normal(size=first.trial.inputs[0].shape) * 0.1
    p = np.random.default_rng(4).normal(size=first.trial.inputs[1].shape)
    again = spline.stage_functions(default_machine(), 10, 0.0371, terms)
    for a, b in zip(first.trial(z, p), again.trial(z, p), strict=True):
        assert np.array_equal(a, b)


def test_without_a_compiler_casadi_evaluates(tmp_path, monkeypatch):
    monkeypatch.setenv("HTC_PLAN_CACHE", str(tmp_path))
    monkeypatch.setenv("CC", "no-such-compiler")
    monkeypatch.setattr(shutil, "which", lambda name: None)
    fn = stage()
    assert compiled.compiled(fn) is fn and not list(tmp_path.iterdir())
    monkeypatch.undo()
    monkeypatch.setenv("HTC_PLAN_NO_COMPILE", "1")
    assert compiled.compiled(fn) is fn


@needs_cc
def test_a_broken_compiler_falls_back(tmp_path, monkeypatch):
    monkeypatch.setenv("HTC_PLAN_CACHE", str(tmp_path))
    monkeypatch.setattr(compiled, "FLAGS", ["--no-such-flag"])
    fn = stage()
    assert compiled.compiled(fn) is fn
    assert not list(tmp_path.glob("*.so"))


@pytest.mark.parametrize("threads", ["1", "3"])
@pytest.mark.parametrize("form", ["casadi", pytest.param("compiled", marks=needs_cc)])
def test_buffered_evaluation_equals_mapped_casadi(threads, form, monkeypatch):
    """Stage functions over many intervals, evaluated in place in chunks (on one thread or on
    three; by casadi's virtual machine or as compiled C), equal casadi's map."""
    monkeypatch.setenv("HTC_PLAN_THREADS", threads)
    fn = stage() if form == "casadi" else spline.compiled_stage(declaration.DEFAULT_FEATURES)[0]
    assert fn.is_a("External") == (form == "compiled")
    n = spline.Buffered.CHUNK * 4 + 7
    rng = np.random.default_rng(4)
    args = [rng.normal(size=(n, fn.nnz_in(i))) for i in range(fn.n_in() - 1)]
    k = declaration.data(default_machine(), 0.05, declaration.Terms((1.0, 2.0, 0.5), 1e-6))
    buffered = spline.Buffered(fn, n, [k])
    assert buffered.threads == int(threads)
    got = buffered(*args)
    want = fn.map(n)(*[a.T for a in args], np.tile(k[:, None], (1, n)))
    for g, w in zip(got, want, strict=True):
        assert np.allclose(g, np.array(ca.densify(w)).T, atol=1e-12)


def test_reused_outputs_stay_valid_until_the_next_call_but_one():
    fn = spline.stage_casadi()[1]  # trial: cost, rows
    n = spline.Buffered.CHUNK + 3
    k = declaration.data(default_machine(), 0.05, declaration.Terms((1.0, 2.0, 0.5), 1e-6))
    rng = np.random.default_rng(5)
    a, b = (rng.normal(size=(n, fn.nnz_in(0))) * 0.1 for _ in range(2))
    p = rng.normal(size=(n, fn.nnz_in(1)))
    fresh = spline.Buffered(fn, n, [k])
    want_a, want_b = fresh(a, p), fresh(b, p)
    reused = spline.Buffered(fn, n, [k], reuse=True)
    got_a = reused(a, p)
    got_b = reused(b, p)  # the other set: got_a still holds a's values
    for g, w in zip(got_a + got_b, want_a + want_b, strict=True):
        assert np.array_equal(g, w)
    reused(b, p)  # the next call but one overwrites got_a's arrays
    assert np.array_equal(got_a[1], want_b[1])


def test_reused_outputs_leave_the_optimal_plan_as_it_was(monkeypatch, short_problem):
    """The interior-point method keeps no stage-function result beyond the next call but one:
    with reused outputs its plan is bitwise the plan with fresh copies."""
    from htc_plan.optimal.planner import plan_optimal

    reused = plan_optimal(short_problem)
    fresh_buffers = spline.Buffered

    class Fresh(fresh_buffers):
        def __init__(self, fn, n, constants=None, reuse=False):
            super().__init__(fn, n, constants, reuse=False)

    monkeypatch.setattr(spline, "Buffered", Fresh)
    fresh = plan_optimal(short_problem)
    assert fresh.solver.iterations == reused.solver.iterations
    assert np.array_equal(fresh.joints, reused.joints)


def test_numpy_blas_is_held_to_one_thread_during_a_solve_and_restored_after_and_lapack_keeps_its_threads():
    """In a fresh process, the banded solver's BLAS limit (threadpoolctl) holds numpy's BLAS to
    one thread inside and undoes it after; scipy's LAPACK, loaded at the first factorisation
    (after the first limit is made), keeps its own threads (buffered._blas)."""
    import subprocess
    import sys

    code = ("import json\n"
            "from threadpoolctl import threadpool_info\n"
            "from htc_plan.optimal.buffered import sole_blas_thread\n"
            "def blas():\n"
            "    return {i['filepath']: i['num_threads'] for i in threadpool_info() if i['user_api'] == 'blas'}\n"
            "before = blas()\n"
            "with sole_blas_thread(): pass\n"
            "from htc_plan.optimal.bandsolve import lapack\n"
            "lapack()\n"
            "loaded = blas()\n"
            "with sole_blas_thread():\n"
            "    inside = blas()\n"
            "print(json.dumps([before, loaded, inside, blas()]))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    before, loaded, inside, after = json.loads(out)
    assert before and all(inside[path] == 1 for path in before)  # numpy's, held
    assert after == loaded  # every library restored
    lapack_own = set(loaded) - set(before)
    if not lapack_own:
        pytest.skip("scipy's LAPACK shares numpy's BLAS library here")
    assert all(inside[path] == loaded[path] for path in lapack_own)  # scipy's own OpenBLAS, untouched


def _recorded(monkeypatch) -> list[list[str]]:
    """The compiler command lines compiled.py runs, recorded (and run)."""
    import subprocess

    lines, run = [], subprocess.run

    def recording(cmd, *args, **kwargs):
        lines.append(list(cmd))
        return run(cmd, *args, **kwargs)

    monkeypatch.setattr(subprocess, "run", recording)
    return lines


@pytest.mark.slow
@needs_cc
def test_a_library_is_tuned_for_its_processor_and_kept_for_it_alone(tmp_path, monkeypatch):
    """Built with NATIVE where the processor can be named, under a key naming it: another
    processor (a cache directory shared between machines) gets its own library, and a processor
    that cannot be named gets the portable flags. The tuned build's values are casadi's own, to
    the bit (no fused multiply-adds, no vectorised reordering)."""
    if not compiled.processor():
        pytest.skip("this machine does not name its processor")
    monkeypatch.setenv("HTC_PLAN_CACHE", str(tmp_path))
    lines = _recorded(monkeypatch)
    fn = stage()
    fast = compiled.compiled(fn)
    assert len(lines) == 1 and all(flag in lines[0] for flag in compiled.NATIVE)
    rng = np.random.default_rng(6)
    for _ in range(50):
        args = [rng.normal(size=fn.nnz_in(i)) for i in range(fn.n_in())]
        for a, b in zip(fn(*args), fast(*args), strict=True):
            assert np.array_equal(np.array(a), np.array(b))
    monkeypatch.setattr(compiled, "processor", lambda: "vendor_id : Another\nflags : sse2")
    assert compiled.compiled(fn).is_a("External")
    assert len(list(tmp_path.glob("*.so"))) == 2 and len(lines) == 2
    monkeypatch.setattr(compiled, "processor", lambda: "")
    assert compiled._flags() == compiled.FLAGS


@pytest.mark.slow
@needs_cc
def test_a_compiler_without_the_tuning_flags_builds_the_portable_library(tmp_path, monkeypatch):
    """A compiler that rejects a tuning flag builds the portable library (kept, under the tuned
    key); a failure that is not the flags' (here: the compiler killed) keeps no library, so the
    next run tries again."""
    import subprocess

    monkeypatch.setenv("HTC_PLAN_CACHE", str(tmp_path))
    monkeypatch.setattr(compiled, "processor", lambda: "vendor_id : Some\nflags : sse2")
    monkeypatch.setattr(compiled, "NATIVE", ["--no-such-flag"])
    lines = _recorded(monkeypatch)
    fn = stage()
    fast = compiled.compiled(fn)
    assert fast.is_a("External") and len(list(tmp_path.glob("*.so"))) == 1
    assert "--no-such-flag" in lines[0] and lines[1][1:4] == compiled.FLAGS
    args = [np.random.default_rng(5).normal(size=fn.nnz_in(i)) for i in range(fn.n_in())]
    for a, b in zip(fn(*args), fast(*args), strict=True):
        assert np.allclose(np.array(a), np.array(b), rtol=1e-12, atol=1e-12)

    run = subprocess.run

    def killed(cmd, *args, **kwargs):  # the tuned build killed; the portable one would work
        if "--no-such-flag" in cmd:
            raise subprocess.CalledProcessError(-9, cmd, b"", b"cc: fatal error: Killed signal terminated program")
        return run(cmd, *args, **kwargs)

    monkeypatch.setenv("HTC_PLAN_CACHE", str(tmp_path / "other"))
    monkeypatch.setattr(subprocess, "run", killed)
    assert compiled.compiled(fn) is fn and not list((tmp_path / "other").glob("*.so"))


@pytest.mark.slow
@needs_cc
def test_a_new_build_removes_the_same_functions_unused_libraries(tmp_path, monkeypatch):
    """Building a function removes its other libraries unused for STALE_AFTER_DAYS (an older
    version's, another processor's) and keeps those used since and every other function's; loading
    a library marks it used, at most once a day."""
    import os
    import time

    monkeypatch.setenv("HTC_PLAN_CACHE", str(tmp_path))
    fn = stage()
    now = time.time()

    def aged(name: str, days: float):
        lib = tmp_path / name
        lib.write_bytes(b"not a library")
        os.utime(lib, (now - days * 86400, now - days * 86400))
        return lib

    stale = aged(f"{fn.name()}-0000000000000000aaaa.so", compiled.STALE_AFTER_DAYS + 1)
    recent = aged(f"{fn.name()}-0000000000000000bbbb.so", compiled.STALE_AFTER_DAYS - 1)
    other = aged(f"{fn.name()}x-0000000000000000cccc.so", compiled.STALE_AFTER_DAYS + 1)  # another name
    assert compiled.compiled(fn).is_a("External")
    built = set(tmp_path.glob("*.so")) - {recent, other}
    assert len(built) == 1 and not stale.exists() and recent.exists() and other.exists()

    (lib,) = built
    os.utime(lib, (now - 5 * 86400, now - 5 * 86400))
    assert compiled.compiled(fn).is_a("External")  # loaded, not built: marked used
    assert lib.stat().st_mtime > now - 60 and recent.exists()
    os.utime(lib, (now - 3600, now - 3600))
    compiled.compiled(fn)
    assert abs(lib.stat().st_mtime - (now - 3600)) < 1  # used within the day: left as it is


@pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="fork is POSIX's")
def test_a_forked_child_plans_with_threads_of_its_own():
    """A process that has planned (its evaluation pool running) forks, as multiprocessing does by
    default on Linux: the child plans too, instead of waiting for threads it does not have."""
    import subprocess
    import sys

    code = """
import multiprocessing as mp, os
os.environ["HTC_PLAN_THREADS"] = "2"
import htc_plan
problem = htc_plan.load_problem("problems/paper-verification.toml")
assert htc_plan.solve(problem).success
def child(q):
    q.put(htc_plan.solve(problem).success)
ctx = mp.get_context("fork")
q = ctx.Queue()
p = ctx.Process(target=child, args=(q,))
p.start()
try:
    print(q.get(timeout=30))
except Exception:
    print("no answer in 30 s")
finally:
    p.kill()
"""
    root = __import__("pathlib").Path(__file__).resolve().parent.parent
    done = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True, timeout=90)
    assert done.stdout.strip() == "True", done.stderr[-2000:]
