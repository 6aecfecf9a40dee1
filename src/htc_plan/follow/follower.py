"""The live follower: each control cycle, the next setpoint toward the G commanded now, with a
verified stop to rest always held from the state it commands.

    f = Follower(machine)                 # FollowSettings() unless given; at rest unless start given
    sp = f.step(t, (gx, gy, gz))          # every cycle: the setpoint for t + 1/rate_hz
    sp = f.step(t)                        # a cycle without a new command (the last one held)
    f.stop()                              # the controlled stop, from the next cycle on

Each cycle it solves the tracking horizon (`horizon.Horizon`: the command extrapolated and held,
or its preview with its trend carried on past its end, within the machine's reach) from the
current state (at exact rest, started there and not yet moved, a command that rest meets is
met by staying: _stays), takes one cycle of
its first jerks (or, where that step breaks a limit row, the last cycle's solution's next step),
checks that step's limit rows and those of the solution's next cycle after it, and plans and
checks the stop from where that next cycle ends (`horizon.Stopper`; from the step's end where
the next cycle breaks a limit row). Only then is the step commanded and the next cycle and the
stop after it held (a `motion.Chain`). Where the solve fails, the steps break a limit, no stop
is found or the cycle takes longer than its deadline, the follower plays the next cycle of what
it holds (checked already; first the last solution's next cycle, then the stop; from every
point on it the rest of it is a stop): a fall-back.
After FALLBACK_S s of fall-backs in a row, on stop(), and when no command has come for
watchdog_s, it follows what it holds to rest (after a tracking cycle: the last solution's next
cycle, checked on the machine's own onset limits, then the stop: the stop brakes one cycle
later), solving once a cycle for a stop that rests sooner (_sooner) and holding that one where
it is found and checked. Every switch is between motions of constant jerk from the same state,
so angle, rate and acceleration stay continuous.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..model.inverse import arm_k
from ..model.machine import Machine
from ..model.plan import achieved_g
from ..model.status import SolverStatus
from ..optimal.backends import Duals, Solution
from ..optimal.declaration import MARGIN, Terms, bounds, data, declared, features
from ..optimal.vectors import NPAR
from ..optimal.warmstart import quasi_static
from .horizon import ONSET_FACTORS, RETRY_ITERATIONS, Horizon, Stopper, peak_g, within_reach
from .motion import REST, Chain, Path, at_rest, ranges_hold, step
from .settings import FollowSettings

FALLBACK_S = 0.5  # s of fall-backs in a row (what is held followed all along) after which the follower stops
# the tracking solve runs to its tolerance or to max_iter iterations; the cycle's time cuts it
# short only past this share of the deadline, a guard: cut short at 0.1 of it, as before, 81 % of
# the solves of a spin-up from rest stopped after one iteration, and the motion depended on the
# machine's speed (its largest error 0.0015 g converged, 0.008 on the 20 ms cycle, 0.035 on 13 ms)
TRACK_SHARE = 0.4
STOP_SHARE = 0.75  # the stop's solve ends within this share (a stop not found by then: a fall-back)
COLD_ITERATIONS = 300  # the first stop's solve, from the start state with no earlier stop to start from
SPINNING = 0.05  # rad/s: an arm slower than this is taken for one at rest
DIP = 0.5  # a warm start that slows the arm below this share of the command's steady speed is a bounce
SOONER_RISE_G = 0.05  # a sooner stop's |G| may rise this far above the held one's highest (g)
HOLD_G = 1e-3  # at rest, a command within this of rest's G over the whole horizon is met by staying (g)


@dataclass(frozen=True)
class Setpoint:
    """What to command for time t: the joints (ψ, ψ̇, ψ̈, φ, φ̇, φ̈, θ, θ̇, θ̈; rad, rad/s, rad/s²),
    the jerks held until the next cycle (rad/s³), the G at the gimbal centre (g), the status
    ("tracking", "fallback", "stopping", "at rest") and the cycle's compute time (s)."""

    t: float
    joints: tuple[float, ...]
    jerks: tuple[float, float, float]
    g: tuple[float, float, float]
    status: str
    compute_s: float


@dataclass
class Counts:
    """What a follower's cycles came to: cycles, fall-backs (and why), deadline misses, stops and why."""

    cycles: int = 0
    fallbacks: int = 0
    late: int = 0
    reasons: dict[str, int] = field(default_factory=dict)
    stops: list[tuple[float, str]] = field(default_factory=list)  # (time s, why)
    compute_s: list[float] = field(default_factory=list)
    rest_at: float | None = None


