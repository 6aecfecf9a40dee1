"""casadi functions as compiled C, built once and kept in a cache directory.

The hash of the C source casadi generates for a function (with the compiler, its flags, the
processor it is tuned for, the platform and casadi's version) is the cache key: the same
function loads the library built before, and a changed one is built anew beside it. Where no C
compiler works, or HTC_PLAN_NO_COMPILE is set, the function is returned as it is and casadi's
virtual machine evaluates it (slower, same values).

`compiled_as` skips building the function when its library is there: its key is the source of
the code that declares it (htc_plan's model and optimal packages) with the caller's own key, so
that a command which plans once does not spend ~30 ms building and generating a function only to
find it compiled.

A library is marked as used (its modification time) when it is loaded, at most once a day; when
a function is built anew, any other library of the same function not used for STALE_AFTER_DAYS
is removed (an older htc_plan's, another processor's or compiler's, another machine's in a shared
cache: one still wanted is only built again), so the cache does not grow with every version. A
library that cannot be marked (another user's, in a shared cache) may be removed although used.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import tempfile
import time
from collections.abc import Callable
from functools import cache
from pathlib import Path

import casadi as ca

FLAGS = ["-O2", "-shared", "-fPIC"]
# Tuned for this processor where it can be named (the library is cached for it alone), and kept
# to the portable build's values: no fused multiply-adds, no vectorised reordering, so that a plan
# does not depend on the machine that compiled it (the stage function's 12,000 evaluations of the
# ten-minute sequence 13.9 → 10.3 ms; with both 8.7 ms, at round-off; benchmarks/RESULTS.md)
NATIVE = ["-march=native", "-ffp-contract=off", "-fno-tree-vectorize", "-fno-tree-slp-vectorize"]
COMPILE_TIMEOUT_S = 120
STALE_AFTER_DAYS = 30
_DAY_S = 86400.0


def cache_dir() -> Path:
    """HTC_PLAN_CACHE, else $XDG_CACHE_HOME/htc_plan, else ~/.cache/htc_plan."""
    if os.environ.get("HTC_PLAN_CACHE"):
        return Path(os.environ["HTC_PLAN_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "htc_plan"


def _compiler() -> str | None:
    return shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")


@cache
def processor() -> str:
    """What names this processor's instruction set (Linux: /proc/cpuinfo's model and flags), "" where
    it cannot be told: a library built with NATIVE is kept for that processor only."""
    try:
        text = Path("/proc/cpuinfo").read_text(encoding="utf-8", errors="replace")
    except OSError:
        return ""
    wanted = ("vendor_id", "model name", "flags", "features", "cpu implementer", "cpu variant", "cpu part",
              "cpu architecture")
    lines = text.split("\n\n", 1)[0].splitlines()  # the first processor's
    return "\n".join(ln for ln in lines if ln.split(":", 1)[0].strip().lower() in wanted)


def _flags() -> list[str]:
    """The compiler's flags: FLAGS, with NATIVE where the processor can be named (its key says so)."""
    return [*FLAGS, *NATIVE] if processor() else list(FLAGS)


def _key(cc: str, *parts: str) -> str:
    return hashlib.sha256("\n".join([*parts, cc, *_flags(), processor(), platform.machine(),
                                      ca.__version__]).encode()).hexdigest()


def compiled(fn: ca.Function) -> ca.Function:
    """fn as an external function from compiled C (cached, keyed by the C source casadi generates
    for it), or fn itself when that is not possible."""
    return compiled_as(fn.name(), _source(fn), lambda: fn)


@cache
def _declaring_source() -> str:
    """The hash of the source of htc_plan's model and optimal packages, which declare the functions,
    and of htc_plan's version (for an installation without its .py files)."""
    from ..version import __version__

    root = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256(__version__.encode())
    for path in sorted([*root.glob("model/*.py"), *root.glob("optimal/*.py")]):
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


def compiled_as(name: str, key: str, build: Callable[[], ca.Function]) -> ca.Function:
    """The function `build()` would return (named name; key: whatever else it depends on), as
    compiled C: loaded without calling build when its library is in the cache, else built,
    compiled and kept; build() itself where compiling is not possible."""
    cc = None if os.environ.get("HTC_PLAN_NO_COMPILE") else _compiler()
    if cc is None:
        return build()
    lib = cache_dir() / f"{name}-{_key(cc, _declaring_source(), name, key)[:20]}.so"
    if lib.exists():
        try:
            loaded = ca.external(name, str(lib))
            _mark_used(lib)
            return loaded
        except RuntimeError:  # unreadable or from elsewhere: build it again below
            pass
    import subprocess  # only to build

    fn = build()
    try:
        _build(cc, _source(fn), lib)
        loaded = ca.external(name, str(lib))
    except (OSError, RuntimeError, subprocess.SubprocessError):
        return fn
    _prune(lib, name)
    return loaded


def _mark_used(lib: Path) -> None:
    """Set lib's modification time to now where it is more than a day old (its last use, as far
    as pruning is concerned); a cache that cannot be written is left as it is."""
    try:
        if os.stat(lib).st_mtime < time.time() - _DAY_S:
            os.utime(lib)
    except OSError:
        pass


def _prune(kept: Path, name: str) -> None:
    """Remove the cached libraries of the function name, other than kept, unused (unmodified) for
    STALE_AFTER_DAYS days."""
    oldest = time.time() - STALE_AFTER_DAYS * _DAY_S
    for other in kept.parent.glob(f"{name}-*.so"):
        try:
            if other != kept and other.stat().st_mtime < oldest:
                other.unlink()
        except OSError:  # removed meanwhile, or not ours to remove
            pass


def _source(fn: ca.Function) -> str:
    gen = ca.CodeGenerator(fn.name(), {"with_header": False})
    gen.add(fn)
    return gen.dump()


def _build(cc: str, source: str, lib: Path) -> None:
    """Compile source into lib, atomically (a concurrent run sees the whole library or none)."""
    import subprocess

    lib.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
        src, out = Path(tmp) / "stage.c", Path(tmp) / lib.name
        src.write_text(source)

        def compile_with(flags: list[str]) -> None:
            subprocess.run([cc, *flags, str(src), "-o", str(out), "-lm"], check=True, capture_output=True,
                           timeout=COMPILE_TIMEOUT_S)

        flags = _flags()
        try:
            compile_with(flags)
        except subprocess.CalledProcessError as exc:
            said = exc.stderr.decode(errors="replace") if isinstance(exc.stderr, bytes) else str(exc.stderr)
            if flags == FLAGS or not any(flag.lstrip("-").split("=")[0] in said for flag in NATIVE):
                raise  # not the tuning flags' fault (a failure that may pass next time: no portable library kept)
            # a compiler that does not know NATIVE: the portable build, under the same key (the
            # same values, only not tuned)
            compile_with(FLAGS)
        os.replace(out, lib)
