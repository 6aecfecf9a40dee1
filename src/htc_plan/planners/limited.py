"""The paper's last step (section 6): where the analytic motion exceeds a limit, the largest link
accelerations the machine can achieve. Each joint follows the analytic target (position, rate,
acceleration) under the machine's limits by ruckig's online trajectory generation, one output
step at a time. Wherever a joint is on its target and the target's next step keeps the limits,
the joint simply follows the target; ruckig computes the steps where it does not (corners of the
profile) until the joint is back on the target.

Limits handed to ruckig, per output step:
- roll and pitch: their angular-acceleration and jerk limits and angle ranges (no rate limit;
  an unlimited jerk makes the motion acceleration-limited, second order).
- arm (velocity interface): its top speed; its acceleration limit, lowered where the radial
  load would change too fast: d(Gx0)/dt = 2·d·ψ̇·ψ̈/g <= L, so |ψ̈| <= L·g/(2·d·|ψ̇|), with L the
  onset limit of the axis that carries most of the demanded load at that moment; and a jerk
  limit from the tangential load: d(Gy0)/dt = −d·jerk/g, which the pitch compensation turns
  into Gx and Gz, so |jerk| <= min(Lx, Lz)·g/d, and no more than the arm's own jerk limit.
These bound the arm's own contribution to each onset rate. Onset-rate violations can remain
where roll or pitch turn fast (their rates rotate G in the cabin frame: Gy' contains −s·φ̇,
Gx' contains θ̇·Gz), as at the corners of a profile that the analytic plan takes with a jump of
the cabin: `verify` reports them. Joint accelerations, arm speed and angle ranges always hold.
"""

from __future__ import annotations

import math
import time

import numpy as np
from ruckig import ControlInterface, InputParameter, OutputParameter, Result, Ruckig, RuckigError

from ..model.machine import Machine
from ..model.plan import Plan, make_plan
from ..model.problem import Problem
from .analytic import plan_analytic, with_report
from .base import Hooks


def arm_limits(m: Machine, g_ref: np.ndarray) -> tuple[np.ndarray, float]:
    """The arm's onset-derived limits for demands g_ref (n×3): per sample the radial coefficient
    c = L·g/(2·d) (rad²/s³), so that |ψ̈| <= min(arm limit, c/|ψ̇|), and the jerk limit (rad/s³)."""
    d, g = m.arm_length_m, m.gravity_m_per_s2
    dominant = np.array([a.max_onset for a in m.axes])[np.argmax(np.abs(g_ref), axis=1)]
    return dominant * g / (2.0 * d), min(m.gx.max_onset, m.gz.max_onset) * g / d


