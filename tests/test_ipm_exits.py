"""The interior-point method's exits that a mutation run found untested (benchmarks/mutation.py)."""


import numpy as np
from test_ipm import ST, bounds, functions

from htc_plan.model.status import SolverStatus
from htc_plan.optimal import ipm


def test_a_passed_deadline_is_a_time_limit():
    """A deadline already past when the first iteration ends: the time-limit status, the result
    unsuccessful, at the start point's iterate."""
    n = 6
    fns = functions(n, lambda z, q: (z[2] - q[0]) ** 2, lambda z, q: [z[2]])
    res = ipm.solve(fns, np.linspace(-2, 2, n)[:, None], np.zeros(n + 2), *bounds(n, (-1.0, 1.0)), ST, deadline=0.0)
    assert res.status is SolverStatus.TIME_LIMIT and not res.success
    assert res.iterations == 0


