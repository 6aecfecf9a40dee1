"""Jerk-limited braking to rest: the time-optimal stop of one joint from its state (angle rad,
rate rad/s, acceleration rad/s²) under |acceleration| <= A and |jerk| <= J, as phases of
constant jerk, integrated exactly. The limited planner keeps every roll and pitch state one from
which this stop stays inside the angle range, so that the joint can always stop in time.

(ruckig computes the same stop with its velocity interface, but its Python binding's
position_extrema are wrong for it (0.19.4: a minimum of 0 from a start at 1 rad), and the range
test needs them.)
"""

from __future__ import annotations

import math

State = tuple[float, float, float]  # angle (rad), rate (rad/s), acceleration (rad/s²)
Phase = tuple[float, float]  # jerk (rad/s³), duration (s)


def stop_phases(v: float, a: float, amax: float, jmax: float) -> list[Phase]:
    """The phases that bring rate v and acceleration a to rest in the least time.

    Ramping the acceleration straight to zero leaves the rate v_free = v + a·|a|/(2J). Otherwise
    the acceleration ramps to −s·a_p (s the sign of v_free), holds there at a_p = A if needed, and
    ramps back to zero: the rate changes by (a² − 2·a_p²)/(2J) − A·hold in the direction s.
    """
    v_free = v + a * abs(a) / (2.0 * jmax)
    if abs(v_free) <= 1e-15 * max(1.0, abs(v)):
        return [(-math.copysign(jmax, a), abs(a) / jmax)]
    s = 1.0 if v_free > 0 else -1.0
    v, a = s * v, s * a  # now the rate must come down from v_free > 0
    peak = math.sqrt(max(v * jmax + a * a / 2.0, 0.0))
    hold = 0.0
    if peak > amax:
        peak = amax
        hold = max((v + (a * a - 2.0 * amax * amax) / (2.0 * jmax)) / amax, 0.0)
    return [(-s * jmax, max((a + peak) / jmax, 0.0)), (0.0, hold), (s * jmax, peak / jmax)]


def advance(state: State, jerk: float, t: float) -> State:
    """The state after t s at constant jerk (exact)."""
    p, v, a = state
    return (p + v * t + a * t * t / 2.0 + jerk * t**3 / 6.0, v + a * t + jerk * t * t / 2.0, a + jerk * t)


def run(state: State, phases: list[Phase], t: float) -> State:
    """The state t s along the phases (at rest after the last: rate and acceleration 0)."""
    for jerk, duration in phases:
        if t <= duration:
            return advance(state, jerk, t)
        state, t = advance(state, jerk, duration), t - duration
    return (state[0], 0.0, 0.0)


def stop_extent(state: State, amax: float, jmax: float) -> tuple[float, float]:
    """The lowest and highest angle (rad) the time-optimal stop from state passes through."""
    lo = hi = state[0]
    for jerk, duration in stop_phases(state[1], state[2], amax, jmax):
        _, v, a = state
        # the angle turns where the rate crosses zero: v + a·t + jerk·t²/2 = 0 inside the phase
        roots = [-v / a] if jerk == 0.0 and a != 0.0 else []
        if jerk != 0.0 and a * a - 2.0 * jerk * v >= 0.0:
            r = math.sqrt(a * a - 2.0 * jerk * v)
            roots = [(-a - r) / jerk, (-a + r) / jerk]
        for t in [*roots, duration]:
            if 0.0 <= t <= duration:
                p = advance(state, jerk, t)[0]
                lo, hi = min(lo, p), max(hi, p)
        state = advance(state, jerk, duration)
    return lo, hi


def reach(v: float, a: float, amax: float, jmax: float) -> float:
    """An upper bound (rad) on how far the stop from rate v, acceleration a can travel either
    way: at most the largest speed it reaches, |v| + a²/(2J), for at most its longest duration
    (|a| + 2A)/J + speed/A. A cheap screen before stop_extent; works on arrays too."""
    speed = abs(v) + a * a / (2.0 * jmax)
    return speed * ((abs(a) + 2.0 * amax) / jmax + speed / amax)
