"""The paper's last step (section 6): where the analytic motion exceeds a limit, the largest link
accelerations the machine can achieve. Each joint follows the analytic target (position, rate,
acceleration) under the machine's limits by ruckig's online trajectory generation, one output
step at a time.

Limits handed to ruckig, per output step:
- roll and pitch: their angular-acceleration limits and angle ranges; no rate or jerk limit
  (the machine file has none), so their motion is acceleration-limited (second order).
- arm (velocity interface): its top speed; its acceleration limit, lowered where the radial
  load would change too fast: d(Gx0)/dt = 2·d·ψ̇·ψ̈/g <= L, so |ψ̈| <= L·g/(2·d·|ψ̇|), with L the
  onset limit of the axis that carries most of the demanded load at that moment; and a jerk
  limit from the tangential load: d(Gy0)/dt = −d·jerk/g, which the pitch compensation turns
  into Gx and Gz, so |jerk| <= min(Lx, Lz)·g/d.
These bound the arm's own contribution to each onset rate. Onset-rate violations can remain
where roll or pitch turn fast (their rates rotate G in the cabin frame: Gy' contains −s·φ̇,
Gx' contains θ̇·Gz), as at the corners of a profile that the analytic plan takes with a jump of
the cabin: `verify` reports them. Joint accelerations, arm speed and angle ranges always hold.
"""

from __future__ import annotations

import math
import time

import numpy as np
from ruckig import (
    ControlInterface,
    InputParameter,
    OutputParameter,
    Result,
    Ruckig,
    RuckigError,
    Synchronization,
)

from .analytic import plan_analytic, with_report
from .machine import Machine
from .plan import Plan, make_plan
from .problem import Problem

_OK = (Result.Working, Result.Finished)


def arm_limits(m: Machine, psi_d: np.ndarray, g_ref: np.ndarray) -> tuple[np.ndarray, float]:
    """The arm's acceleration limits (rad/s²) at speeds psi_d for demands g_ref (n×3), and its
    jerk limit (rad/s³)."""
    d, g = m.arm_length_m, m.gravity_m_per_s2
    dominant = np.array([a.max_onset for a in m.axes])[np.argmax(np.abs(g_ref), axis=1)]
    speed = np.maximum(np.abs(psi_d), 1e-12)
    acc = np.minimum(m.arm.max_acceleration, dominant * g / (2.0 * d * speed))
    return acc, min(m.gx.max_onset, m.gz.max_onset) * g / d


def plan_limited(problem: Problem) -> Plan:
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
    if free:
        otg = Ruckig(len(free), dt)
        inp, out = InputParameter(len(free)), OutputParameter(len(free))
        inp.per_dof_control_interface = [ControlInterface.Velocity if j == 0 else ControlInterface.Position
                                         for j in free]
        inp.synchronization = Synchronization.No
        inp.min_position = [_range(m, j)[0] for j in free]
        inp.max_position = [_range(m, j)[1] for j in free]
        inp.max_velocity = [vel_lim[j] for j in free]
        _, jerk = arm_limits(m, goal[:1, 0, 1], g_ref[:1])
        inp.max_jerk = [jerk if j == 0 else math.inf for j in free]
        static_acc = [acc_lim[j] for j in free]
        arm = free.index(0) if 0 in free else None
        dominant = np.array([a.max_onset for a in m.axes])[np.argmax(np.abs(g_ref), axis=1)]
        radial = dominant * m.gravity_m_per_s2 / (2.0 * m.arm_length_m)
        aims = goal[:, free].tolist()  # per sample, per free joint: (angle, rate, acceleration)
        radial = radial.tolist()
        cur = state[free].tolist()
        rows = [cur]
        for i in range(n - 1):
            amax = list(static_acc)
            if arm is not None and cur[arm][1] != 0.0:
                amax[arm] = min(amax[arm], radial[i + 1] / abs(cur[arm][1]))
            aim = aims[i + 1]
            inp.current_position = [c[0] for c in cur]
            inp.current_velocity = [c[1] for c in cur]
            inp.current_acceleration = [c[2] for c in cur]
            inp.target_position = [a[0] for a in aim]
            inp.target_velocity = [a[1] for a in aim]
            inp.target_acceleration = [min(max(a[2], -lim), lim) for a, lim in zip(aim, amax, strict=True)]
            inp.max_acceleration = amax
            try:
                result = otg.update(inp, out)
            except (RuckigError, ValueError):  # ValueError: a result code the binding does not name
                result = Result.Error
            if result in _OK:
                new = (out.new_position, out.new_velocity, out.new_acceleration)
                cur = [list(x) for x in zip(*new, strict=True)]
            else:
                fallbacks += 1
                cur = [_fallback(c, gl, lim, dt) for c, gl, lim in zip(cur, aim, amax, strict=True)]
            rows.append(cur)
        joints[:, free] = np.asarray(rows)
    message = f"followed the analytic targets at {problem.rate_hz:g} Hz"
    if fallbacks:
        message += f"; {fallbacks} steps fell back to a bang step toward the target"
    flat = joints.reshape(n, 9)
    if 0 not in free:  # a locked arm keeps its starting speed
        flat[:, 0] = flat[0, 1] * (t - t[0])
    plan = make_plan(t, flat, g_ref, m, "limited", None, {"arm_offset": problem.settings.arm_offset})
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