def plan_limited(problem: Problem, hooks: Hooks | None = None) -> Plan:
    """The analytic targets followed under the machine's limits with ruckig."""
    start = time.perf_counter()
    m, dt = problem.machine, problem.dt
    target = plan_analytic(problem)
    t, g_ref = target.t, target.g_ref
    n = len(t)
    cols = (("psi", "psi_d", "psi_dd"), ("phi", "phi_d", "phi_dd"), ("theta", "theta_d", "theta_dd"))
    acc_lim = [m.arm.max_acceleration, m.roll.max_acceleration, m.pitch.max_acceleration]
    vel_lim = [m.arm.max_speed or math.inf, math.inf, math.inf]
    free = [j for j in range(3) if acc_lim[j] > 0]  # a joint with a zero limit is locked
    # Targets clipped into the limits first: ruckig rejects targets it cannot hold.
    goal = np.zeros((n, 3, 3))
    for j in range(3):
        lo, hi = _range(m, j)
        angle = target.column(cols[j][0])
        goal[:, j, 0] = np.clip(angle, lo, hi)
        goal[:, j, 1] = np.clip(target.column(cols[j][1]), -vel_lim[j], vel_lim[j])
        goal[:, j, 2] = np.clip(target.column(cols[j][2]), -acc_lim[j], acc_lim[j])
        at_bound = (angle <= lo) | (angle >= hi)  # come to rest there rather than run through
        goal[at_bound, j, 1:] = 0.0
    state = np.zeros((3, 3))  # joint × (angle, rate, acceleration): start at rest on the target
    state[:, 0] = goal[0, :, 0]
    state[0, 0], state[0, 1] = 0.0, goal[0, 0, 1]
    joints = np.repeat(state[None], n, axis=0)  # a locked joint stays where it starts
    fallbacks = 0
    raw_acc = np.column_stack([target.column(c[2]) for c in cols])
    radial_c, arm_jerk = arm_limits(m, g_ref)
    jerk_lim = [min(arm_jerk, m.arm.max_jerk or math.inf), m.roll.max_jerk or math.inf,
                m.pitch.max_jerk or math.inf]
    radial = radial_c.tolist()
    for j in free:
        lo, hi = _range(m, j)
        otg = Ruckig(1, dt)
        inp, out = InputParameter(1), OutputParameter(1)
        inp.control_interface = ControlInterface.Velocity if j == 0 else ControlInterface.Position
        inp.min_position, inp.max_position, inp.max_velocity = [lo], [hi], [vel_lim[j]]
        inp.max_jerk = [jerk_lim[j]]
        # Steps i -> i+1 where the target itself keeps the limits, once the joint is on target:
        # there the plan is the target and no trajectory needs computing.
        amax_on = np.full(n, acc_lim[j])
        if j == 0:
            amax_on = np.minimum(amax_on, radial_c / np.maximum(np.abs(goal[:, 0, 1]), 1e-12))
        easy = (np.abs(raw_acc[1:, j]) <= amax_on[:-1]) & (np.abs(np.diff(goal[:, j, 2])) <= jerk_lim[j] * dt)
        hard = np.flatnonzero(~easy)
        rows = np.empty((n, 3))
        rows[0] = state[j]
        cur = state[j].tolist()
        aims = goal[:, j].tolist()
        first = 1 if j == 0 else 0  # the arm follows speed and acceleration, not its angle
        i = 0
        while i < n - 1:
            if all(abs(c - g) <= 1e-9 for c, g in zip(cur[first:], aims[i][first:], strict=True)):
                k = int(hard[np.searchsorted(hard, i)]) if hard.size and hard[-1] >= i else n - 1
                if k > i:  # follow the target up to the next step it cannot take itself
                    rows[i + 1:k + 1] = goal[i + 1:k + 1, j]
                    cur, i = aims[k], k
                    continue
            amax = acc_lim[j] if j != 0 or cur[1] == 0.0 else min(acc_lim[j], radial[i + 1] / abs(cur[1]))
            aim = aims[i + 1]
            inp.current_position, inp.current_velocity, inp.current_acceleration = [cur[0]], [cur[1]], [cur[2]]
            inp.target_position, inp.target_velocity = [aim[0]], [aim[1]]
            inp.target_acceleration = [min(max(aim[2], -amax), amax)]
            inp.max_acceleration = [amax]
            try:
                result = otg.update(inp, out)
            except (RuckigError, ValueError):  # ValueError: a result code the binding does not name
                result = Result.Error
            if result == Result.Finished:  # reached the target state within this step
                cur = list(aim)
            elif result == Result.Working:
                cur = [out.new_position[0], out.new_velocity[0], out.new_acceleration[0]]
            else:
                fallbacks += 1
                cur = _fallback(cur, aim, amax, dt)
            rows[i + 1] = cur
            i += 1
        joints[:, j] = rows
    message = f"followed the analytic targets at {problem.rate_hz:g} Hz"
    if fallbacks:
        message += f"; {fallbacks} steps fell back to a bang step toward the target"
    flat = joints.reshape(n, 9)
    # the arm's angle from its speed (trapezoids): only speed and acceleration were followed
    flat[:, 0] = np.concatenate([[0.0], np.cumsum(0.5 * (flat[1:, 1] + flat[:-1, 1]) * np.diff(t))])
    plan = make_plan(t, flat, g_ref, m, "limited", None, {"arm_offset": problem.settings.arm_offset}, problem.point_m)
    extra = {"fallback_steps": fallbacks, "locked_joints": [j for j in range(3) if j not in free]}
    return with_report(plan, m, message, n - 1, time.perf_counter() - start, extra)


def _range(m: Machine, joint: int) -> tuple[float, float]:
    j = m.joints[joint]
    lo = j.min_angle if j.min_angle is not None else -math.inf
    hi = j.max_angle if j.max_angle is not None else math.inf
    return lo, hi


def _fallback(cur: list[float], goal: list[float], amax: float, dt: float) -> list[float]:
    """One step toward the goal's rate at no more than amax: used only where ruckig declines."""
    p, v = cur[0], cur[1]
    a = min(max((goal[1] - v) / dt, -amax), amax)
    return [p + v * dt + a * dt * dt / 2, v + a * dt, a]
