"""The paper's last step (section 6): where the analytic motion exceeds a limit, the largest link
accelerations the machine can achieve. Each joint follows the analytic target (position, rate,
acceleration) under the machine's limits by ruckig's online trajectory generation, one output
step at a time, every step a motion of bounded jerk from the joint's current state, so that the
angle, rate and acceleration columns describe one motion (no state is ever overwritten by the
target's) and the acceleration moves between its limits no faster than the jerk limit allows.

Targets, as motions of the same kind:
- roll and pitch: the analytic angle, moved by whole turns (2π) into the angle range (they act on
  G through their sine and cosine only), with rate and acceleration from the C² cubic spline
  through it, so that each step of the target is a motion of constant jerk; where no turn brings
  it inside (ranges narrower than 2π) the target rests on the bound.
- arm: the analytic speed and acceleration, whose steps change the speed by the step times an
  acceleration between the two ends' (6.8 marches by Euler steps).
Wherever the joint is on its target and the target's next step keeps the limits, the joint
takes that step as it is; ruckig computes the others (corners of the profile, the hand-overs
between the analytic passes) with a minimum duration of one step, so that it lands on the
target's state at a sample, never in between, and the joint is back on the target.

Limits handed to ruckig, per output step:
- roll and pitch: their angular-acceleration and jerk limits (no rate limit; where the machine
  sets no jerk limit, the planner's own, full acceleration in OWN_JERK_STEPS steps, one jerk a
  step, so that the motion stays third order and its columns agree). Angle ranges by braking: every state is
  one from which the time-optimal jerk-limited stop stays in range (braking.py); a step that
  would leave none is replaced by one step of that stop (ruckig itself does not plan position
  limits).
- arm (velocity interface): its top speed, by ramping the acceleration out at the jerk limit
  early enough (the velocity interface itself overshoots it); its acceleration limit, lowered
  where the radial load would change too fast: d(Gx0)/dt = 2·d·ψ̇·ψ̈/g <= L, so |ψ̈| <= L·g/(2·d·|ψ̇|), with L the
  onset limit of the axis that carries most of the demanded load at that moment; and a jerk
  limit from the tangential load: d(Gy0)/dt = −d·jerk/g, which the pitch compensation turns
  into Gx and Gz, so |jerk| <= min(Lx, Lz)·g/d, and no more than the arm's own jerk limit.
These bound the arm's own contribution to each onset rate. Onset-rate violations can remain
where roll or pitch turn fast (their rates rotate G in the cabin frame: Gy' contains −s·φ̇,
Gx' contains θ̇·Gz), as at the corners of a profile that the analytic plan takes with a jump of
the cabin: `verify` reports them. Joint accelerations and jerks, arm speed and angle ranges hold.
"""

from __future__ import annotations

import math
import time

import numpy as np
from ruckig import ControlInterface, InputParameter, OutputParameter, Result, Ruckig, RuckigError

from ..model.machine import Machine
from ..model.plan import Plan, make_plan
from ..model.problem import Method, Problem
from .analytic import analytic_motion, reported
from .base import Hooks, Planned
from .braking import State, advance, reach, run, stop_extent, stop_phases

TURN = 2.0 * math.pi
ON_TARGET = 1e-9  # a state this close to the target's (rad, rad/s, rad/s²) is on it
FINITE_JERK = 1e12  # rad/s³: stands for an unlimited jerk in the braking arithmetic


def arm_limits(m: Machine, g_ref: np.ndarray) -> tuple[np.ndarray, float]:
    """The arm's onset-derived limits for demands g_ref (n×3): per sample the radial coefficient
    c = L·g/(2·d) (rad²/s³), so that |ψ̈| <= min(arm limit, c/|ψ̇|), and the jerk limit (rad/s³)."""
    d, g = m.arm_length_m, m.gravity_m_per_s2
    dominant = np.array([a.max_onset for a in m.axes])[np.argmax(np.abs(g_ref), axis=1)]
    return dominant * g / (2.0 * d), min(m.gx.max_onset, m.gz.max_onset) * g / d


