"""casadi functions as compiled C, built once and kept in a cache directory.

The hash of the C source casadi generates for a function (with the compiler, its flags, the
platform and casadi's version) is the cache key: the same function loads the library built
before, and a changed one is built anew beside it. Where no C compiler works, or HTC_PLAN_NO_COMPILE is set, the
function is returned as it is and casadi's virtual machine evaluates it (slower, same values).
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

FLAGS = ["-O2", "-shared", "-fPIC"]
COMPILE_TIMEOUT_S = 120


def cache_dir() -> Path:
    """HTC_PLAN_CACHE, else $XDG_CACHE_HOME/htc_plan, else ~/.cache/htc_plan."""
    if os.environ.get("HTC_PLAN_CACHE"):
        return Path(os.environ["HTC_PLAN_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "htc_plan"


def _compiler() -> str | None:
    return shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")


def compiled(fn: ca.Function) -> ca.Function:
    """fn as an external function from compiled C (cached), or fn itself when that is not possible."""
    if os.environ.get("HTC_PLAN_NO_COMPILE"):
        return fn
    cc = _compiler()
    if cc is None:
        return fn
    name = fn.name()
    gen = ca.CodeGenerator(name, {"with_header": False})
    gen.add(fn)
    source = gen.dump()
    key = hashlib.sha256("\n".join([source, cc, *FLAGS, platform.machine(), ca.__version__]).encode()).hexdigest()
    lib = cache_dir() / f"{name}-{key[:20]}.so"
    try:
        if not lib.exists():
            _build(cc, source, lib)
        return ca.external(name, str(lib))
    except (OSError, RuntimeError, subprocess.SubprocessError):
        return fn


def _build(cc: str, source: str, lib: Path) -> None:
    """Compile source into lib, atomically (a concurrent run sees the whole library or none)."""
    lib.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
        src, out = Path(tmp) / "stage.c", Path(tmp) / lib.name
        src.write_text(source)
        subprocess.run([cc, *FLAGS, str(src), "-o", str(out), "-lm"], check=True, capture_output=True,
                       timeout=COMPILE_TIMEOUT_S)
        os.replace(out, lib)
