"""The control grid, the stage parameters on it, and the exact trajectories of its controls."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.problem import Problem
from .declaration import NPAR, NX
from .shooting import integrate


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


def parameters(problem: Problem, grid: Grid) -> np.ndarray:
    """Per node: G_ref (3) and the trapezoid weight (s): (n+1, 4)."""
    ref = problem.demand.sample(grid.nodes)
    wq = np.full(grid.n + 1, grid.h)
    wq[[0, -1]] = grid.h / 2
    return np.column_stack([ref, wq])


def stage_parameters(par: np.ndarray) -> np.ndarray:
    """Per-interval parameters (N, NPAR) from per-node G_ref and trapezoid weights (N+1, 4): each
    node's cost is counted once, by the interval it starts, the last node by the last interval."""
    n = len(par) - 1
    out = np.zeros((n, NPAR))
    out[:, 0:3] = par[:-1, :3]
    out[:, 3:6] = par[1:, :3]
    out[:, 6] = par[:-1, 3]
    out[-1, 7] = par[-1, 3]
    return out


def rollout(x0: np.ndarray, u: np.ndarray, h: float) -> np.ndarray:
    """Node states from x0 under piecewise-constant controls, integrated exactly."""
    x = np.empty((len(u) + 1, NX))
    x[0] = x0
    for k in range(len(u)):
        x[k + 1] = integrate(x[k], u[k], h)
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
    for p, i in ((2, 1), (4, 2)):
        acc = us[:, i]
        cols += [xs[:, p] + xs[:, p + 1] * tau + acc * tau**2 / 2, xs[:, p + 1] + acc * tau, acc]
    return np.column_stack(cols)


