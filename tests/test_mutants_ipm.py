"""The interior-point method's exits that a mutation run found untested (benchmarks/mutation.py)."""

import math

import numpy as np
from test_ipm import ST, bounds, functions

from htc_plan.optimal import ipm
from htc_plan.optimal.status import SolverStatus


def test_a_passed_deadline_is_a_time_limit():
    """A deadline already past when the first iteration ends: the time-limit status, the result
    unsuccessful, at the start point's iterate."""
    n = 6
    fns = functions(n, lambda z, q: (z[2] - q[0]) ** 2, lambda z, q: [z[2]])
    res = ipm.solve(fns, np.linspace(-2, 2, n)[:, None], np.zeros(n + 2), *bounds(n, (-1.0, 1.0)), ST, deadline=0.0)
    assert res.status is SolverStatus.TIME_LIMIT and not res.success
    assert res.iterations == 0


def test_an_evaluation_error_reports_no_residuals():
    """Stage functions that fail at the start point: no residual was ever computed, so every one is
    reported infinite (not zero, not missing)."""

    class Failing:
        def full(self, z, p, y):
            raise FloatingPointError("stage function evaluation failed")

        def trial(self, z, p):
            raise FloatingPointError("stage function evaluation failed")

    res = ipm.solve(Failing(), np.zeros((3, 1)), np.zeros(5), *bounds(3, (-1.0, 1.0)), ST)
    assert res.status is SolverStatus.INVALID_NUMBER
    assert all(math.isinf(v) for v in (res.primal_infeasibility, res.dual_infeasibility, res.complementarity))
