"""The declared problem over a short horizon from any state, solved by the banded method: the
follower's tracking horizon and its stop.

Both are the optimal planner's declared problem (`optimal.declaration`: the same cost, the same
limit rows by name) on a fixed grid of n intervals of h s from the state the follower is about
to command, so that one compiled back-end serves every cycle; only the start state, the demand
over the horizon and the warm start change.

- Tracking: G demanded over the horizon (the command held, or its preview).
- Stop: |G| brought down to 1 g at the stop's onset rate (the Gz limit, or a machine file's
  gentler one), its direction turning to the cabin's z axis, with the last END_INTERVALS
  intervals' arm speed and acceleration, roll and pitch angles and accelerations bounded to
  ±REST: rest at the end (two nodes with angle and acceleration zero leave no rate on the
  interval between).
Both keep the onset limits times ONSET_MARGIN, so that what the rows allow at nodes and
midpoints holds between, and so that every state the tracking reaches is one a stop can start
from (a stop held to a lower share than the tracking would find none where the tracking ran
near its limit). A machine file's gentler stop onset holds the stop's rows to it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..model.kinematics import cabin_g, g_magnitude_squared
from ..model.machine import AXES, Machine
from ..model.problem import Solver
from ..optimal.backends import Banded, Duals, Options, Solution, Task
from ..optimal.buffered import Buffered
from ..optimal.declaration import Terms, bounds, data, declared, features
from ..optimal.grid import Grid, dense, rollout
from ..optimal.vectors import NPAR, Reference, State
from .motion import REST, Path, at_rest, ranges_hold

ONSET_MARGIN = 0.95  # the tracking's and the stop's onset rows at this share of the onset limits
ONSET_FACTORS = {f"{a}.onset": ONSET_MARGIN for a in AXES}
TOL = 1e-6  # the tracking horizon's tolerance
STOP_STEP_S = 0.2  # the stop's control step (s): a stop needs to be feasible and smooth, not optimal
STOP_TOL = 1e-4
REST_WEIGHT = 3.0  # the stop's weight on the distance from rest (declaration.Terms.rest_weight), g²·s per unit
STOP_ITERATIONS = 8  # a cycle's stop solve (warm-started from the last cycle's stop)
RETRY_ITERATIONS = 25  # the stop solve's limit in the cycle after one that found no stop


def references(g: np.ndarray) -> np.ndarray:
    """Stage parameters (n, NPAR) from G at the nodes and midpoints (2n+1, 3), in time order."""
    return Reference.stack(start=g[:-1:2], mid=g[1::2], end=g[2::2])


REACH = 0.98  # a demand is tracked within this share of each G range and of the top |G|


def within_reach(g: np.ndarray, m: Machine, share: float = REACH) -> np.ndarray:
    """G demanded (k, 3) brought within share of each of machine m's G ranges and of the arm's top
    |G|: a demand the machine cannot give is tracked as the nearest it can (a horizon asked for
    more starts infeasible, and its first iterations' steps break the limits it cannot meet)."""
    low = np.array([a.min_g for a in m.axes]) * share
    high = np.array([a.max_g for a in m.axes]) * share
    g = np.clip(g, low, high)
    mag = np.linalg.norm(g, axis=1, keepdims=True)
    top = m.max_g_magnitude * share if m.arm.max_speed else np.inf
    return np.where(mag > top, g * top / np.maximum(mag, 1e-12), g)


@dataclass
class Horizon:
    """The declared problem on Grid(0, h, n) for machine m, by the banded method (max_iter each solve)."""

    machine: Machine
    h: float
    n: int
    max_iter: int
    tol: float = TOL
    terms: Terms = Terms()

    def __post_init__(self) -> None:
        self.grid = Grid(0.0, self.h, self.n)
        terms = self.terms
        self.k = data(self.machine, self.h, terms)
        options = Options(Solver.BANDED, self.max_iter, self.tol, None, False)
        # one evaluation thread: over a few tens of intervals, handing chunks to a second thread
        # costs more than it saves (the verification replay's cycle p99 5.3 -> 4.7 ms)
        self.backend = Banded(self.machine, self.grid, terms, options, threads=1)

    @property
    def times(self) -> np.ndarray:
        """The nodes and midpoints (2n+1,) from now (s)."""
        return self.h / 2 * np.arange(2 * self.n + 1)

    def solve(self, x0: np.ndarray, g: np.ndarray, guess: np.ndarray, factors: dict[str, float] | None = None,
              at_end: tuple = (), max_iter: int | None = None, deadline: float = math.inf,
              end_from: int | None = None, duals: Duals | None = None) -> Solution:
        """From state x0, G demanded g at self.times (2n+1, 3), warm-started at node states guess
        (and at duals, the rows' multipliers, where given); at_end, end_from: bounds of named rows
        at the end (backends.Task); max_iter: this solve's iteration limit (default the
        horizon's); deadline: the perf_counter time it ends by, converged or not."""
        task = Task(self.grid, self.k, references(g), x0, deadline=deadline, at_end=at_end, end_from=end_from,
                    duals=duals)
        guess = guess.copy()
        guess[0] = x0
        options = self.backend.options
        self.backend.options = replace(options, max_iter=max_iter or self.max_iter)
        try:
            return self.backend.solve(task, guess, np.zeros((self.n, 3)), factors or {})
        finally:
            self.backend.options = options


SUBSTEPS = 8  # a stop's limit rows are checked on this many sub-steps of each control step


class RowCheck:
    """Every declared limit row (by name, the machine's own bounds, no margin) of motions of n
    intervals of h s, evaluated on SUBSTEPS sub-steps of each, at their start, midpoint and end:
    the onset rates, G ranges, arm speed, joint accelerations, angles and jerks (and the cabin's
    motion where the machine limits it) of the exact polynomials, about 60 points a second, and
    the arm's speed and the roll and pitch ranges at their exact peaks (motion.ranges_hold: a
    peak between sampled points broke pitch's range by 3e-4 rad on push-pull-banks); factors:
    limits held lower by name (a stop's gentler onset)."""

    def __init__(self, machine: Machine, h: float, n: int, factors: dict[str, float] | None = None) -> None:
        self.sub, self.machine = h / SUBSTEPS, machine
        f = features(machine, Terms())
        k = data(machine, self.sub, Terms())
        self.fn = Buffered(declared(f).values, n * SUBSTEPS, [k], threads=1)
        self.lo, self.hi = bounds(k, factors, margin=1.0, f=f)
        self.par = np.zeros((n * SUBSTEPS, NPAR))  # the demand enters no limit row

    def holds(self, path: Path) -> bool:
        u = np.repeat(path.u, SUBSTEPS, axis=0)
        x = rollout(path.x0, u, self.sub)
        rows = self.fn(x[:-1], u, x[1:], self.par)[0]
        return (bool(np.all(rows >= self.lo) and np.all(rows <= self.hi))
                and ranges_hold(path.nodes[:-1], path.u, path.h, self.machine))


class Stopper:
    """The stop from any state: a Horizon of at most `seconds` s with rest at its end, each stop
    checked on every limit row (RowCheck) and for rest at its end before it is handed out."""

    def __init__(self, machine: Machine, h: float = STOP_STEP_S, seconds: float | None = None,
                 onset_g_per_s: float | None = None, max_iter: int = STOP_ITERATIONS,
                 rest_weight: float = REST_WEIGHT) -> None:
        self.machine = machine
        self.onset = onset_g_per_s or machine.gz.max_onset  # |G| falls along z in a stop
        seconds = seconds or stop_seconds(machine, self.onset)
        n = max(2, math.ceil(seconds / h))
        self.horizon = Horizon(machine, h, n, max_iter, STOP_TOL, Terms(rest_weight=rest_weight))
        # each axis's onset limit held to the stop's onset where that is gentler (a machine file's)
        gentle = {f"{a}.onset": min(1.0, self.onset / axis.max_onset)
                  for a, axis in zip(AXES, machine.axes, strict=True)}
        # the solve's: the tracking's (ONSET_FACTORS: a state it reaches is one a stop can start
        # from), lowered by a gentler stop onset, and then a stop may not be found from a fast
        # transient (the follower falls back along the gentle stop it holds)
        self.factors = {name: ONSET_MARGIN * share for name, share in gentle.items()}
        # the check's: the machine's own limits, and the gentler stop onset where there is one
        self.check = RowCheck(machine, self.horizon.h, self.horizon.n, gentle)
        # two nodes within ±b of an angle, their accelerations within ±b: the rate between is within ~2b/h
        b = {"arm.speed": REST / 4, "arm.acceleration": REST / 4, "roll.angle": REST * h / 4,
             "roll.acceleration": REST / 4, "pitch.angle": REST * h / 4, "pitch.acceleration": REST / 4}
        self.at_end = tuple((name, -v, v) for name, v in b.items())

    def demand(self, x0: np.ndarray) -> np.ndarray:
        """|G| from x0's down to 1 g at the stop's onset rate (2n+1, 3), its direction turning from
        x0's G to the cabin's z axis as it falls (all along z at 1 g): the cabin is not asked to
        swing a load across its axes at the stop's start."""
        s, m = State.of(x0), self.machine
        g0 = np.array(cabin_g(s.psi_d, s.psi_dd, s.phi, s.theta, m.arm_length_m, m.gravity_m_per_s2), dtype=float)
        size = float(np.linalg.norm(g0))
        mag = np.maximum(size - ONSET_MARGIN * self.onset * self.horizon.times, 1.0)
        share = (size - mag) / (size - 1.0) if size > 1.0 + 1e-9 else np.ones_like(mag)  # 0 at the start, 1 at 1 g
        way = (1.0 - share)[:, None] * (g0 / max(size, 1e-12)) + share[:, None] * np.array([0.0, 0.0, 1.0])
        return mag[:, None] * way / np.maximum(np.linalg.norm(way, axis=1, keepdims=True), 1e-12)

    def plan(self, x0: np.ndarray, warm: Path | None = None, max_iter: int | None = None,
             deadline: float = math.inf, rest_from: int | None = None, duals: Duals | None = None
             ) -> tuple[Path | None, Solution]:
        """The stop from x0 (None where the solve gives no finite point, or its point breaks a limit
        row or ends away from rest: a point short of the optimum that keeps them is a stop all the
        same) and the solve; warm: an earlier stop, as the guess; max_iter: this solve's limit;
        deadline: the perf_counter time the solve ends by; rest_from: the node from which it is
        to be at rest (default: the last END_INTERVALS intervals); duals: an earlier stop's
        multipliers to start from."""
        hz = self.horizon
        guess = warm.guess(hz.grid) if warm is not None else np.tile(x0, (hz.n + 1, 1))
        # the rest rows bound an interval's end: rest from node j is interval j - 1's on
        if rest_from is not None and not 1 <= rest_from <= hz.n:
            raise ValueError(f"rest_from {rest_from}: a node from 1 to {hz.n}")
        end_from = None if rest_from is None else rest_from - 1
        sol = hz.solve(x0, self.demand(x0), guess, self.factors, self.at_end, max_iter, deadline, end_from, duals)
        if not np.all(np.isfinite(sol.u)):  # converged or not: a stop is wanted feasible, not optimal
            return None, sol
        path = Path(x0, sol.u, hz.h)
        rests = [path.at(path.duration_s)[0]] if rest_from is None else path.nodes[rest_from:]
        ok = self.check.holds(path) and all(at_rest(x) for x in rests)
        return (path if ok else None), sol


def peak_g(path: Path, m: Machine) -> float:
    """The highest |G| (g) along what is left of path, from now on, sampled SUBSTEPS times each
    of its steps and at its end (|G| is the arm's alone: its speed and acceleration)."""
    end = len(path.u) * path.h
    t = np.append(np.arange(path.offset, end, path.h / SUBSTEPS), end)
    joints = dense(Grid(0.0, path.h, len(path.u)), path.nodes, path.u, t)
    return float(np.sqrt(np.max(g_magnitude_squared(joints[:, 1], joints[:, 2], m.arm_length_m,
                                                    m.gravity_m_per_s2))))


def stop_seconds(m: Machine, onset: float) -> float:
    """A stop horizon (s) long enough from anywhere the machine goes: |G| from its top down to 1 g
    at the onset rate, the arm from its top speed to rest at two thirds of its acceleration, and
    1.5 s (HTC-07: 4.94 s, 25 steps of 0.2 s; a stop is found from a steady 15.5 g, and a
    commanded one rests sooner, ~1.5 s from 9 g; at the 7.8 s before, a cycle's stop solve took
    0.87 against 0.73 ms at the median and 3.4 against 3.1 ms in the slowest 1 % of cycles, and
    the random streams fell back 133 against 173 times in 15,000 cycles: benchmarks/RESULTS.md)."""
    top = m.arm.max_speed or 4.0
    return (m.max_g_magnitude - 1.0) / (ONSET_MARGIN * onset) + 1.5 * top / m.arm.max_acceleration + 1.5
