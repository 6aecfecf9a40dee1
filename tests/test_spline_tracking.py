"""The banded solver's warm start (optimal/spline.py, tracked_coefficients): splines that follow a
guess from its first state within the joint limits, an interior point of the linear limit rows."""

import numpy as np
import pytest

from htc_plan.model.machine import default_machine
from htc_plan.optimal import declaration, spline

M = default_machine()


def guess(n: int, h: float, speed: float) -> np.ndarray:
    """Node states (n+1, 8): the arm from 1 rad/s to `speed` in one step and held there (a guess
    that breaks the arm's acceleration limit at its corner), roll and pitch at rest at 0.2 and
    −0.1 rad."""
    x = np.zeros((n + 1, 8))
    x[0, 0], x[1:, 0] = 1.0, speed
    x[:, 2], x[:, 5] = 0.2, -0.1
    return x


def test_the_warm_start_keeps_the_top_speed_in_either_direction():
    """A guess beyond HTC-07's top speed (4.42 rad/s), turning the arm either way (6 rad/s or −6
    rad/s after starting at 1 rad/s): the tracked warm start keeps |ψ̇| within the arm.speed row
    and its acceleration and jerk within their rows over 8 s, approaching the top speed (it takes
    95 % of each limit as its target)."""
    h, n = 0.05, 160
    lim = declaration.limits(M)
    for speed in (6.0, -6.0):
        xs, us = spline.states_and_inputs(M, spline.tracked_coefficients(M, guess(n, h, speed), h), h)
        assert np.all(np.isfinite(xs)) and np.all(np.isfinite(us))
        assert np.abs(xs[:, 0]).max() <= lim["arm.speed"][1]
        assert np.abs(xs[:, 1]).max() <= lim["arm.acceleration"][1]
        assert np.abs(us[:, 0]).max() <= lim["arm.jerk"][1] * (1 + 1e-9)
        assert abs(xs[-1, 0]) > 0.9 * M.arm.max_speed and np.sign(xs[-1, 0]) == np.sign(speed)


def test_the_warm_start_starts_exactly_at_the_initial_state():
    """The first three knots (the solver keeps them fixed: spline.STRUCTURE) are those the initial
    state fixes, the same as the exact splines through the guess (coefficients_from_states), knot
    0's arm placeholder included, and every coefficient is finite: the plan starts from where the
    machine is."""
    h, n = 0.05, 40
    x = guess(n, h, 3.0)
    x[0, 1] = 0.4  # the arm accelerating at the start
    x[0, 3], x[0, 4] = 0.1, -0.2  # roll moving
    tracked = spline.tracked_coefficients(M, x, h)
    exact = spline.coefficients_from_states(M, x, h)
    assert tracked.shape == exact.shape == (n + 3, spline.NB)
    assert np.all(np.isfinite(tracked))
    fixed = spline.STRUCTURE.fixed // spline.NB
    assert np.allclose(tracked[:fixed], exact[:fixed], rtol=1e-14, atol=1e-15)
    xs, _ = spline.states_and_inputs(M, tracked, h)
    assert np.allclose(xs[0], x[0], atol=1e-12)


def test_the_warm_start_keeps_the_gimbals_jerk_limits_after_a_step_either_way():
    """A guess whose roll steps by +1 rad and pitch by −1 rad after the first node (the analytic
    plan's corners are such steps): the tracker's jerks, held to the jerk limits (and to what keeps
    the accelerations inside theirs), stay within the roll.jerk and pitch.jerk rows both ways, and
    the angles still reach most of the step within 2 s."""
    h, n = 0.05, 40
    lim = declaration.limits(M)
    x = np.zeros((n + 1, 8))
    x[1:, 2], x[1:, 5] = 1.0, -1.0
    xs, us = spline.states_and_inputs(M, spline.tracked_coefficients(M, x, h), h)
    for col, name, way in ((1, "roll", 1.0), (2, "pitch", -1.0)):
        jerk = lim[f"{name}.jerk"][1]
        assert np.abs(us[:, col]).max() <= jerk * (1 + 1e-9)
        peak = us[:, col].max() if way > 0 else -us[:, col].min()  # in the step's direction: at its clip
        assert peak == pytest.approx(spline.TRACK_SHARE * jerk)
    assert xs[-1, 2] > 0.8 and xs[-1, 5] < -0.8
