"""Stress run: plan many seeded random demands, feasible and not, and count how many succeeded,
how many failed with a reason, how many plans marked successful broke a limit on the output grid
(which must be 0), by verify and by the independent checker of the tests (tests/oracle.py, which
judges the angle columns alone), how often the banded solver handed a demand to IPOPT, and the planning times
(wall, and CPU: the process time of the plan, which other load on the machine changes less).

    python benchmarks/stress.py [--count 1000] [--seed 7] [--generator mixed|ramps|wide] [--compare-ipopt 200]
                                [--workers 2]

Generators: "mixed" (1-3 segments an axis from a random start, levels across and beyond HTC-07's
ranges, onsets 0.3-20 g/s) and "ramps" (multi-axis: 1-4 ramps and holds per axis, starting at
rest or at a baseline, onsets 0.1-15 g/s), "wide" (the same shapes with levels across and beyond
the ranges). --workers N plans on a local dask cluster of N worker processes (chunks of 20
demands a task). --compare-ipopt N solves the first N demands with IPOPT
alone as well and compares the objectives the two reach.
"""

from __future__ import annotations

import argparse
import collections
import os
import platform
import sys
import time
from datetime import date
from pathlib import Path

import numpy as np

from htc_plan.checks.diagnose import diagnose
from htc_plan.checks.verify import verify
from htc_plan.model.demand import Segment, demand_from_segments
from htc_plan.model.machine import default_machine
from htc_plan.model.problem import Method, Problem
from htc_plan.planning import planner

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from oracle import judge_plan, read_limits  # noqa: E402  (the tests' independent checker)

RANGES = {"gx": (-8.0, 8.0), "gy": (-4.0, 4.0), "gz": (-3.0, 12.0)}


def mixed_problem(rng: np.random.Generator, index: int) -> Problem:
    """1-3 segments an axis: levels across and beyond HTC-07's ranges, onsets 0.3-20 g/s."""
    start = (rng.uniform(-2, 2), rng.uniform(-1, 1), rng.uniform(-1.5, 5.0))
    axes = {}
    for i, axis in enumerate(("gx", "gy", "gz")):
        segs = [Segment(start[i], None, float(rng.uniform(0.2, 1.5)))]
        for _ in range(int(rng.integers(1, 4))):
            onset = float(np.exp(rng.uniform(np.log(0.3), np.log(20.0))))
            segs.append(Segment(float(rng.uniform(*RANGES[axis])), onset, float(rng.uniform(0.3, 3.0))))
        axes[axis] = segs
    return Problem(f"mixed-{index}", default_machine(), demand_from_segments(f"mixed-{index}", start, axes))


def ramps_problem(rng: np.random.Generator, index: int) -> Problem:
    """Multi-axis ramps and holds: 1-4 per axis, from rest (0, 0, 1) or a baseline, onsets 0.1-15 g/s,
    levels inside the G ranges a trainee is flown to (Gz 1-9 g, Gx ±4 g, Gy ±2 g)."""
    at_rest = rng.random() < 0.5
    start = (0.0, 0.0, 1.0) if at_rest else (float(rng.uniform(-1, 1)), float(rng.uniform(-0.5, 0.5)),
                                             float(rng.uniform(1.2, 2.5)))
    levels = {"gx": (-4.0, 4.0), "gy": (-2.0, 2.0), "gz": (1.0, 9.0)}
    axes = {}
    for i, axis in enumerate(("gx", "gy", "gz")):
        segs = [Segment(start[i], None, float(rng.uniform(0.5, 3.0)))]
        for _ in range(int(rng.integers(1, 5))):
            onset = float(np.exp(rng.uniform(np.log(0.1), np.log(15.0))))
            segs.append(Segment(float(rng.uniform(*levels[axis])), onset, float(rng.uniform(0.5, 6.0))))
        axes[axis] = segs
    return Problem(f"ramps-{index}", default_machine(), demand_from_segments(f"ramps-{index}", start, axes))


