"""A problem's demand replayed as a live command stream: the follower sees each command only at
its time (and preview_s ahead where asked), cycle after cycle; after the demand's end, and at
stop_at, it stops; the motion it commanded, sampled at the problem's output rate, is the plan.
After the demand's end there is nothing to follow: the plan's demanded G is the stop's own G
there (during a stop at stop_at, within the demand, it is the demand).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..model.plan import Plan, achieved_g, make_plan
from ..model.problem import Method, Problem
from ..optimal.warmstart import initial_state
from .follower import Follower
from .horizon import within_reach
from .settings import FollowSettings

AFTER_S = 30.0  # the longest a stop after the demand's end is followed for


def errors(plan: Plan, problem: Problem) -> dict[str, float]:
    """The largest and RMS |G − demand| (g) of plan over the demand's own time, and the same
    against the demand clipped to the machine's G ranges and scaled to its top |G|
    (horizon.within_reach; the two differ only where the demand leaves them)."""
    inside = plan.t <= float(problem.demand.t[-1]) + 1e-9
    out: dict[str, float] = {}
    for suffix, ref in (("", plan.g_ref), ("_in_range", within_reach(plan.g_ref, problem.machine, 1.0))):
        err = np.linalg.norm(plan.g - ref, axis=1)[inside]
        out[f"max_error{suffix}_g"] = float(err.max()) if err.size else 0.0
        out[f"rms_error{suffix}_g"] = float(np.sqrt(np.mean(err**2))) if err.size else 0.0
    return out


def report(r: Replay, problem: Problem) -> dict[str, object]:
    """summary.json's follow block: cycle rate, horizon, preview, compute time per cycle, deadline
    misses, fall-backs and why, stops and why, time to rest, the tracking over the demand, and the
    live baseline's on the same commands (baseline.py) with the limits it breaks."""
    from ..checks.verify import verify
    from .baseline import live_baseline

    f, s = r.follower, r.follower.settings
    c = np.array(f.counts.compute_s) * 1e3
    base = live_baseline(problem)
    checked = verify(base, problem.machine)
    last_stop = f.counts.stops[-1][0] if f.counts.stops else None
    return {
        "rate_hz": s.rate_hz, "horizon_s": s.horizon, "control_dt_s": s.control_step, "preview_s": s.preview_s,
        "watchdog_s": s.watchdog_s, "cycles": f.counts.cycles,
        "compute_ms": {"p50": float(np.median(c)), "p99": float(np.percentile(c, 99)), "max": float(c.max())},
        "deadline_s": s.deadline, "deadline_misses": f.counts.late, "fallbacks": f.counts.fallbacks,
        "fallback_reasons": dict(f.counts.reasons),
        "stops": [{"t_s": round(t, 6), "why": why} for t, why in f.counts.stops],
        "time_to_rest_s": (f.counts.rest_at - last_stop) if f.counts.rest_at is not None and last_stop is not None
        else None,
        "tracking": errors(r.plan, problem),
        "live_baseline": {**errors(base, problem), "limits_kept": checked.ok,
                          "violated": [v.name for v in checked.violated]},
        "wall_s": r.wall_s,
    }


@dataclass(frozen=True)
class Replay:
    """A replay's commanded motion as a plan, and the follower that commanded it."""

    plan: Plan
    follower: Follower
    wall_s: float


def replay(problem: Problem, settings: FollowSettings | None = None, stop_at: float | None = None,
           realtime: bool = False) -> Replay:
    """Follow problem's demand live from its first level's steady state (as the optimal planner
    starts); realtime: each cycle waits for its time on the wall clock."""
    s = settings or FollowSettings()
    demand = problem.demand
    t0, t_end = float(demand.t[0]), float(demand.t[-1])
    f = Follower(problem.machine, s, initial_state(problem), t0)
    wall = time.perf_counter()
    offsets = f.track.times
    while f.t < t_end + AFTER_S and f.counts.rest_at is None:
        t = f.t
        if realtime:
            time.sleep(max(0.0, wall + (t - t0) - time.perf_counter()))
        if stop_at is not None and t >= stop_at:
            f.stop(f"stop commanded at {stop_at:g} s")
        if t >= t_end:
            f.stop("the demand ended")
        preview = None
        if s.preview_s > 0:  # known up to preview_s ahead, held after
            preview = demand.sample(t + np.minimum(offsets, s.preview_s))
        f.step(t, demand.sample(np.array([t]))[0], preview)
    return Replay(commanded(f, problem), f, time.perf_counter() - wall)


def commanded(f: Follower, problem: Problem) -> Plan:
    """The motion follower f commanded, sampled at problem's output rate from its first cycle, as
    a plan of problem's demand (after the demand's end, the G of the motion itself)."""
    demand, s = problem.demand, f.settings
    t0, t_end = f.trace[0][0], float(demand.t[-1])
    t_out = np.arange(t0, f.t + 1e-9, 1.0 / problem.rate_hz)
    joints = sample(f, t_out)
    settings_out = {"rate_hz": s.rate_hz, "horizon_s": s.horizon, "preview_s": s.preview_s}
    g_ref = demand.sample(np.minimum(t_out, t_end))
    after = t_out > t_end  # no demand after its end: the G of the stop stands for it (nothing to follow)
    g_ref[after] = achieved_g(joints[after], problem.machine, problem.point_m)
    return make_plan(t_out, joints, g_ref, problem.machine, Method.FOLLOW, None, settings_out, problem.point_m)


def sample(f: Follower, t: np.ndarray) -> np.ndarray:
    """The joint columns the follower commanded at times t (within its trace), exactly."""
    starts = np.array([c for c, _, _ in f.trace])
    out = np.empty((len(t), 9))
    which = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(starts) - 1)
    order = np.argsort(which, kind="stable")
    for rows in np.split(order, np.flatnonzero(np.diff(which[order])) + 1):  # the times of one cycle each
        if len(rows):
            c, psi, path = f.trace[which[rows[0]]]
            out[rows] = path.joints(np.minimum(t[rows] - c, f.settings.dt))
            out[rows, 0] += psi
    return out
