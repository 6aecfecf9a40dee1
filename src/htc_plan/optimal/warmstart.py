"""First guesses of the optimal planner: from another planner's plan or the quasi-static states."""

from __future__ import annotations

import numpy as np

from ..model.inverse import cabin_angles
from ..model.kinematics import steady_arm_speed
from ..model.machine import Machine
from ..model.plan import Plan, achieved_g
from ..model.problem import Problem, WarmStart
from ..planners.analytic import analytic_motion
from .declaration import limits
from .grid import Grid
from .vectors import State


def initial_state(problem: Problem) -> np.ndarray:
    """The steady state of the first demand sample at the demand's cabin point: ψ̈ = 0, roll and
    pitch at rest."""
    return quasi_static(problem.machine, problem.demand.g[:1], problem.point_m)[0]


POINT_ITERATIONS = 8  # fixed-point steps from the centre's steady state to the point's


def quasi_static(m: Machine, g_ref: np.ndarray, point_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
                 ) -> np.ndarray:
    """Each sample's steady-state arm speed and angles (ψ̈ = 0), rates and accelerations zero, so
    that G at the cabin point point_m is g_ref: (n, 8). Away from the gimbal centre the point's
    centripetal load is taken off the demand for the centre, by fixed-point steps (it is small
    beside G: metres against the arm's 8 m)."""
    target = np.asarray(g_ref, dtype=float)
    x = _centre_steady(m, target)
    for _ in range(POINT_ITERATIONS if any(point_m) else 0):
        joints = np.column_stack([np.zeros(len(x)), x])  # ψ (which enters no G), then the state
        offset = achieved_g(joints, m, point_m) - achieved_g(joints, m)
        x = _centre_steady(m, target - offset)
    return x


def _centre_steady(m: Machine, g_ref: np.ndarray) -> np.ndarray:
    d, gr = m.arm_length_m, m.gravity_m_per_s2
    v = np.minimum(steady_arm_speed(np.linalg.norm(g_ref, axis=1), d, gr), m.arm.max_speed or np.inf)
    z = np.zeros_like(v)
    phi, theta = cabin_angles(g_ref, v, z, d, gr)
    return State.stack(psi_d=v, psi_dd=z, phi=phi, phi_d=z, phi_dd=z, theta=theta, theta_d=z, theta_dd=z)


def guess_from_states(m: Machine, grid: Grid, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Node states (n+1, 8) and jerks (n, 3) from node values of ψ̇, ψ̈, φ, θ: rates and
    accelerations of roll and pitch and the jerks by differences on the control grid, clipped to
    the machine's limits."""
    s, h, lim = State.of(states), grid.h, limits(m)

    def derivative(y: np.ndarray) -> np.ndarray:
        return np.gradient(y, h) if len(y) > 2 else np.zeros(len(y))

    def held(acc: np.ndarray, joint: str) -> np.ndarray:
        return np.clip(acc, *lim[f"{joint}.acceleration"])

    phi_d, theta_d = derivative(s.phi), derivative(s.theta)
    acc = {"arm": held(s.psi_dd, "arm"), "roll": held(derivative(phi_d), "roll"),
           "pitch": held(derivative(theta_d), "pitch")}
    x = State.stack(psi_d=s.psi_d, psi_dd=acc["arm"], phi=s.phi, phi_d=phi_d, phi_dd=acc["roll"], theta=s.theta,
                    theta_d=theta_d, theta_dd=acc["pitch"])
    u = np.diff(np.column_stack(list(acc.values())), axis=0) / h  # the jerks: ψ⃛, φ⃛, θ⃛
    ulim = np.array([lim[f"{joint}.jerk"][1] for joint in acc])
    return x, np.clip(u, -ulim, ulim)


def guess_from_plan(m: Machine, grid: Grid, plan: Plan) -> tuple[np.ndarray, np.ndarray]:
    """A warm start from any plan (analytic, limited, ...) sampled at the control nodes."""
    def at_nodes(column: str) -> np.ndarray:
        return np.interp(grid.nodes, plan.t, plan.column(column))

    z = np.zeros(grid.n + 1)
    states = State.stack(psi_d=at_nodes("psi_d"), psi_dd=at_nodes("psi_dd"), phi=at_nodes("phi"), phi_d=z, phi_dd=z,
                         theta=at_nodes("theta"), theta_d=z, theta_dd=z)
    return guess_from_states(m, grid, states)


def named_guess(problem: Problem, grid: Grid, name: WarmStart) -> tuple[np.ndarray, np.ndarray]:
    """Node states and controls of a named warm start."""
    m = problem.machine
    if name is WarmStart.QUASI_STATIC:
        return guess_from_states(m, grid, quasi_static(m, problem.demand.sample(grid.nodes), problem.point_m))
    if name is WarmStart.LIMITED:
        from ..planners.limited import solve_limited  # ruckig, only for this warm start

        return guess_from_plan(m, grid, solve_limited(problem).plan)
    return guess_from_plan(m, grid, analytic_motion(problem))
