"""The live follower, measured: compute time per cycle, tracking against the offline optimum and
the live baseline, and stops from the worst states found.

    python benchmarks/bench_follow.py timing   [--rate-hz 50] [--streams 100] [--seconds 20]
    python benchmarks/bench_follow.py tracking [--previews 0 0.5 1 2]
    python benchmarks/bench_follow.py stops    [--states 200]

timing: per-cycle compute (p50/p99/max, ms) on replays of the shipped library and on random
pilot-like command streams (seeded: a new command every 0.2-1.5 s, each axis held or ramped to
it), with deadline misses against the cycle and fall-backs. tracking: the largest and RMS |G
error| over each demand for the follower at each preview, the offline optimal plan (which knows
the whole future: the lower bound) and the live baseline, and the limits each breaks. stops:
the held stops of random streams, the worst by |G| and by arm speed at their start, each followed
to rest as held and as a follower started there runs it when told to stop (with the sooner stops
it finds): time to rest, the largest onset rate and |G| during the stop (at 200 Hz).
The library leaves out long-low-g-yajima (an hour of 1.4 g; 180,000 cycles).
"""

from __future__ import annotations

import argparse
import platform
import sys
from datetime import date
from pathlib import Path

import numpy as np

from htc_plan.checks.verify import verify
from htc_plan.follow import Follower, FollowSettings
from htc_plan.follow.baseline import live_baseline
from htc_plan.follow.motion import at_rest
from htc_plan.follow.replay import errors, replay
from htc_plan.model.machine import default_machine
from htc_plan.model.problem import load_problem
from htc_plan.planning import solve

ROOT = Path(__file__).resolve().parent.parent
SKIP = {"long-low-g-yajima"}


def library() -> list[Path]:
    return [p for p in sorted((ROOT / "problems").glob("*.toml")) if p.stem not in SKIP]


def header(what: str) -> None:
    print(f"{date.today()} · {platform.machine()} · {platform.processor() or platform.platform()} · "
          f"python {platform.python_version()} · {what}\n")


def stream(rng: np.random.Generator, seconds: float, dt: float) -> np.ndarray:
    """A pilot-like command stream (n, 3) at dt: a new target every 0.2-1.5 s, reached by a ramp
    of 0.5-6 g/s (or a step), |G| kept between 1 and 9 g, Gx within ±3 g, Gy within ±2 g."""
    n = int(seconds / dt)
    out, g, target, rate = np.empty((n, 3)), np.array([0.0, 0.0, 1.4]), np.array([0.0, 0.0, 1.4]), 1.0
    next_change = 0.0
    for i in range(n):
        t = i * dt
        if t >= next_change:
            target = np.array([rng.uniform(-3, 3) * (rng.random() < 0.5), rng.uniform(-2, 2) * (rng.random() < 0.5),
                               rng.uniform(1.0, 9.0)])
            rate, next_change = (rng.uniform(0.5, 6.0) if rng.random() < 0.8 else 1e3), t + rng.uniform(0.2, 1.5)
        step = np.clip(target - g, -rate * dt, rate * dt)
        g = g + step
        out[i] = g
    return out


def percentiles(ms: np.ndarray) -> str:
    return f"{np.median(ms):.2f} | {np.percentile(ms, 99):.2f} | {ms.max():.2f}"


def timing(args: argparse.Namespace) -> None:
    s = FollowSettings(rate_hz=args.rate_hz)
    header(f"{args.rate_hz:g} Hz, cycle {1e3 / args.rate_hz:.0f} ms")
    print("| stream | cycles | compute p50 ms | p99 ms | max ms | over the cycle | fall-backs |")
    print("|---|---|---|---|---|---|---|")
    every = []
    for path in library():
        r = replay(load_problem(path), s)
        c = np.array(r.follower.counts.compute_s) * 1e3
        every.append(c)
        counts = r.follower.counts
        print(f"| {path.stem} | {len(c)} | {percentiles(c)} | {counts.late} | {counts.fallbacks} |", flush=True)
    rng, m = np.random.default_rng(2026), default_machine()
    streams = []
    late = fallbacks = 0
    for _ in range(args.streams):
        f = Follower(m, s)
        for g in stream(rng, args.seconds, s.dt):
            f.step(f.t, g)
        streams.append(np.array(f.counts.compute_s) * 1e3)
        late, fallbacks = late + f.counts.late, fallbacks + f.counts.fallbacks
    c = np.concatenate(streams)
    label = f"{args.streams} random streams of {args.seconds:g} s"
    print(f"| {label} | {len(c)} | {percentiles(c)} | {late} | {fallbacks} |")
    c = np.concatenate([*every, c])
    print(f"| all | {len(c)} | {percentiles(c)} | {int((c > 1e3 / args.rate_hz).sum())} cycles | |")


