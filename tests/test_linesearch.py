"""The filter line search's bookkeeping and the complementarity measure, on hand-made points:
the filter's violation ceiling, the entry an accepted h-type step leaves, and |s·λ − μ| over both
sides of the bounds (IPOPT's rules: Wächter & Biegler 2006, section 2.3 and eq. 7)."""

from types import SimpleNamespace

import numpy as np
import pytest

from htc_plan.optimal.linesearch import GAMMA_F, GAMMA_THETA, Filter
from htc_plan.optimal.newton import Complementarity


class _Lay:
    """A layout of two free variables, each with one row, whose violation is the row itself."""

    idx = slice(None)

    @staticmethod
    def scatter(per_window):
        return per_window

    @staticmethod
    def violation(d, s_l, s_u):
        return d, np.zeros_like(d)


def _search(theta0: float, trial_rows: np.ndarray, f0: float = 1.0, trial_f: float = 1.0, failing: int = 0):
    """One search from a point whose rows are broken by theta0 (‖r‖₁), along a step on which the
    objective rises (slope > 0: never an f-type step), the trial point's rows trial_rows; the
    first `failing` trials raise FloatingPointError (functions that cannot be evaluated there)."""
    calls = []

    def trial(y, par):
        calls.append(y)
        if len(calls) <= failing:
            raise FloatingPointError("overflow")
        return np.array([trial_f]), trial_rows

    pt = SimpleNamespace(s_l=np.ones(2), s_u=np.ones(2), y=np.zeros(2))
    nt = SimpleNamespace(pt=pt, ev=SimpleNamespace(f=f0, grad=np.array([1.0, 0.0])),
                         r_l=np.array([theta0, 0.0]), r_u=np.zeros(2))
    st = SimpleNamespace(y=np.array([1.0, 0.0]), s_l=np.zeros(2), s_u=np.zeros(2))
    fns = SimpleNamespace(trial=trial)
    flt = Filter()
    return flt, flt.search(fns, _Lay(), None, nt, st, 1.0, 0.1)


@pytest.mark.parametrize("theta0, ceiling", [(0.5, 1e4), (1.0, 1e4), (3.0, 3e4)])
def test_the_filter_ceiling_is_ten_thousand_times_the_first_violation_or_one(theta0, ceiling):
    flt, _ = _search(theta0, np.array([0.1, 0.0]))
    assert flt.theta_max == ceiling


def test_an_h_type_step_that_reduces_the_violation_is_accepted_and_leaves_its_filter_entry():
    """θ 3 → 1 along a rising objective: accepted at the full step, and the filter keeps
    ((1 − γ_θ)·θ₀, f₀ − γ_f·θ₀), the corner no later point may be worse than on both counts."""
    flt, alpha = _search(3.0, np.array([1.0, 0.0]), f0=2.0)
    assert alpha == 1.0
    assert flt.entries == [((1 - GAMMA_THETA) * 3.0, 2.0 - GAMMA_F * 3.0)]


def test_a_trial_beyond_the_ceiling_is_refused_at_every_length():
    """Rows broken by more than 10⁴ times the start's violation, at every trial length: no step,
    though its objective fell by more than the h-type test asks."""
    flt, alpha = _search(1.0, np.array([2e4, 0.0]), trial_f=0.5)
    assert alpha is None and flt.entries == []


def test_a_trial_the_functions_cannot_evaluate_halves_the_step_and_goes_on():
    """The first two trial points overflow: the search steps back to a quarter and accepts there."""
    _, alpha = _search(3.0, np.array([1.0, 0.0]), failing=2)
    assert alpha == 0.25


def test_without_bounds_every_complementarity_measure_is_zero():
    lay = SimpleNamespace(bounds=0, has_l=np.zeros(2, bool), has_u=np.zeros(2, bool))
    pt = SimpleNamespace(s_l=np.ones(2), lam_l=np.zeros(2), s_u=np.ones(2), lam_u=np.zeros(2))
    step = SimpleNamespace(s_l=np.ones(2), lam_l=np.ones(2), s_u=np.ones(2), lam_u=np.ones(2))
    assert Complementarity.mean_after(lay, pt, step, 1.0, 1.0) == 0.0 and Complementarity.off(lay, pt, 1.0) == 0.0
    assert Complementarity.at(lay, pt) == Complementarity(0.0, 0.0)


def test_complementarity_off_takes_both_sides_and_only_the_bounds_that_exist():
    """max |s·λ − μ| over the lower bounds that exist and the upper ones that exist: the lower
    side's 5 here, the variable without bounds (product 100) left out."""
    lay = SimpleNamespace(bounds=3, has_l=np.array([True, False, False]), has_u=np.array([False, True, False]))
    pt = SimpleNamespace(s_l=np.array([6.0, 1.0, 10.0]), lam_l=np.array([1.0, 0.0, 10.0]),
                         s_u=np.array([1.0, 2.0, 10.0]), lam_u=np.array([0.0, 1.0, 10.0]))
    assert Complementarity.off(lay, pt, 1.0) == 5.0
    assert Complementarity.off(lay, SimpleNamespace(**{**vars(pt), "s_l": np.array([1.0, 1.0, 10.0])}), 1.0) == 1.0
