"""The control grid, the stage parameters on it, and the exact trajectories of its controls."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.problem import Problem
from .declaration import NX, PITCH, ROLL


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
    return np.column_stack([ref[:-1], mid, ref[1:]])


def rollout(x0: np.ndarray, u: np.ndarray, h: float) -> np.ndarray:
    """Node states from x0 under piecewise-constant controls, integrated exactly: declaration.
    integrate's polynomials summed along the grid (each level the running sum of its increments,
    from the level below), equal to stepping integrate node by node up to round-off."""
    x = np.empty((len(u) + 1, NX))

    def running(start: float, steps: np.ndarray) -> np.ndarray:
        return np.cumsum(np.concatenate([[start], steps]))

    x[:, 1] = running(x0[1], h * u[:, 0])
    x[:, 0] = running(x0[0], h * x[:-1, 1] + h * h / 2 * u[:, 0])
    for i, (p, r, a) in ((1, ROLL), (2, PITCH)):
        x[:, a] = running(x0[a], h * u[:, i])
        x[:, r] = running(x0[r], h * x[:-1, a] + h * h / 2 * u[:, i])
        x[:, p] = running(x0[p], h * x[:-1, r] + h * h / 2 * x[:-1, a] + h**3 / 6 * u[:, i])
    return x


def dense(grid: Grid, x: np.ndarray, u: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Joint columns ψ, ψ̇, ψ̈, φ, φ̇, φ̈, θ, θ̇, θ̈ at times t from the exact polynomials."""
    h = grid.h
    psi_nodes = np.concatenate([[0.0], np.cumsum(x[:-1, 0] * h + x[:-1, 1] * h**2 / 2 + u[:, 0] * h**3 / 6)])
    k = np.clip(((t - grid.t0) / h).astype(int), 0, grid.n - 1)
    tau = t - grid.nodes[k]
    xs, us = x[k], u[k]
    j = us[:, 0]
    psi_dd = xs[:, 1] + j * tau
    psi_d = xs[:, 0] + xs[:, 1] * tau + j * tau**2 / 2
    psi = psi_nodes[k] + xs[:, 0] * tau + xs[:, 1] * tau**2 / 2 + j * tau**3 / 6
    cols = [psi, psi_d, psi_dd]
    for (p, r, a), i in ((ROLL, 1), (PITCH, 2)):
        jerk = us[:, i]
        cols += [xs[:, p] + xs[:, r] * tau + xs[:, a] * tau**2 / 2 + jerk * tau**3 / 6,
                 xs[:, r] + xs[:, a] * tau + jerk * tau**2 / 2, xs[:, a] + jerk * tau]
    return np.column_stack(cols)
