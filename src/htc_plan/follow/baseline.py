"""The live baseline: the paper's method on the commands as they come, for comparison with the
follower. Each sample's target is the analytic inverse kinematics of the command at that time
and the ones before it (the arm's forward march of 6.8 without the time reversal, which needs
the future; roll and pitch from G with backward-difference rates, 6.20 and 6.27), and each joint
follows the target of the sample before under the joint limits by one ruckig step a sample, as
the limited planner does (its arm acceleration lowered by the radial onset, its jerk limits).
Nothing keeps the onset limits that roll and pitch set, and nothing plans a stop: what the
follower buys over it shows in verify's report of the two.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..model.inverse import arm_k, arm_march, cabin_angles, continuous
from ..model.plan import Plan, make_plan
from ..model.problem import Method, Problem
from ..planners.analytic import backward_rates
from ..planners.limited import OWN_JERK_STEPS, arm_limits, follow


def live_baseline(problem: Problem) -> Plan:
    """The live baseline's motion on problem's output grid, each command seen at its time."""
    start = time.perf_counter()
    m, dt = problem.machine, problem.dt
    d, g = m.arm_length_m, m.gravity_m_per_s2
    t = problem.demand.grid(problem.rate_hz)
    g_ref = problem.demand.sample(t)
    w, a = arm_march(arm_k(g_ref, d, g), dt)
    phi, theta = (continuous(x) for x in cabin_angles(g_ref, w, a, d, g))
    radial, arm_jerk = arm_limits(m, g_ref)
    n = len(t)
    joints = np.zeros((n, 9))
    vmax = m.arm.max_speed or math.inf
    targets = [np.column_stack([np.zeros(n), np.clip(w, -vmax, vmax), np.clip(a, -m.arm.max_acceleration,
                                                                              m.arm.max_acceleration)])]
    for angle in (phi, theta):
        targets.append(np.column_stack([angle, *backward_rates(angle, dt)]))
    for j, (joint, goal) in enumerate(zip(m.joints, targets, strict=True)):
        delayed = np.vstack([goal[:1], goal[:-1]])  # step i -> i+1 aims at sample i's target: the command at t_i
        jerk = joint.max_jerk or joint.max_acceleration / (OWN_JERK_STEPS * dt)
        lo = joint.min_angle if joint.min_angle is not None else -math.inf
        hi = joint.max_angle if joint.max_angle is not None else math.inf
        if j == 0:
            jerk, start_state = min(jerk, arm_jerk), (0.0, float(goal[0, 1]), 0.0)
        else:
            delayed[:, 2] = np.clip(delayed[:, 2], -joint.max_acceleration, joint.max_acceleration)
            start_state = (float(goal[0, 0]), 0.0, 0.0)
        rows, _, _ = follow(delayed, np.zeros(n - 1, dtype=bool), start_state, dt,
                            (vmax if j == 0 else math.inf, joint.max_acceleration, jerk), (lo, hi),
                            radial.tolist() if j == 0 else None, joint.max_jerk is None)
        joints[:, 3 * j:3 * j + 3] = rows
    joints[:, 0] = np.concatenate([[0.0], np.cumsum(0.5 * (joints[1:, 1] + joints[:-1, 1]) * np.diff(t))])
    settings = {"planning_s": time.perf_counter() - start}
    return make_plan(t, joints, g_ref, m, Method.FOLLOW, None, settings, problem.point_m)
