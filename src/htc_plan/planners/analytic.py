"""The paper's analytic inverse kinematics (section 6, steps 1-5), marching at the output rate
(the formulas of steps 1-4 are in model.inverse).

Step 1, the arm: |G|² = (d²ψ̇⁴ + d²ψ̈² + g²)/g² (6.2) fixes ψ̈ from ψ̇. Onsets use the root of
the quadratic 6.8. For offsets, where 6.8 has no real root, two methods:

- "elliptic", the paper's: ψ̇ = k^¼·sn(k^¼·t + k^¼·C1, −1) (6.10) by its Taylor series 6.11, C1
  from the previous speed on the principal branch, ψ̈ by the forward difference 6.12. Where the
  previous speed exceeds k^¼ (every offset) no real C1 exists; it is taken at the peak of sn,
  so the arm follows the quasi-static speed and |G| overshoots by the tangential load.
- "reversal" (default, ours): an offset run backwards in time is an onset, since |G| is unchanged
  by time reversal. A backward pass marches 6.8 from the last sample in reversed time; a forward
  pass marches 6.8 from the first sample, capped by the backward one. Where the cap holds, the
  arm slows down early, while the plateau still holds, and the tangential load makes up |G|.
  The passes difference the other way round (forward: ψ̈(i) = (ψ̇(i) − ψ̇(i−1))/dt; backward:
  ψ̈(i) = (ψ̇(i+1) − ψ̇(i))/dt), so the plan changes pass only where the step between them lies
  between the two accelerations (see arm_reversal). Each sample is one pass's exact state.

The march's Newton polish of 6.7 and the root-free forms of steps 3-4 (where they depart from
the printed roots 6.17-6.19 and 6.24-6.26, and why) are written with their formulas in
model.inverse.
Step 5: rates and accelerations of roll and pitch by the backward differences 6.20 and 6.27.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from ..checks.verify import verify
from ..model.inverse import arm_k, cabin_angles
from ..model.machine import Machine
from ..model.plan import Plan, SolverReport, make_plan
from ..model.problem import ArmOffset, Method, Problem
from ..model.status import SolverStatus
from .base import Hooks, Planned


def sn_series(u: np.ndarray | float) -> np.ndarray | float:
    """Taylor series of sn(u, m = −1) as printed in 6.11."""
    return u - u**5 / 10 + u**9 / 120 - 11 * u**13 / 15600 + 211 * u**17 / 3536000


def arm_elliptic(k: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Arm speed and acceleration by the paper's Jacobi-elliptic method (6.10-6.12)."""
    from scipy.special import ellipkinc  # only here: importing scipy.special costs ~0.3 s

    w = np.empty_like(k)
    w[0] = k[0] ** 0.25
    for i in range(1, len(k)):
        q = k[i] ** 0.25
        if q == 0.0:
            w[i] = 0.0
            continue
        r = min(w[i - 1] / q, 1.0)
        u0 = float(ellipkinc(np.arcsin(r), -1.0))  # q·C1: sn(q·C1) = previous speed / q
        w[i] = q * sn_series(u0 + q * dt)
    a = np.zeros_like(w)
    a[:-1] = np.diff(w) / dt  # 6.12, a forward difference
    return w, a


def backward_rates(angle: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Rate and acceleration by backward differences (6.20, 6.27); zero at the first sample."""
    rate = np.zeros_like(angle)
    rate[1:] = np.diff(angle) / dt
    acc = np.zeros_like(angle)
    acc[1:] = np.diff(rate) / dt
    return rate, acc


def analytic_motion(problem: Problem) -> Plan:
    """The paper's inverse kinematics on the problem's output grid, unjudged (no report): what the
    limited planner follows and the optimal planner starts from."""
    m, dt = problem.machine, problem.dt
    d, g = m.arm_length_m, m.gravity_m_per_s2
    t = problem.demand.grid(problem.rate_hz)
    g_ref = problem.demand.sample(t)
    method = problem.settings.arm_offset
    psi_d, psi_dd = arm_elliptic(arm_k(g_ref, d, g), dt) if method == ArmOffset.ELLIPTIC else problem.exact_arm
    psi = np.concatenate([[0.0], np.cumsum(0.5 * (psi_d[1:] + psi_d[:-1]) * dt)])
    phi, theta = cabin_angles(g_ref, psi_d, psi_dd, d, g)
    phi_d, phi_dd = backward_rates(phi, dt)
    theta_d, theta_dd = backward_rates(theta, dt)
    joints = np.column_stack([psi, psi_d, psi_dd, phi, phi_d, phi_dd, theta, theta_d, theta_dd])
    return make_plan(t, joints, g_ref, m, Method.ANALYTIC, None, {"arm_offset": method}, problem.point_m)


def solve_analytic(problem: Problem, hooks: Hooks | None = None) -> Planned:
    """The analytic plan, judged on the problem's machine."""
    start = time.perf_counter()
    plan = analytic_motion(problem)
    message = f"marched {len(plan.t)} samples, arm offsets by '{problem.settings.arm_offset}'"
    return reported(plan, problem.machine, message, len(plan.t), time.perf_counter() - start)


def plan_analytic(problem: Problem, hooks: Hooks | None = None) -> Plan:
    """The analytic plan with its report (solve_analytic's plan)."""
    return solve_analytic(problem, hooks).plan


def reported(plan: Plan, machine: Machine, message: str, steps: int, seconds: float,
           extra: dict[str, object] | None = None) -> Planned:
    """A marching planner's plan with its report, successful only if it keeps every limit, and
    the verification that says so."""
    verification = verify(plan, machine)
    broken = [c.name for c in verification.violated]
    text = message + (f"; breaks {', '.join(broken)}" if broken else "; keeps every limit")
    report = SolverReport(not broken, SolverStatus.DONE, text, iterations=0, solve_s=seconds,  # it marches
                          extra={"steps": steps, **(extra or {})})
    return Planned(replace(plan, solver=report), verification)
