"""Motions of constant jerks on a uniform grid, as the follower commands them: exact states at
any time along them, and their samples for `verify`.

A state is the declaration's (ψ̇, ψ̈, φ, φ̇, φ̈, θ, θ̇, θ̈) with the arm's angle ψ beside it (which no
limit or G depends on, but plan.csv has).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from ..model.machine import Machine
from ..model.plan import Plan, make_plan
from ..model.problem import Method
from ..optimal.declaration import integrate, limits
from ..optimal.grid import Grid, dense, rollout

REST = 1e-3  # at rest: every rate (rad/s) and acceleration (rad/s²) and roll and pitch (rad) within this


def step(x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    """The state after dt s of constant jerks u (rad/s³) from x, exactly."""
    return np.array(integrate(x, u, dt), dtype=float)


def at_rest(x: np.ndarray, tol: float = REST) -> bool:
    """Whether x is at rest: arm stopped, roll and pitch upright and still (within tol)."""
    return bool(np.all(np.abs(x) <= tol))


_SERIES = (np.array([0, 2, 5]), np.array([1, 3, 6]), np.array([8, 4, 7]), np.array([11, 9, 10]))


def extremes(x: np.ndarray, u: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """The least and greatest (n, 3) of the arm's speed ψ̇ (rad/s), roll φ and pitch θ (rad) over
    each of n steps of h s from the states x (n, 8) under the jerks u (n, 3), exactly: the angle
    of a constant-jerk step is a cubic, the speed a parabola, each at its ends or where its
    derivative is zero within the step (where a check at sampled points can miss a peak)."""
    x, u = np.atleast_2d(x), np.atleast_2d(u)
    # each as p + v τ + a τ²/2 + j τ³/6: ψ̇ as (ψ̇, ψ̈, the arm's jerk, 0)
    xu = np.concatenate([x, u, np.zeros((len(x), 1))], axis=1)
    p, v, a, j = (xu[:, i] for i in _SERIES)
    # where the rate v + a τ + (j/2) τ² is zero: a line where j is 0, else a quadratic's roots
    flat = np.abs(j) < 1e-12
    disc = a * a - 2.0 * j * v
    root = np.sqrt(np.maximum(disc, 0.0))
    half_j = np.where(flat, 1.0, 0.5 * j)
    line = -v / np.where(a != 0.0, a, 1.0)
    roots = [np.where(flat, line, (-a + sign * root) / (2.0 * half_j)) for sign in (1.0, -1.0)]
    real = np.where(flat, a != 0.0, disc >= 0.0)
    taus = np.stack([np.zeros_like(p), np.full_like(p, h),
                     *(np.where(real & (r > 0.0) & (r < h), r, 0.0) for r in roots)], axis=-1)
    values = p[..., None] + taus * (v[..., None] + taus * (a[..., None] / 2 + taus * j[..., None] / 6))
    return values.min(axis=-1), values.max(axis=-1)


@lru_cache(maxsize=8)
def _ranges(m: Machine) -> tuple[np.ndarray, np.ndarray]:
    """Machine m's (low, high) of the arm's speed and the roll and pitch angles (±inf: none), the
    declared limits' own."""
    own = limits(m)
    low, high = zip(*(own[name] for name in ("arm.speed", "roll.angle", "pitch.angle")), strict=True)
    return np.array(low), np.array(high)


def ranges_hold(x: np.ndarray, u: np.ndarray, h: float, m: Machine) -> bool:
    """Whether the steps (extremes' x, u, h) keep machine m's arm speed and roll and pitch angle
    ranges everywhere along them, not only at sampled points."""
    lo, hi = extremes(x, u, h)
    low, high = _ranges(m)
    return bool(np.all(lo >= low) and np.all(hi <= high))


def sample_times(duration_s: float, rate_hz: float) -> np.ndarray:
    """Times (s) from 0 at rate_hz with the end as the last, in place of the one before where that
    is less than half a step before it (two samples a hair apart would make any difference
    quotient meaningless)."""
    step_s = 1.0 / rate_hz
    t = np.arange(0.0, duration_s, step_s)
    return np.append(t[:-1] if len(t) > 1 and duration_s - t[-1] < step_s / 2 else t, duration_s)


