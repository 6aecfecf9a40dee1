"""Shared test builders: random step demands for property tests."""

from hypothesis import strategies as st

from htc_plan.model.demand import Segment, demand_from_segments
from htc_plan.model.machine import default_machine
from htc_plan.model.problem import Problem


def levels(gx: float, gy: float, gz: tuple[float, float]):
    """Loads (g) on x, y, z: |x| <= gx, |y| <= gy, z in gz."""
    return st.tuples(st.floats(-gx, gx), st.floats(-gy, gy), st.floats(*gz))


def step_problem(start, level, onset: float, hold: float, first_hold: float = 0.5) -> Problem:  # noqa: ANN001
    """Each axis holds its start for first_hold s, ramps at onset (g/s) to its level, holds hold s."""
    axes = {a: [Segment(start[i], None, first_hold), Segment(level[i], onset, hold)]
            for i, a in enumerate(("gx", "gy", "gz"))}
    return Problem("random", default_machine(), demand_from_segments("random", start, axes))