def tracking(args: argparse.Namespace) -> None:
    header("largest | RMS |G error| over the demand, g; the limits each breaks; where the demand leaves "
           "the machine's G ranges, also against the demand within them")
    cols = [f"follow, preview {p:g} s" for p in args.previews]
    print("| problem | offline optimal | live baseline | " + " | ".join(cols) + " |")
    print("|---|---|---|" + "---|" * len(cols))
    goals = []
    for path in library():
        problem = load_problem(path)
        best = solve(problem, "optimal")
        base = live_baseline(problem)
        found = {"offline": errors(best.plan, problem), "baseline": errors(base, problem)}
        cells = [cell(found["offline"], best.verification), cell(found["baseline"], verify(base, problem.machine))]
        for p in args.previews:
            r = replay(problem, FollowSettings(preview_s=p))
            found[p] = errors(r.plan, problem)
            cells.append(cell(found[p], verify(r.plan, problem.machine)))
        print(f"| {path.stem} | " + " | ".join(cells) + " |", flush=True)
        goals.append((path.stem, found))
    print("\nThe goals, as ratios of largest errors: the follower with 1 s of preview to the offline optimum "
          "(goal: at most 1.5), without preview to the live baseline (goal: at most 1), and the same "
          "within the machine's G ranges:\n")
    print("| problem | preview 1 s / offline | preview 0 / baseline | the same within the ranges |")
    print("|---|---|---|---|")
    for name, found in goals:
        print(f"| {name} | {ratio(found, 1.0, 'offline')} | {ratio(found, 0.0, 'baseline')} | "
              f"{ratio(found, 0.0, 'baseline', 'max_error_in_range_g')} |")


def ratio(found: dict, a: object, b: str, key: str = "max_error_g") -> str:
    """found[a]'s key over found[b]'s, or "-" where a was not run."""
    return f"{found[a][key] / found[b][key]:.2f}" if a in found else "-"


def cell(e: dict[str, float], v) -> str:  # noqa: ANN001
    broken = ", ".join(c.name for c in v.violated)
    text = f"{e['max_error_g']:.4f} / {e['rms_error_g']:.4f}"
    if abs(e["max_error_in_range_g"] - e["max_error_g"]) > 1e-9:
        text += f"; within the ranges {e['max_error_in_range_g']:.4f} / {e['rms_error_in_range_g']:.4f}"
    return text + (f" ({broken})" if broken else "")


def stops(args: argparse.Namespace) -> None:
    header(f"stops followed to rest from the worst of {args.states} held stops of random streams")
    rng, m, s = np.random.default_rng(7), default_machine(), FollowSettings()
    found = []
    while len(found) < args.states:
        f = Follower(m, s)
        for i, g in enumerate(stream(rng, 8.0, s.dt)):
            f.step(f.t, g)
            if i % 20 == 10:
                x = f.held.x0
                gm = float(np.linalg.norm(f.held.plan(m, 200.0).g[0]))
                found.append((gm, abs(float(x[0])), f.held))
    print("held: the stop a follower holds from that state, as it is; commanded: a follower started there and told "
          "to stop (the sooner stops it finds, halving, one solve a cycle)\n")
    print("| worst by | |G| at start g | arm speed rad/s | stop | time to rest s | largest onset g/s (gx, gy, gz) "
          "| largest |G| g | limits |")
    print("|---|---|---|---|---|---|---|---|")
    for label, key in (("|G|", 0), ("arm speed", 1)):
        for gm, w, held in sorted(found, key=lambda r: -r[key])[:3]:
            for kind, plan in (("held", held.plan(m, 200.0)), ("commanded", commanded(m, s, held.x0))):
                rest = next(i for i in range(len(plan.t)) if all(at_rest(x) for x in plan.joints[i:, 1:][::20]))
                onset = np.abs(np.diff(plan.g, axis=0)).max(axis=0) * 200.0
                v = verify(plan, m)
                print(f"| {label} | {gm:.2f} | {w:.2f} | {kind} | {plan.t[rest]:.2f} | "
                      f"{', '.join(f'{o:.1f}' for o in onset)} | {np.linalg.norm(plan.g, axis=1).max():.2f} | "
                      f"{'kept' if v.ok else ', '.join(c.name for c in v.violated)} |")


def commanded(m, s: FollowSettings, x0: np.ndarray):  # noqa: ANN001, ANN201 - a Machine, a Plan
    """The motion of a follower started at state x0 and told to stop at once, to rest, at 200 Hz."""
    from htc_plan.follow.replay import sample
    from htc_plan.model.plan import make_plan
    from htc_plan.model.problem import Method

    f = Follower(m, s, x0)
    f.stop()
    while f.counts.rest_at is None and f.t < 20.0:
        f.step(f.t)
    t = np.linspace(0.0, f.t, round(f.t / 0.005) + 1)
    return make_plan(t, sample(f, t), np.tile([0.0, 0.0, 1.0], (len(t), 1)), m, Method.FOLLOW)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="part", required=True)
    t = sub.add_parser("timing")
    t.add_argument("--rate-hz", type=float, default=50.0)
    t.add_argument("--streams", type=int, default=100)
    t.add_argument("--seconds", type=float, default=20.0)
    tr = sub.add_parser("tracking")
    tr.add_argument("--previews", type=float, nargs="+", default=[0.0, 0.5, 1.0, 2.0])
    st = sub.add_parser("stops")
    st.add_argument("--states", type=int, default=200)
    args = ap.parse_args()
    {"timing": timing, "tracking": tracking, "stops": stops}[args.part](args)
    sys.stdout.flush()


if __name__ == "__main__":
    main()