@dataclass(frozen=True)
class Path:
    """A motion from x0 under the jerks u (n, 3), each held h s, started offset s ago."""

    x0: np.ndarray
    u: np.ndarray
    h: float
    offset: float = 0.0

    @cached_property
    def nodes(self) -> np.ndarray:
        return rollout(self.x0, self.u, self.h)

    @property
    def duration_s(self) -> float:
        """What is left of it (s)."""
        return len(self.u) * self.h - self.offset

    def at(self, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """The state tau s from now and the jerks in force then (zero after its end)."""
        t = self.offset + tau
        k = int(min(max(t // self.h, 0), len(self.u) - 1))
        x = self.nodes[k]
        if t >= len(self.u) * self.h:
            return step(x, self.u[k], self.h), np.zeros(3)
        return step(x, self.u[k], t - k * self.h), self.u[k]

    def joints(self, tau: np.ndarray) -> np.ndarray:
        """The joint columns (len(tau), 9) ψ, ψ̇, ψ̈, φ, φ̇, φ̈, θ, θ̇, θ̈ (rad, rad/s, rad/s²) at the
        times tau (s from now), exactly, ψ the arm's turn from now; beyond its end, its end state
        held (as at) while the arm turns on at its end speed."""
        end = len(self.u) * self.h
        t = self.offset + np.append(0.0, tau)
        out = dense(Grid(0.0, self.h, len(self.u)), self.nodes, self.u, np.minimum(t, end))
        out[:, 0] += np.maximum(t - end, 0.0) * out[:, 1]
        out[:, 0] -= out[0, 0]  # from now, now past its end too
        return out[1:]

    def arm_turn(self, tau: float) -> float:
        """How far the arm turns (rad) in the next tau s."""
        return float(self.joints(np.array([tau]))[0, 0])

    def rests_from(self) -> float:
        """How soon (s from now) it is at rest at every node after (its duration where its end is not)."""
        moving = np.flatnonzero(~np.all(np.abs(self.nodes) <= REST, axis=1))
        if len(moving) and moving[-1] == len(self.u):
            return self.duration_s
        return max((moving[-1] + 1 if len(moving) else 0) * self.h - self.offset, 0.0)

    def later(self, tau: float) -> Path:
        """The same motion tau s on (its nodes, where known, not rolled out again)."""
        moved = Path(self.x0, self.u, self.h, self.offset + tau)
        if "nodes" in self.__dict__:  # cached_property's own slot
            moved.__dict__["nodes"] = self.__dict__["nodes"]
        return moved

    def guess(self, grid: Grid, tau: float = 0.0) -> np.ndarray:
        """Its states at grid's nodes, tau s from now (a warm start; held at its end beyond it)."""
        times = self.offset + tau + grid.h * np.arange(grid.n + 1)
        end = len(self.u) * self.h
        joints = dense(Grid(0.0, self.h, len(self.u)), self.nodes, self.u, np.minimum(times, end))
        x = np.delete(joints, 0, axis=1)  # the arm's angle out: the state
        x[times >= end, :] = self.at(self.duration_s)[0]
        return x

    def plan(self, machine: Machine, rate_hz: float, g_ref: np.ndarray | None = None) -> Plan:
        """What is left of it sampled at rate_hz (and at its end) as a plan, G demanded g_ref (3,)
        throughout (default 1 g upright), for verify; ψ the arm's turn from now (0 first)."""
        return _sampled(self, machine, rate_hz, g_ref)


@dataclass(frozen=True)
class Chain:
    """A motion of two parts: first (a Path of one step: the tracking's next cycle), then (a
    Path from where first ends: the stop), read as one Path is."""

    first: Path
    then: Path

    @property
    def x0(self) -> np.ndarray:
        return self.first.x0

    @property
    def duration_s(self) -> float:
        return self.first.duration_s + self.then.duration_s

    def at(self, tau: float) -> tuple[np.ndarray, np.ndarray]:
        lead = self.first.duration_s
        return self.first.at(tau) if tau < lead else self.then.at(tau - lead)

    def arm_turn(self, tau: float) -> float:
        lead = self.first.duration_s
        return self.first.arm_turn(min(tau, lead)) + (self.then.arm_turn(tau - lead) if tau > lead else 0.0)

    def rests_from(self) -> float:
        return self.first.duration_s + self.then.rests_from()

    def later(self, tau: float) -> Path | Chain:
        lead = self.first.duration_s
        return self.then.later(tau - lead) if tau >= lead - 1e-12 else Chain(self.first.later(tau), self.then)

    def plan(self, machine: Machine, rate_hz: float, g_ref: np.ndarray | None = None) -> Plan:
        """As Path.plan: what is left of it sampled at rate_hz and at its end."""
        return _sampled(self, machine, rate_hz, g_ref)

    def joints(self, tau: np.ndarray) -> np.ndarray:
        """As Path.joints: first's before its end, then's after, the arm's turn carried on."""
        tau = np.asarray(tau, dtype=float)
        lead = self.first.duration_s
        early = tau < lead
        out = np.empty((len(tau), 9))
        out[early] = self.first.joints(tau[early])
        out[~early] = self.then.joints(tau[~early] - lead)
        out[~early, 0] += self.first.arm_turn(lead)
        return out


def _sampled(motion: Path | Chain, machine: Machine, rate_hz: float, g_ref: np.ndarray | None) -> Plan:
    """What is left of motion sampled at rate_hz and at its end as a plan for machine, G demanded
    g_ref (3,) throughout (default 1 g upright)."""
    t = sample_times(motion.duration_s, rate_hz)
    ref = np.tile([0.0, 0.0, 1.0] if g_ref is None else g_ref, (len(t), 1))
    return make_plan(t, motion.joints(t), ref, machine, Method.FOLLOW)
