"""Banded Cholesky factorisation and solve (LAPACK dpbtrf / dpbtrs, through scipy's wrapper).

Importing the scipy.linalg package costs ~0.15 s, most of it its array-API layer (which imports
numpy.f2py and numpy.testing), against 3 ms for the LAPACK wrapper module itself; a command that
plans one profile in 0.2 s feels that. So the wrapper module `scipy.linalg._flapack` is loaded
from its file alone where that works, and through `scipy.linalg.lapack` otherwise (same functions,
same results: tests/test_bandsolve.py).
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import sys
from functools import lru_cache
from pathlib import Path
from types import ModuleType

import numpy as np


class NotPositiveDefinite(ValueError):
    """The banded matrix has a leading minor that is not positive (dpbtrf's info > 0)."""


def _alone() -> ModuleType:
    """scipy.linalg._flapack loaded from its extension file, without the scipy.linalg package."""
    spec = importlib.util.find_spec("scipy")
    if spec is None or spec.origin is None:
        raise ImportError("scipy is not installed")
    folder = Path(spec.origin).parent / "linalg"
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = folder / f"_flapack{suffix}"
        if path.is_file():
            name = "scipy.linalg._flapack"
            ext = importlib.util.spec_from_file_location(name, path)
            if ext is None or ext.loader is None:
                break
            module = importlib.util.module_from_spec(ext)
            ext.loader.exec_module(module)
            sys.modules.setdefault(name, module)  # scipy.linalg, if imported later, reuses it
            return module
    raise ImportError(f"no _flapack extension in {folder}")


@lru_cache(maxsize=1)
def lapack() -> ModuleType:
    """The module holding dpbtrf and dpbtrs: loaded alone where that works, else scipy.linalg.lapack."""
    if "scipy.linalg" not in sys.modules:
        try:
            module = _alone()
            if hasattr(module, "dpbtrf") and hasattr(module, "dpbtrs"):
                return module
        except (ImportError, OSError):
            pass
    from scipy.linalg import lapack as module

    return module


def cholesky(ab: np.ndarray, overwrite: bool = False) -> np.ndarray:
    """The upper Cholesky factor U (UᵀU = A) of the symmetric positive definite A in upper banded
    storage ab (u + 1, n), in the same storage; raises NotPositiveDefinite where A is not. With
    overwrite, a Fortran-ordered float ab is factorised in place (no copy; its contents are lost)."""
    c, info = lapack().dpbtrf(np.asarray(ab, dtype=float), lower=0, overwrite_ab=int(overwrite))
    if info > 0:
        raise NotPositiveDefinite(f"leading minor {info} is not positive definite")
    if info < 0:
        raise ValueError(f"dpbtrf: illegal value in argument {-info}")
    return c


def solve(c: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with A x = b, from the upper banded Cholesky factor c of A (cholesky)."""
    x, info = lapack().dpbtrs(c, np.asarray(b, dtype=float), lower=0)
    if info != 0:
        raise ValueError(f"dpbtrs: illegal value in argument {-info}")
    return x