class Follower:
    """The live follower of a machine (see the module's text)."""

    def __init__(self, machine: Machine, settings: FollowSettings | None = None, start: np.ndarray | None = None,
                 t0: float = 0.0) -> None:
        self.machine, self.settings = machine, settings or FollowSettings()
        s = self.settings
        n = max(1, round(s.horizon / s.control_step))
        self.track = Horizon(machine, s.horizon / n, n, s.max_iter, terms=Terms(steady_weight=s.steady_weight))
        self.stopper = Stopper(machine, onset_g_per_s=s.stop_onset_g_per_s or machine.stop_onset)
        self.x = np.zeros(8) if start is None else np.asarray(start, dtype=float).copy()
        self.psi, self.t = 0.0, t0
        self._turn = -1.0 if self.x[0] < -SPINNING else 1.0  # the way the arm turns (_one_way)
        self.command, self.slope = np.array([0.0, 0.0, 1.0]), np.zeros(3)  # g, g/s
        self.last_command_t = t0
        self.counts = Counts()
        self.stopping = False
        self.plan: Path | None = None  # the last tracking solution, from the current state
        f = features(machine, Terms())
        self.k_step, self.rows = data(machine, s.dt, Terms()), declared(f)
        self.lo, self.hi = bounds(self.k_step, margin=1.0, f=f)
        self._par = np.zeros(NPAR)  # the demand at a step's start, midpoint and end: no limit row reads it
        held, sol = self.stopper.plan(self.x, max_iter=COLD_ITERATIONS)
        if held is None:
            raise ValueError(f"no stop to rest from the start state (the stop's solve: {sol.status})")
        self.held: Path | Chain = held  # the stop held from the state commanded (Chain: after one more cycle)
        self.fail_next: str | None = None  # a failure to inject in the next cycle (tests)
        self._consecutive = 0  # fall-backs in a row
        self.max_fallbacks = max(1, round(FALLBACK_S * s.rate_hz))  # that many in a row: the stop
        self._next: tuple[np.ndarray, Path | Chain, Path | None] | None = None
        self._jerks = np.zeros(3)
        self._stop_warm: Path | None = None  # the last stop solve's point (found or not), from its start
        self._stop_duals: Duals | None = None  # the last stop found's multipliers (None after one not found)
        self._last_reason: str | None = None  # why the last cycle fell back (None: it tracked)
        self._cycle_start = 0.0  # perf_counter time the cycle began
        self._no_sooner = 0.0  # in a stop: no stop rests sooner than this, s from now, that was found
        self._stop_peak: float | None = None  # in a stop: the held stop's highest |G| when the stop began (g)
        # (cycle start s, the arm's angle then rad, the motion over the cycle from its offset)
        self.trace: list[tuple[float, float, Path | Chain]] = []
        # one tracking solve before the first cycle, its answer unused: a process's first solve
        # of a horizon builds what later ones reuse, and cut short by the first cycle's time
        # (at a tenth of it) it kicked soyuz-ballistic-reentry's start at rest by 0.0047 g
        self._tracking_solve(within_reach(self._extrapolated(), machine))

    def stop(self, why: str = "stop commanded") -> None:
        """Follow what is held to rest from the next cycle on (after a tracking cycle: the last
        solution's next cycle, then the stop from there)."""
        if not self.stopping:
            self.stopping = True
            self.counts.stops.append((self.t, why))

    def step(self, t: float, g: tuple[float, float, float] | np.ndarray | None = None,
             preview: np.ndarray | None = None) -> Setpoint:
        """The setpoint for t + 1/rate_hz from the command at t (None: none came this cycle);
        preview: G commanded at the tracking horizon's nodes and midpoints, (2n+1, 3), where known
        (those past preview_s are not read: _carried)."""
        s = self.settings
        start = self._cycle_start = time.perf_counter()
        self.counts.cycles += 1
        if g is not None:
            g = np.asarray(g, dtype=float)
            gap = t - self.last_command_t
            self.slope = (g - self.command) / gap if gap > 0 and self.counts.cycles > 1 else np.zeros(3)
            self.command, self.last_command_t = g, t
        elif t - self.last_command_t > s.watchdog_s:
            self.stop(f"no command for {s.watchdog_s:g} s")
        if self.stopping:
            return self._along_held("at rest" if self.counts.rest_at is not None else "stopping", start)
        reason = self.fail_next or self._try(preview)
        self.fail_next, self._last_reason = None, reason
        elapsed = time.perf_counter() - start
        if reason is None and elapsed > s.deadline:
            reason, self.counts.late = "late", self.counts.late + 1
        if reason is None:
            x1, self.held, self.plan = self._next
            self._advance(Path(self.x, self._jerks[None, :], s.dt), x1)
            self._consecutive = 0
            return self._setpoint(self._jerks, "tracking", start)
        self.counts.fallbacks += 1
        self.counts.reasons[reason] = self.counts.reasons.get(reason, 0) + 1
        self._consecutive += 1
        if self._consecutive >= self.max_fallbacks:
            self.stop(f"{self.max_fallbacks} fall-backs in a row ({reason})")
        # after the last solution's next cycle (the held Chain's first part), the rest of that
        # solution is from where it leads still
        self.plan = self.plan.later(s.dt) if isinstance(self.held, Chain) and self.plan is not None else None
        return self._along_held("fallback", start)

    def _try(self, preview: np.ndarray | None) -> str | None:
        """One cycle's candidate: None when it is ready in self._next, else why not."""
        s, hz = self.settings, self.track
        g = within_reach(self._carried(preview) if preview is not None else self._extrapolated(),
                         self.machine)
        if self._stays(g):  # the held stop is one from here still
            self._next, self._jerks, self._stop_warm = (self.x.copy(), self.held, None), np.zeros(3), None
            return None
        try:
            sol = self._tracking_solve(g, self._cycle_start + TRACK_SHARE * s.deadline)
            plan: Path | None = Path(self.x, sol.u, hz.h) if np.all(np.isfinite(sol.u)) else None
        except Exception:  # noqa: BLE001 - a solver fault is a fall-back, never a crash
            plan = None
        # this cycle's solution, else the last one's (from the state it led to: this one), each
        # first step checked on every limit row
        candidates = [p for p in (plan, self.plan) if p is not None]
        if not candidates:
            return "solver error"
        for plan in candidates:
            u = plan.at(0.0)[1]
            x1 = step(self.x, u, s.dt)
            if self._step_keeps_limits(self.x, x1, u):
                break
        else:
            return "step breaks a limit"
        # the held stop starts one cycle further on, after the next cycle of the same solution
        # where that keeps the limits too: a cycle that falls back plays that cycle, and only one
        # that falls back again starts the stop (a lone fall-back, a late cycle, had braked the
        # arm: 0.15-0.22 g of error on gor-9g, suborbital-blue and burton-sacm-65deg)
        u2 = plan.at(s.dt)[1]
        x2 = step(x1, u2, s.dt)
        lead = Path(x1, u2[None, :], s.dt) if self._step_keeps_limits(x1, x2, u2) else None
        x_stop = x2 if lead is not None else x1
        warm = self._stop_warm if self._stop_warm is not None else self.held
        budget = RETRY_ITERATIONS if self._last_reason == "no stop" else None
        stop, stop_sol = self.stopper.plan(x_stop, warm.later(s.dt), budget,
                                           deadline=self._cycle_start + STOP_SHARE * s.deadline, duals=self._stop_duals)
        # the next stop starts from this one's point, found or not: a stop that needs more
        # iterations than a cycle's gets them over the cycles that follow
        finite = np.all(np.isfinite(stop_sol.u))
        self._stop_warm = stop if stop is not None else Path(x_stop, stop_sol.u, self.stopper.horizon.h) if finite \
            else None
        # the multipliers too, from a stop found: the next cycle's stop is nearly the same problem
        # (2 against 5 iterations at the median on random streams); after one not found, afresh
        self._stop_duals = stop_sol.duals if stop is not None else None
        if stop is None:
            return "no stop"
        self._next, self._jerks = (x1, stop if lead is None else Chain(lead, stop), plan.later(s.dt)), u
        return None

    def _stays(self, g: np.ndarray) -> bool:
        """Whether the follower, at rest, stays there: G demanded g over the horizon is within HOLD_G
        of rest's (0, 0, 1). Rest then tracks it within HOLD_G, while solves from rest, its |G| flat in
        the arm's speed there, move the arm off it: 0.08 rad/s and 0.0011 g off rest's G within 2 s
        of 1 g, converged; cut short at a tenth of the cycle, soyuz-ballistic-reentry's 5 s at rest
        kicked by 0.005-0.05 g)."""
        return not np.any(self.x) and float(np.abs(g - (0.0, 0.0, 1.0)).max()) <= HOLD_G

    def _extrapolated(self) -> np.ndarray:
        """The command over the horizon's nodes and midpoints (2n+1, 3) where nothing of its future
        is known: moving on at its last rate of change for extrapolate_s, then held."""
        tau = np.minimum(self.track.times, self.settings.extrapolate_s)[:, None]
        return self.command + self.slope * tau

    def _tracking_solve(self, g: np.ndarray, deadline: float = math.inf) -> Solution:
        """The tracking horizon solved from the current state for G demanded g at its times, held
        one way round (the way settled before the warm start, which turns the arm that way)."""
        at_end = self._one_way()
        return self.track.solve(self.x, g, self._guess(g), ONSET_FACTORS, at_end=at_end, end_from=0,
                                deadline=deadline)

    def _one_way(self) -> tuple[tuple[str, float, float], ...]:
        """The tracking horizon's arm speed held to the way the arm turns (positive from rest; a
        new way only once it turns faster than SPINNING: a speed a hair across zero, from a
        step cut short, would flip it back and forth): |G| is the same either way round, and
        an arm that reverses passes through 1 g; without it a solve cut short at its time share
        could start a swing (the arm braked hard through zero, its tangential load standing in
        for the spin's), as on suborbital-blue with 0.5 s of preview, 1.47 against 0.022 g."""
        if abs(self.x[0]) > SPINNING:
            self._turn = math.copysign(1.0, self.x[0])
        top = (self.machine.arm.max_speed or math.inf) * MARGIN  # as the declared bound keeps it
        return (("arm.speed", -top, 0.0),) if self._turn < 0 else (("arm.speed", 0.0, top),)

    def _carried(self, preview: np.ndarray) -> np.ndarray:
        """The command over the horizon's nodes and midpoints (2n+1, 3) from its preview there: as
        previewed up to preview_s (what the preview gives later is not looked at), then carried
        on at the preview's last rate of change until it has moved preview_trend_g_per_s ×
        preview_s, then held: a scripted profile's ramp mostly goes on, for how long is not known,
        so the farther the command is known ahead the farther its trend is trusted."""
        times, s = self.track.times, self.settings
        known = int(np.searchsorted(times, s.preview_s + 1e-9)) - 1
        g = np.asarray(preview, dtype=float).copy()
        if known < 1:  # nothing of its future known: held
            g[1:] = g[0]
            return g
        slope = (g[known] - g[known - 1]) / (times[known] - times[known - 1])
        speed = float(np.linalg.norm(slope))
        reach = s.preview_trend_g_per_s * s.preview_s / speed if speed > 0 else 0.0
        g[known + 1:] = g[known] + slope * np.minimum(times[known + 1:] - times[known], reach)[:, None]
        return g

    def _guess(self, g: np.ndarray) -> np.ndarray:
        """The warm start at the horizon's nodes: the last solution one cycle on; where there is
        none, where the arm rests in it while the command asks it to spin (rest is a stationary
        point of the tracking error: |G| is flat in the arm's speed there), or where it bounces
        (slows the arm to under DIP of the command's steady speed and speeds it up again: braked
        toward rest, its tangential load standing in for the spin's, to turn back since it is
        held to one way round), the steady states of the command (quasi-static)."""
        last = self.plan.guess(self.track.grid, self.settings.dt) if self.plan is not None else None
        m = self.machine
        if last is None:
            return self._steady(g)
        speed = np.abs(last[:, 0])
        wanted = arm_k(g[::2], m.arm_length_m, m.gravity_m_per_s2) ** 0.25  # the steady spin's (6.9, ψ̈ = 0)
        if speed.max() <= SPINNING:
            return last if wanted.max() <= SPINNING else self._steady(g)
        low = 1 + int(np.argmin(speed[1:]))  # a bounce: slowed to its least, under DIP, then up again
        bounce = (speed[low] < DIP * wanted[low]) & (wanted[low] > SPINNING) & (speed[low] < speed[0]) & (
            speed[low:].max() > speed[low] + SPINNING)
        return self._steady(g) if bounce else last

    def _steady(self, g: np.ndarray) -> np.ndarray:
        """The command's steady states at the horizon's nodes, the arm turning the way it turns."""
        steady = quasi_static(self.machine, g[::2])
        steady[:, 0] *= self._turn
        return steady

    def _step_keeps_limits(self, x0: np.ndarray, x1: np.ndarray, u: np.ndarray) -> bool:
        """Whether the cycle's step from x0 to x1 under jerks u keeps every declared limit row (start,
        midpoint, end; the demand enters none), and the arm's speed and the cabin's angle ranges
        all along it."""
        rows = np.asarray(self.rows.values(x0, u, x1, self._par, self.k_step), dtype=float).ravel()
        return bool(np.all(rows >= self.lo) and np.all(rows <= self.hi)) and ranges_hold(x0, u, self.settings.dt,
                                                                                          self.machine)

    def _along_held(self, status: str, start: float) -> Setpoint:
        """The next cycle of what is held (a Chain's first part, or the stop's; the rest of it is a
        stop from there); where a stop
        reaches rest (every rate, acceleration and angle within motion.REST), or at its end, they
        are set to zero and held."""
        dt = self.settings.dt
        x1, u = self.held.at(dt)
        moved = self.held
        if self.held.duration_s <= dt + 1e-12 or (self.stopping and at_rest(x1)):
            x1, u = np.where(np.abs(x1) <= REST, 0.0, x1), np.zeros(3)
            if at_rest(x1) and self.counts.rest_at is None:
                self.counts.rest_at = self.t + dt
            self.held = Path(x1, np.zeros((1, 3)), dt)
        else:
            self.held = self.held.later(dt)
            if self.stopping:
                self._sooner(x1, start)
        self._advance(moved, x1)
        if self.counts.rest_at is not None:
            status = "at rest"
        return self._setpoint(u, status, start)

    def _sooner(self, x1: np.ndarray, start: float) -> None:
        """In a stop, a stop from x1 (where the held one goes on from) that rests sooner, sought by
        halving: rest from the node halfway between the soonest not found and the held stop's rest.
        Held in its place when it keeps every limit row, rests from that node on and gives no
        |G| more than SOONER_RISE_G above the highest of the stop held when the stop began
        (braking the arm harder adds its tangential G: a sooner stop is not one that presses the
        trainee harder); else, where its solve ran to its end (not cut short by the cycle's
        time), that node is the soonest not found. One solve a cycle until the two are a control
        step apart."""
        hz, dt = self.stopper.horizon, self.settings.dt
        if self._stop_peak is None:
            self._stop_peak = peak_g(self.held, self.machine)
        self._no_sooner = max(self._no_sooner - dt, 0.0)
        rest = self.held.rests_from()
        node = math.ceil(round((self._no_sooner + rest) / 2 / hz.h, 9))
        deadline = start + STOP_SHARE * self.settings.deadline
        if node * hz.h >= rest - 1e-9 or time.perf_counter() >= deadline:
            return
        try:
            sooner, sol = self.stopper.plan(x1, self.held, RETRY_ITERATIONS, deadline, rest_from=node)
        except Exception:  # noqa: BLE001 - a solver fault leaves the held stop, never a crash
            return
        if sooner is not None and peak_g(sooner, self.machine) <= self._stop_peak + SOONER_RISE_G:
            self.held = sooner
        elif sol.status is not SolverStatus.TIME_LIMIT:
            self._no_sooner = node * hz.h

    def _advance(self, path: Path | Chain, x1: np.ndarray) -> None:
        """One cycle along path (its first dt s from its offset) to the state x1."""
        dt = self.settings.dt
        self.trace.append((self.t, self.psi, path))
        self.psi += path.arm_turn(dt)
        self.x, self.t = x1, self.t + dt

    def _setpoint(self, u: np.ndarray, status: str, start: float) -> Setpoint:
        joints = np.concatenate([[self.psi], self.x])
        g = achieved_g(joints[None, :], self.machine)[0]
        took = time.perf_counter() - start
        self.counts.compute_s.append(took)
        return Setpoint(self.t, tuple(joints.tolist()), tuple(np.asarray(u, float).tolist()),  # type: ignore[arg-type]
                        tuple(g.tolist()), status, took)  # type: ignore[arg-type]
