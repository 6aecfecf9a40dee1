"""The declared problem over a short horizon from any state, solved by the banded method: the
follower's tracking horizon and its stop.

Both are the optimal planner's declared problem (`optimal.declaration`: the same cost, the same
limit rows by name) on a fixed grid of n intervals of h s from the state the follower is about
to command, so that one compiled back-end serves every cycle; only the start state, the demand
over the horizon and the warm start change.

- Tracking: G demanded over the horizon (the command held, or its preview).
- Stop: |G| brought down to 1 g along the cabin's z axis at the stop's onset rate, with the
  last END_INTERVALS intervals' arm speed and acceleration, roll and pitch angles and
  accelerations bounded to ±REST: rest at the end (two nodes with angle and acceleration zero
  leave no rate on the interval between). Its onset limits are the machine's, or the gentler
  stop onset, times ONSET_MARGIN, so that what the rows allow at nodes and midpoints holds between.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..checks.verify import Verification, verify
from ..model.machine import AXES, Machine
from ..model.problem import Solver
from ..optimal.backends import Banded, Options, Solution, Task
from ..optimal.declaration import Terms, data
from ..optimal.grid import Grid
from ..optimal.vectors import Reference, State
from .motion import REST, Path

ONSET_MARGIN = 0.9  # a stop's onset rows at this share of its onset limit
TOL = 1e-6


def references(g: np.ndarray) -> np.ndarray:
    """Stage parameters (n, NPAR) from G at the nodes and midpoints (2n+1, 3), in time order."""
    return Reference.stack(start=g[:-1:2], mid=g[1::2], end=g[2::2])


@dataclass
class Horizon:
    """The declared problem on Grid(0, h, n) for machine m, by the banded method (max_iter each solve)."""

    machine: Machine
    h: float
    n: int
    max_iter: int

    def __post_init__(self) -> None:
        self.grid = Grid(0.0, self.h, self.n)
        terms = Terms()
        self.k = data(self.machine, self.h, terms)
        self.backend = Banded(self.machine, self.grid, terms, Options(Solver.BANDED, self.max_iter, TOL, None, False))

    @property
    def times(self) -> np.ndarray:
        """The nodes and midpoints (2n+1,) from now (s)."""
        return self.h / 2 * np.arange(2 * self.n + 1)

    def solve(self, x0: np.ndarray, g: np.ndarray, guess: np.ndarray,
              factors: dict[str, float] | None = None, at_end: tuple = ()) -> Solution:
        """From state x0, G demanded g at self.times (2n+1, 3), warm-started at node states guess."""
        task = Task(self.grid, self.k, references(g), x0, at_end=at_end)
        guess = guess.copy()
        guess[0] = x0
        return self.backend.solve(task, guess, np.zeros((self.n, 3)), factors or {})


class Stopper:
    """The stop from any state: a Horizon of at most `seconds` s with rest at its end, each stop
    verified on the output grid before it is handed out."""

    def __init__(self, machine: Machine, h: float = 0.2, seconds: float | None = None,
                 onset_g_per_s: float | None = None, check_hz: float = 100.0, max_iter: int = 30) -> None:
        self.machine = machine
        self.onset = onset_g_per_s or machine.gz.max_onset  # |G| falls along z in a stop
        seconds = seconds or stop_seconds(machine, self.onset)
        self.horizon = Horizon(machine, h, max(2, math.ceil(seconds / h)), max_iter)
        self.factors = {f"{a}.onset": ONSET_MARGIN * min(1.0, self.onset / axis.max_onset)
                        for a, axis in zip(AXES, machine.axes, strict=True)}
        self.check_hz = check_hz
        # two nodes within ±b of an angle, their accelerations within ±b: the rate between is within ~2b/h
        b = {"arm.speed": REST / 4, "arm.acceleration": REST / 4, "roll.angle": REST * h / 4,
             "roll.acceleration": REST / 4, "pitch.angle": REST * h / 4, "pitch.acceleration": REST / 4}
        self.at_end = tuple((name, -v, v) for name, v in b.items())

    def demand(self, x0: np.ndarray) -> np.ndarray:
        """|G| from x0's down to 1 g at the stop's onset rate, along z (2n+1, 3)."""
        from ..model.kinematics import cabin_g

        s, m = State.of(x0), self.machine
        g0 = float(np.linalg.norm(cabin_g(s.psi_d, s.psi_dd, s.phi, s.theta, m.arm_length_m, m.gravity_m_per_s2)))
        mag = np.maximum(g0 - ONSET_MARGIN * self.onset * self.horizon.times, 1.0)
        return np.column_stack([np.zeros_like(mag), np.zeros_like(mag), mag])

    def plan(self, x0: np.ndarray, warm: Path | None = None) -> tuple[Path | None, Solution, Verification | None]:
        """The stop from x0 (None where the solve fails or the stop breaks a limit), the solve and
        the stop's verification; warm: an earlier stop, as the guess."""
        hz = self.horizon
        guess = warm.guess(hz.grid) if warm is not None else np.tile(x0, (hz.n + 1, 1))
        sol = hz.solve(x0, self.demand(x0), guess, self.factors, self.at_end)
        if not sol.converged:
            return None, sol, None
        path = Path(x0, sol.u, hz.h)
        checked = verify(path.plan(self.machine, self.check_hz), self.machine)
        return (path if checked.ok else None), sol, checked


def stop_seconds(m: Machine, onset: float) -> float:
    """A stop horizon (s) long enough from anywhere the machine goes: |G| from its top down to 1 g
    at the onset rate, the arm from its top speed to rest at a third of its acceleration, and 2 s."""
    top = m.arm.max_speed or 4.0
    return (m.max_g_magnitude - 1.0) / (ONSET_MARGIN * onset) + 3.0 * top / m.arm.max_acceleration + 2.0
