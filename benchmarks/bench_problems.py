"""Every shipped problem with the optimal planner's default (banded) solver: objective, hand-overs
to IPOPT, iterations and time; and the problems named on the command line also with IPOPT alone,
in the same run, for the ratio of times.

    python benchmarks/bench_problems.py [--ipopt long-low-g-yajima ...] [--repeats 3]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from datetime import date
from pathlib import Path

from htc_plan.model.problem import Problem, load_problem
from htc_plan.optimal.planner import plan_optimal

HERE = Path(__file__).resolve().parent


def timed(problem: Problem, repeats: int) -> tuple[object, float]:
    times, plan = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        plan = plan_optimal(problem)
        times.append(time.perf_counter() - start)
    return plan, statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--ipopt", nargs="*", default=["long-low-g-yajima"], help="also solve these with IPOPT alone")
    args = ap.parse_args()
    files = sorted((HERE.parent / "problems").glob("*.toml")) + sorted((HERE / "profiles").glob("*.toml"))
    print(f"{date.today()} · {platform.machine()} · python {platform.python_version()} · median of {args.repeats}\n")
    print("| problem | objective | hand-overs | iterations | guesses | success | median s |")
    print("|---|---|---|---|---|---|---|")
    for f in files:
        p = load_problem(f)
        plan, wall = timed(p, args.repeats)
        s = plan.solver
        handed = ", ".join(s.extra["fallbacks_to_ipopt"]) or "0"
        print(f"| {f.stem} | {s.objective:.10g} | {handed} | {s.iterations} | {len(s.extra['guesses_tried'])} | "
              f"{s.success} | {wall:.2f} |")
        if f.stem in args.ipopt:
            alone, wall_ipopt = timed(p.with_settings(solver="ipopt"), 1)
            print(f"| {f.stem} (IPOPT alone) | {alone.solver.objective:.10g} | | {alone.solver.iterations} | "
                  f"{len(alone.solver.extra['guesses_tried'])} | {alone.solver.success} | {wall_ipopt:.2f} |")
            print(f"|  ratio banded / IPOPT alone | | | | | | {wall / wall_ipopt:.2f} |")


if __name__ == "__main__":
    main()