def whole_turns(angle: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Whole turns to add to each target angle (rad) to keep it in [lo, hi], greedily in time: the
    turn that keeps the target inside longest from where it starts or last left (ties: the one
    farther from the bounds). A target spanning less than the range minus 2π is moved whole;
    one that spans more changes turn where it leaves. For a range narrower than 2π one turn for
    the whole target, the one that leaves it least outside."""
    n = len(angle)
    turns = np.zeros(n)
    if not (math.isfinite(lo) and math.isfinite(hi)) or n == 0:
        return turns
    if hi - lo < TURN:
        ks = range(math.floor((lo - angle.max()) / TURN), math.ceil((hi - angle.min()) / TURN) + 1)
        outside = [float(np.sum(np.maximum(lo - angle - k * TURN, 0) + np.maximum(angle + k * TURN - hi, 0)))
                   for k in ks]
        return turns + min(zip(outside, [abs(k) for k in ks], ks, strict=True))[2]
    s = 0
    while s < n:
        best = (0, -math.inf), 0, 1
        for k in range(math.floor((lo - angle[s]) / TURN), math.ceil((hi - angle[s]) / TURN) + 1):
            x = angle[s:] + k * TURN
            out = np.flatnonzero((x < lo) | (x > hi))
            stay = int(out[0]) if out.size else n - s
            if stay:
                key = (stay, float(np.min(np.minimum(x[:stay] - lo, hi - x[:stay]))))
                if key > best[0]:
                    best = key, k, stay
        _, k, stay = best
        turns[s:s + stay] = k
        s += stay
    return turns


def stops_inside(state: State, lo: float, hi: float, amax: float, jmax: float) -> bool:
    """Whether the time-optimal stop from state stays in [lo, hi] (rad)."""
    r = reach(state[1], state[2], amax, jmax)
    if lo <= state[0] - r and state[0] + r <= hi:
        return True
    low, high = stop_extent(state, amax, jmax)
    return lo <= low and high <= hi


def spline_pieces(t: np.ndarray, angle: np.ndarray, amax: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rate and acceleration of an angle (rad, on grid t), and a piece number per sample: C²
    cubic splines through the runs of samples between corners, where the angle's second
    difference exceeds amax (a spline through a corner or a jump would ring for many samples on
    both sides). Corners, and runs too short for a spline (< 4 samples), take differences
    instead and pieces of their own (no step of the target is taken as it is there)."""
    from scipy.interpolate import CubicSpline  # here: it loads scipy.special, which a command
    # that never runs this planner should not pay for

    n = len(t)
    rate, acc = np.zeros(n), np.zeros(n)
    piece = np.arange(n) * 2 + 1  # odd: a sample on its own
    if n < 2:
        return rate, acc, piece
    rate = np.gradient(angle, t)
    acc[1:-1] = np.diff(angle, 2) / ((t[2:] - t[:-2]) / 2) ** 2
    corner = np.abs(acc) > amax
    edges = np.flatnonzero(np.diff(corner.astype(np.int8))) + 1
    for a, b in zip(np.r_[0, edges], np.r_[edges, n], strict=True):
        if not corner[a] and b - a >= 4:
            spline = CubicSpline(t[a:b], angle[a:b])
            rate[a:b], acc[a:b] = spline(t[a:b], 1), spline(t[a:b], 2)
            piece[a:b] = 2 * a  # even: one spline
    return rate, acc, piece


def angle_targets(t: np.ndarray, angle: np.ndarray, lo: float, hi: float, amax: float, jmax: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Roll or pitch targets (n×3: rad, rad/s, rad/s²) in the range, and for each step i -> i+1
    whether the joint may take the target's step as it is: one spline and one turn, both ends in
    range and within amax, the jerk (constant along the spline's step) within jmax, and a stop
    from the end that stays in range."""
    dt = np.diff(t)
    turns = whole_turns(angle, lo, hi)
    rate, acc, piece = spline_pieces(t, angle, amax)
    goal = np.column_stack([angle + turns * TURN, rate, acc])
    outside = (goal[:, 0] < lo) | (goal[:, 0] > hi)
    goal[:, 0] = np.clip(goal[:, 0], lo, hi)
    goal[outside, 1:] = 0.0  # rest on the bound
    acc = goal[:, 2]
    within = (np.abs(acc) <= amax) & ~outside
    easy = ((turns[1:] == turns[:-1]) & (piece[1:] == piece[:-1]) & within[1:] & within[:-1]
            & (np.abs(np.diff(acc)) <= jmax * dt * (1 + 1e-9)))
    if amax > 0 and (math.isfinite(lo) or math.isfinite(hi)):
        jb = min(jmax, FINITE_JERK)
        r = reach(goal[:, 1], acc, amax, jb)
        near = np.flatnonzero((goal[:, 0] - r < lo) | (goal[:, 0] + r > hi))
        for i in near[near > 0]:
            easy[i - 1] &= stops_inside(tuple(goal[i]), lo, hi, amax, jb)
    goal[:, 2] = np.clip(acc, -amax, amax)
    return goal, easy


def arm_targets(target: Plan, vmax: float, amax: float, jmax: float, radial_c: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """The arm's targets (n×3: angle unused, speed rad/s, acceleration rad/s²) and for each step
    whether the arm may take it as it is: within the (radial) acceleration and the jerk limit,
    within the top speed even once its acceleration is ramped out at the jerk limit, and its speed
    change explained by an acceleration between the step's two ends'."""
    t, w, a = target.t, target.column("psi_d"), target.column("psi_dd")
    dt = np.diff(t)
    amax_on = np.minimum(amax, radial_c / np.maximum(np.abs(w), 1e-12))
    mean = np.diff(w) / dt
    slack = 1e-9 * (1.0 + np.abs(mean))
    explained = (mean >= np.minimum(a[1:], a[:-1]) - slack) & (mean <= np.maximum(a[1:], a[:-1]) + slack)
    coast = np.abs(w + a * np.abs(a) / (2.0 * min(jmax, FINITE_JERK)))  # speed once a is ramped out
    easy = ((np.abs(a[1:]) <= amax_on[:-1]) & (np.abs(np.diff(a)) <= jmax * dt * (1 + 1e-9)) & explained
            & (coast[1:] <= vmax))
    goal = np.column_stack([np.zeros_like(w), np.clip(w, -vmax, vmax), np.clip(a, -amax, amax)])
    goal[np.abs(w) >= vmax, 2] = 0.0  # hold the top speed
    return goal, easy


def follow(goal: np.ndarray, easy: np.ndarray, start: State, dt: float, limits: tuple[float, float, float],
           bounds: tuple[float, float], radial: list[float] | None = None, constant_jerk: bool = False
           ) -> tuple[np.ndarray, int, int]:
    """One joint's states (n×3) from start along the targets goal: the target's own steps where
    easy and on it, one ruckig step of duration dt toward the next target state elsewhere. Limits:
    rate, acceleration, jerk; the arm (radial given) follows rate and acceleration only, its
    acceleration limit lowered to radial[i + 1]/|rate|. constant_jerk: each ruckig step replaced
    by the step at one jerk that ends at ruckig's acceleration (ruckig's own step may turn its
    jerk inside the step, which verify allows only for a joint with a jerk limit; without, the
    planner still keeps a jerk limit of its own). Returns the states, the steps ruckig declined
    and the steps braked for the range."""
    n = len(goal)
    vmax, acc_lim, jmax = limits
    arm = radial is not None
    lo, hi = bounds
    ranged = math.isfinite(lo) or math.isfinite(hi)
    jb = min(jmax, FINITE_JERK)
    otg = Ruckig(1, dt)
    inp, out = InputParameter(1), OutputParameter(1)
    inp.control_interface = ControlInterface.Velocity if arm else ControlInterface.Position
    inp.max_velocity, inp.max_jerk = [vmax], [jmax]
    inp.minimum_duration = dt  # land on a target at the next sample, never between two
    hard = np.flatnonzero(~easy)
    rows = np.empty((n, 3))
    rows[0] = start
    cur, aims = start, goal.tolist()
    first = 1 if arm else 0  # the arm follows speed and acceleration, not its angle
    declined = braked = 0
    i = 0
    while i < n - 1:
        if easy[i] and all(abs(c - g) <= ON_TARGET for c, g in zip(cur[first:], aims[i][first:], strict=True)):
            k = int(hard[np.searchsorted(hard, i)]) if hard.size and hard[-1] >= i else n - 1
            rows[i + 1:k + 1] = goal[i + 1:k + 1]  # the target's own steps up to one it cannot take
            cur, i = tuple(aims[k]), k
            continue
        a_lim, aim = acc_lim, aims[i + 1]
        if arm and cur[1] != 0.0:
            a_lim = min(acc_lim, radial[i + 1] / abs(cur[1]))
        inp.current_position, inp.current_velocity, inp.current_acceleration = [cur[0]], [cur[1]], [cur[2]]
        inp.target_position, inp.target_velocity = [aim[0]], [aim[1]]
        inp.target_acceleration = [min(max(aim[2], -a_lim), a_lim)]
        inp.max_acceleration = [a_lim]
        try:
            result = otg.update(inp, out)
        except (RuckigError, ValueError):  # ValueError: a result code the binding does not name
            result = Result.Error
        if result in (Result.Working, Result.Finished):
            new = (out.new_position[0], out.new_velocity[0], out.new_acceleration[0])
        else:
            declined += 1
            new = _fallback(cur, aim, a_lim, jb, dt)
        if arm and abs(new[1] + new[2] * abs(new[2]) / (2.0 * jb)) > vmax:
            # the speed the acceleration would still add, ramped out at the jerk limit, would pass
            # the top speed (ruckig's velocity interface does not keep it): ramp it out now
            new = advance(cur, -min(jb, abs(cur[2]) / dt) * math.copysign(1.0, cur[2]), dt)
        if constant_jerk:  # the step at one jerk: its columns agree with no jerk tolerance
            new = advance(cur, (new[2] - cur[2]) / dt, dt)
        if ranged and not stops_inside(new, lo, hi, a_lim, jb):
            braked += 1  # the current state can still stop in range (it always is kept so): stop
            new = run(cur, stop_phases(cur[1], cur[2], a_lim, jb), dt)
        rows[i + 1] = new
        cur = new
        i += 1
    return rows, declined, braked


OWN_JERK_STEPS = 4  # a gimbal the machine leaves jerk-unlimited reaches full acceleration in this many steps


def solve_limited(problem: Problem, hooks: Hooks | None = None) -> Planned:
    """The analytic targets followed under the machine's limits with ruckig, judged."""
    start = time.perf_counter()
    m, dt = problem.machine, problem.dt
    target = analytic_motion(problem)
    t, g_ref = target.t, target.g_ref
    n = len(t)
    acc_lim = [m.arm.max_acceleration, m.roll.max_acceleration, m.pitch.max_acceleration]
    vel_lim = [m.arm.max_speed or math.inf, math.inf, math.inf]
    free = [j for j in range(3) if acc_lim[j] > 0]  # a joint with a zero limit is locked
    radial_c, arm_jerk = arm_limits(m, g_ref)
    # a gimbal without a jerk limit of the machine's gets the planner's own (full acceleration in
    # OWN_JERK_STEPS steps), stepped at one jerk a step: ruckig then stays third order and never
    # flips between the acceleration limits from one sample to the next
    own = [a / (OWN_JERK_STEPS * dt) for a in acc_lim]
    jerk_lim = [min(arm_jerk, m.arm.max_jerk or math.inf), m.roll.max_jerk or own[1], m.pitch.max_jerk or own[2]]
    one_jerk = [m.arm.max_jerk is None, m.roll.max_jerk is None, m.pitch.max_jerk is None]
    joints = np.zeros((n, 3, 3))
    declined = braked = 0
    for j in range(3):
        bounds = _range(m, j)
        if j == 0:
            goal, easy = arm_targets(target, vel_lim[0], acc_lim[0], jerk_lim[0], radial_c)
            start_state = (0.0, float(goal[0, 1]), 0.0)
        else:
            angle = target.column(("phi", "theta")[j - 1])
            goal, easy = angle_targets(t, angle, *bounds, acc_lim[j], jerk_lim[j])
            start_state = (float(goal[0, 0]), 0.0, 0.0)  # at rest on the target
        if j not in free:  # a locked joint stays where it starts
            joints[:, j] = start_state
            continue
        rows, nd, nb = follow(goal, easy, start_state, dt, (vel_lim[j], acc_lim[j], jerk_lim[j]), bounds,
                              radial_c.tolist() if j == 0 else None, one_jerk[j])
        joints[:, j] = rows
        declined, braked = declined + nd, braked + nb
    message = f"followed the analytic targets at {problem.rate_hz:g} Hz"
    if declined:
        message += f"; {declined} steps fell back to a jerk-limited step toward the target"
    if braked:
        message += f"; {braked} steps braked to stay in the angle range"
    flat = joints.reshape(n, 9)
    # the arm's angle from its speed (trapezoids): only speed and acceleration were followed
    flat[:, 0] = np.concatenate([[0.0], np.cumsum(0.5 * (flat[1:, 1] + flat[:-1, 1]) * np.diff(t))])
    plan = make_plan(t, flat, g_ref, m, Method.LIMITED, None, {"arm_offset": problem.settings.arm_offset},
                     problem.point_m)
    extra = {"fallback_steps": declined, "braking_steps": braked,
             "locked_joints": [j for j in range(3) if j not in free]}
    return reported(plan, m, message, n - 1, time.perf_counter() - start, extra)


def plan_limited(problem: Problem, hooks: Hooks | None = None) -> Plan:
    """The limited plan with its report (solve_limited's plan)."""
    return solve_limited(problem, hooks).plan


def _range(m: Machine, joint: int) -> tuple[float, float]:
    j = m.joints[joint]
    lo = j.min_angle if j.min_angle is not None else -math.inf
    hi = j.max_angle if j.max_angle is not None else math.inf
    return lo, hi


def _fallback(cur: State, aim: list[float], amax: float, jmax: float, dt: float) -> State:
    """One step of constant jerk toward the aim's rate, within amax and jmax: only where ruckig
    declines (a duration beyond its cap, about 7.6e3 s)."""
    want = min(max((aim[1] - cur[1]) / dt, -amax), amax)
    return advance(cur, min(max((want - cur[2]) / dt, -jmax), jmax), dt)
