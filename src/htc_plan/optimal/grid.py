"""The control grid, the stage parameters on it, and the exact trajectories of its controls."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.problem import Problem
from .vectors import Controls, Reference, State


@dataclass(frozen=True)
class Grid:
    """Control grid: n intervals of h seconds from t0."""

    t0: float
    h: float
    n: int

    @property
    def nodes(self) -> np.ndarray:
        return self.t0 + self.h * np.arange(self.n + 1)


def control_grid(problem: Problem) -> Grid:
    duration = problem.demand.duration_s
    n = max(1, int(round(duration / problem.settings.control_dt_s)))
    return Grid(float(problem.demand.t[0]), duration / n, n)


def stage_parameters(problem: Problem, grid: Grid) -> np.ndarray:
    """Per interval (N, NPAR): the demand at its start, midpoint and end (g)."""
    nodes = grid.nodes
    ref, mid = problem.demand.sample(nodes), problem.demand.sample(nodes[:-1] + grid.h / 2)
    return Reference.stack(start=ref[:-1], mid=mid, end=ref[1:])


def rollout(x0: np.ndarray, u: np.ndarray, h: float) -> np.ndarray:
    """Node states from x0 under piecewise-constant controls, integrated exactly: declaration.
    integrate's polynomials summed along the grid (each level the running sum of its increments,
    from the level below), equal to stepping integrate node by node up to round-off."""
    s, j = State.of(x0), Controls.of(u)

    def running(start: float, steps: np.ndarray) -> np.ndarray:
        return np.cumsum(np.concatenate([[start], steps]))

    def chain(angle: float, rate: float, acc: float, jerk: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        accs = running(acc, h * jerk)
        rates = running(rate, h * accs[:-1] + h * h / 2 * jerk)
        return running(angle, h * rates[:-1] + h * h / 2 * accs[:-1] + h**3 / 6 * jerk), rates, accs

    psi_dd = running(s.psi_dd, h * j.psi_ddd)
    psi_d = running(s.psi_d, h * psi_dd[:-1] + h * h / 2 * j.psi_ddd)
    (phi, phi_d, phi_dd), (theta, theta_d, theta_dd) = chain(*s.roll, j.phi_ddd), chain(*s.pitch, j.theta_ddd)
    return State.stack(psi_d=psi_d, psi_dd=psi_dd, phi=phi, phi_d=phi_d, phi_dd=phi_dd, theta=theta,
                       theta_d=theta_d, theta_dd=theta_dd)


def dense(grid: Grid, x: np.ndarray, u: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Joint columns ψ, ψ̇, ψ̈, φ, φ̇, φ̈, θ, θ̇, θ̈ at times t from the exact polynomials."""
    h = grid.h
    nodes, jerks = State.of(x[:-1]), Controls.of(u)
    psi_nodes = np.concatenate([[0.0], np.cumsum(nodes.psi_d * h + nodes.psi_dd * h**2 / 2
                                                 + jerks.psi_ddd * h**3 / 6)])
    k = np.clip(((t - grid.t0) / h).astype(int), 0, grid.n - 1)
    tau = t - grid.nodes[k]  # into interval k
    s, j = State.of(x[k]), Controls.of(u[k])

    def chain(angle: np.ndarray, rate: np.ndarray, acc: np.ndarray, jerk: np.ndarray) -> list[np.ndarray]:
        return [angle + rate * tau + acc * tau**2 / 2 + jerk * tau**3 / 6, rate + acc * tau + jerk * tau**2 / 2,
                acc + jerk * tau]

    psi = psi_nodes[k] + s.psi_d * tau + s.psi_dd * tau**2 / 2 + j.psi_ddd * tau**3 / 6
    return np.column_stack([psi, s.psi_d + s.psi_dd * tau + j.psi_ddd * tau**2 / 2, s.psi_dd + j.psi_ddd * tau,
                            *chain(*s.roll, j.phi_ddd), *chain(*s.pitch, j.theta_ddd)])
