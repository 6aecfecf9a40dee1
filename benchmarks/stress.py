"""Stress run: plan many seeded random demands, feasible and not, with every method, and count
how many succeeded, how many failed with a reason, and how many plans marked successful broke a
limit on the output grid (which must be 0).

    python benchmarks/stress.py [--count 1000] [--seed 7]
"""

from __future__ import annotations

import argparse
import collections
import platform
import time
from datetime import date

import numpy as np

from htc_plan.checks.diagnose import diagnose
from htc_plan.checks.verify import verify
from htc_plan.cli import planners
from htc_plan.model.demand import Segment, demand_from_segments
from htc_plan.model.machine import default_machine
from htc_plan.model.problem import Problem

RANGES = {"gx": (-8.0, 8.0), "gy": (-4.0, 4.0), "gz": (-3.0, 12.0)}


def random_problem(rng: np.random.Generator, index: int) -> Problem:
    """1-3 segments an axis: levels across and beyond HTC-07's ranges, onsets 0.3-20 g/s."""
    start = (rng.uniform(-2, 2), rng.uniform(-1, 1), rng.uniform(-1.5, 5.0))
    axes = {}
    for i, axis in enumerate(("gx", "gy", "gz")):
        segs = [Segment(start[i], None, float(rng.uniform(0.2, 1.5)))]
        for _ in range(int(rng.integers(1, 4))):
            onset = float(np.exp(rng.uniform(np.log(0.3), np.log(20.0))))
            segs.append(Segment(float(rng.uniform(*RANGES[axis])), onset, float(rng.uniform(0.3, 3.0))))
        axes[axis] = segs
    return Problem(f"random-{index}", default_machine(), demand_from_segments(f"random-{index}", start, axes))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--count", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--methods", nargs="+", default=list(planners()))
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    problems = [random_problem(rng, i) for i in range(args.count)]
    infeasible = sum(bool(diagnose(p)) for p in problems)
    print(f"# {date.today()} · {platform.machine()} · seed {args.seed} · {args.count} demands, "
          f"{infeasible} of them infeasible before planning\n")
    print("| method | succeeded | failed with a reason | successful but broke a limit | median s | max s |")
    print("|---|---|---|---|---|---|")
    for method in args.methods:
        planner = planners()[method]
        counts, reasons, times = collections.Counter(), collections.Counter(), []
        handed_over = collections.Counter()
        for p in problems:
            start = time.perf_counter()
            plan = planner(p.with_settings(method=method), False)
            times.append(time.perf_counter() - start)
            ok = verify(plan, p.machine).ok
            handed = (plan.solver.extra or {}).get("fallbacks_to_ipopt") or []
            counts["handed"] += bool(handed)
            for status in handed:
                handed_over[status] += 1
            if plan.solver.success:
                counts["success"] += 1
                counts["broke"] += not ok
            else:
                counts["failed"] += 1
                reasons[plan.solver.message.split(":")[0].split(";")[-1].strip()[:60]] += 1
        print(f"| {method} | {counts['success']} | {counts['failed']} | {counts['broke']} | "
              f"{np.median(times):.3f} | {max(times):.2f} |")
        for reason, n in reasons.most_common(4):
            print(f"|  | | {n}: {reason} | | | |")
        if counts["handed"]:
            why = ", ".join(f"{n} {status}" for status, n in handed_over.most_common())
            print(f"\n{method}: the banded solver handed {counts['handed']} demands to IPOPT ({why})\n")


if __name__ == "__main__":
    main()
