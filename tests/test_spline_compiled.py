"""The banded solver's stage functions as compiled code (optimal/spline.py, compiled_stage): where a
C compiler is at hand they are compiled, and each set of declared features has a library of its
own, never another's. Stand-ins named as stage_casadi names its functions keep the compiling fast."""

import casadi as ca
import numpy as np
import pytest

from htc_plan.optimal import compiled, declaration, spline

needs_cc = pytest.mark.skipif(compiled._compiler() is None, reason="no C compiler")


def stand_ins(f: declaration.Features) -> tuple[ca.Function, ca.Function]:
    """Small functions of one input whose values tell the features apart, named stage_full and
    stage_trial as stage_casadi's are."""
    z = ca.SX.sym("z", 2)
    tag = 1.0 + 2.0 * f.cone + 4.0 * f.offset + 8.0 * f.motion_costs + 16.0 * f.cabin_limits
    return ca.Function("stage_full", [z], [tag * z]), ca.Function("stage_trial", [z], [tag + z])


@pytest.fixture
def compiling(tmp_path, monkeypatch):
    """A fresh cache, compiling allowed (mutation runs forbid it for the real declaration), and
    the stand-ins in place of stage_casadi."""
    monkeypatch.setenv("HTC_PLAN_CACHE", str(tmp_path))
    monkeypatch.delenv("HTC_PLAN_NO_COMPILE", raising=False)
    monkeypatch.setattr(spline, "stage_casadi", stand_ins)
    return tmp_path


@needs_cc
def test_the_stage_functions_are_compiled_where_a_compiler_is_at_hand(compiling):
    """Both the full and the trial function come back as compiled code (casadi External), loaded
    from their libraries, with the declared functions' values."""
    f = declaration.DEFAULT_FEATURES
    full, trial = spline.compiled_stage(f)
    assert full.is_a("External") and trial.is_a("External")
    assert len(list(compiling.glob("*.so"))) == 2
    z = np.array([0.5, -2.0])
    for fast, declared in zip((full, trial), stand_ins(f), strict=True):
        assert np.array_equal(np.array(fast(z)), np.array(declared(z)))


@needs_cc
def test_each_set_of_features_has_compiled_code_of_its_own(compiling):
    """A problem with a direction cone (Features.cone) declares another stage function than the
    default problem: compiled after it, in the same cache, its full and trial functions are its
    own (not the default's library loaded again), and the default's are loaded unchanged."""
    z = np.array([0.5, -2.0])
    default, cone = declaration.DEFAULT_FEATURES, declaration.Features(cone=True)
    first = spline.compiled_stage(default)
    second = spline.compiled_stage(cone)
    for fast, declared in zip(second, stand_ins(cone), strict=True):
        assert np.array_equal(np.array(fast(z)), np.array(declared(z)))
    assert len(list(compiling.glob("*.so"))) == 4
    for fast, declared in zip(spline.compiled_stage(default), first, strict=True):
        assert np.array_equal(np.array(fast(z)), np.array(declared(z)))