def wide_problem(rng: np.random.Generator, index: int) -> Problem:
    """Issue 14's stress demands: multi-axis, 1-3 ramps and holds per axis, starting at rest
    (0, 0, 1) or at a baseline, levels across and beyond HTC-07's ranges (Gz -4..18 g, Gx ±12 g,
    Gy ±7 g; the ranges are -3..16, ±10, ±6), onsets 0.1-15 g/s (log-uniform, raised where a ramp
    would last over 8 s, so that 10,000 demands of about 10-40 s can be planned in one run)."""
    at_rest = rng.random() < 0.5
    start = (0.0, 0.0, 1.0) if at_rest else (float(rng.uniform(-1.5, 1.5)), float(rng.uniform(-0.5, 0.5)),
                                             float(rng.uniform(1.1, 3.0)))
    levels = {"gx": (-12.0, 12.0), "gy": (-7.0, 7.0), "gz": (-4.0, 18.0)}
    axes = {}
    for i, axis in enumerate(("gx", "gy", "gz")):
        segs = [Segment(start[i], None, float(rng.uniform(0.5, 2.0)))]
        level = start[i]
        for _ in range(int(rng.integers(1, 4))):
            new = float(rng.uniform(*levels[axis]))
            onset = max(float(np.exp(rng.uniform(np.log(0.1), np.log(15.0)))), abs(new - level) / 8.0)
            segs.append(Segment(new, min(onset, 15.0), float(rng.uniform(0.5, 3.0))))
            level = new
        axes[axis] = segs
    return Problem(f"wide-{index}", default_machine(), demand_from_segments(f"wide-{index}", start, axes))


GENERATORS = {"mixed": mixed_problem, "ramps": ramps_problem, "wide": wide_problem}


def run_one(method: str, p: Problem, limits: object) -> dict[str, object]:
    """One demand planned by one method, judged by verify and by the oracle; never raises."""
    start, cpu = time.perf_counter(), time.process_time()
    try:
        plan = planner(method)(p.with_settings(method=method)).plan
    except Exception as exc:  # noqa: BLE001 - a crash is what the stress run counts
        return {"name": p.name, "time": time.perf_counter() - start, "cpu": time.process_time() - cpu,
                "crash": f"{type(exc).__name__}: {exc}"}
    elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu
    success = bool(plan.solver.success)
    found = judge_plan(plan, limits) if success else []
    handed = list((plan.solver.extra or {}).get("fallbacks_to_ipopt") or [])
    ver = verify(plan, p.machine)
    inconsistent = [c.name for c in ver.violated if c.name.endswith(".consistency")]
    return {"name": p.name, "time": elapsed, "cpu": cpu, "crash": "", "success": success,
            "ok": ver.ok, "inconsistent": inconsistent, "oracle": [str(f) for f in found[:3]], "handed": handed,
            "objective": plan.solver.objective, "reason": plan.solver.message.split(":")[0].split(";")[-1].strip()[:60]}


def run_chunk(method: str, problems: list[Problem], limits: object) -> list[dict[str, object]]:
    return [run_one(method, p, limits) for p in problems]


def records(method: str, problems: list[Problem], limits: object, client: object | None) -> list[dict[str, object]]:
    """Every demand's record, in order: here, or as dask tasks of 20 demands on the client's workers."""
    if client is None:
        return run_chunk(method, problems, limits)
    chunks = [problems[i:i + 20] for i in range(0, len(problems), 20)]
    futures = client.map(run_chunk, [method] * len(chunks), chunks, [limits] * len(chunks), pure=False)
    return [r for f in futures for r in f.result()]


def start_cluster(workers: int) -> tuple[object, object]:
    """A local dask cluster whose workers import this script's modules (stress, oracle)."""
    from distributed import Client, LocalCluster

    here = Path(__file__).resolve()
    paths = [str(here.parent), str(here.parents[1] / "tests"), os.environ.get("PYTHONPATH", "")]
    os.environ["PYTHONPATH"] = os.pathsep.join(p for p in paths if p)
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, dashboard_address=None,
                           env={"HTC_PLAN_THREADS": "1"})  # one plan per core, as the studies run them
    return cluster, Client(cluster)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--count", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--generator", choices=sorted(GENERATORS), default="mixed")
    ap.add_argument("--methods", nargs="+", default=[str(m) for m in Method])
    ap.add_argument("--compare-ipopt", type=int, default=0, metavar="N")
    ap.add_argument("--workers", type=int, default=0, help="local dask workers (0: plan here, one after another)")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    problems = [GENERATORS[args.generator](rng, i) for i in range(args.count)]
    infeasible = sum(bool(diagnose(p)) for p in problems)
    cluster, client = start_cluster(args.workers) if args.workers else (None, None)
    wall = time.perf_counter()
    print(f"# {date.today()} · {platform.machine()} · generator {args.generator} · seed {args.seed} · "
          f"{args.count} demands, {infeasible} of them infeasible before planning · "
          f"{f'{args.workers} dask workers' if args.workers else 'serial'}\n")
    print("| method | succeeded | failed with a reason | crashed | successful but broke a limit | ... by the oracle | "
          "handed to IPOPT | median s | 90th s | 99th s | max s | median CPU s | max CPU s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    limits = read_limits()
    objectives: dict[str, float] = {}
    slow: list[tuple[float, str, list[str]]] = []
    for method in args.methods:
        counts, reasons, times, cpus = collections.Counter(), collections.Counter(), [], []
        handed_over, inconsistent = collections.Counter(), collections.Counter()
        for r in records(method, problems, limits, client):
            times.append(r["time"])
            cpus.append(r["cpu"])
            if r["crash"]:
                counts["crash"] += 1
                print(f"crash: {method} {r['name']}: {r['crash']}", file=sys.stderr)
                continue
            counts["handed"] += bool(r["handed"])
            counts["inconsistent"] += bool(r["inconsistent"])
            inconsistent.update(r["inconsistent"])
            for status in r["handed"]:
                handed_over[status] += 1
            if method == "optimal":
                objectives[r["name"]] = r["objective"]
                slow.append((r["time"], r["name"], r["handed"]))
            if r["success"]:
                counts["success"] += 1
                counts["broke"] += not r["ok"]
                counts["oracle"] += bool(r["oracle"])
                if r["oracle"]:
                    print(f"oracle: {method} {r['name']}: " + "; ".join(r["oracle"]), file=sys.stderr)
            else:
                counts["failed"] += 1
                reasons[r["reason"]] += 1
        q = np.percentile(times, [50, 90, 99])
        print(f"| {method} | {counts['success']} | {counts['failed']} | {counts['crash']} | {counts['broke']} | "
              f"{counts['oracle']} | {counts['handed']} | "
              f"{q[0]:.3f} | {q[1]:.3f} | {q[2]:.3f} | {max(times):.2f} | {np.median(cpus):.3f} | {max(cpus):.2f} |")
        for reason, n in reasons.most_common(4):
            print(f"|  | | {n}: {reason} | | | | | | | | | | |")
        which = ", ".join(f"{n} {name}" for name, n in sorted(inconsistent.items()))
        print(f"|  | | plans whose columns disagree (a *.consistency check, success or not): "
              f"{counts['inconsistent']}{f' ({which})' if which else ''} | | | | | | | | | | |")
        if counts["handed"]:
            why = ", ".join(f"{n} {status}" for status, n in handed_over.most_common())
            print(f"\n{method}: the banded solver handed {counts['handed']} demands to IPOPT ({why})\n")
    print(f"\nwall time {time.perf_counter() - wall:.0f} s")
    if client is not None:
        client.close()
        cluster.close()
    if slow:
        print("\nslowest optimal plans: " + "; ".join(
            f"{name} {s:.2f} s{' (hand-over: ' + ', '.join(h) + ')' if h else ''}"
            for s, name, h in sorted(slow, reverse=True)[:5]))
    if args.compare_ipopt and objectives:
        compare(problems[: args.compare_ipopt], objectives)


def compare(problems: list[Problem], banded: dict[str, float]) -> None:
    """Banded against IPOPT alone on the same NLP: the relative excess of the banded objective."""
    plan_with = planner(Method.OPTIMAL)
    worse = []
    for p in problems:
        ipopt = plan_with(p.with_settings(method="optimal", solver="ipopt")).plan.solver.objective
        excess = (banded[p.name] - ipopt) / max(abs(ipopt), 1e-12)
        if excess > 1e-4:
            worse.append((p.name, banded[p.name], ipopt))
    print(f"\nbanded against IPOPT alone on the first {len(problems)} demands: banded objective worse by more "
          f"than 1e-4 relative on {len(worse)}" + "".join(f"\n- {n}: banded {b:.6g}, IPOPT {i:.6g}"
                                                          for n, b, i in worse))


if __name__ == "__main__":
    main()
