"""Time the planners on benchmark profiles and print a table (medians of several runs).

    python benchmarks/bench_planners.py [--methods analytic optimal] [--repeats 5]

Times are wall-clock seconds for the whole planner call (for the optimiser: NLP construction
included). Compare within one run: the machine is shared and noisy.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from datetime import date
from pathlib import Path

from htc_plan.checks.verify import verify
from htc_plan.model.problem import Method, load_problem
from htc_plan.planning import planner

HERE = Path(__file__).resolve().parent
PROFILES = [
    HERE.parent / "problems" / "paper-verification.toml",
    HERE / "profiles" / "verification-90s.toml",
    HERE / "profiles" / "ten-minute-sequence.toml",
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--methods", nargs="+", default=[str(m) for m in Method])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--profiles", nargs="+", type=Path, default=PROFILES)
    args = ap.parse_args()
    print(f"# {date.today()} · {platform.machine()} · {platform.processor() or platform.platform()} · "
          f"python {platform.python_version()} · median of {args.repeats}")
    print("| profile | method | samples | median s | min s | max |G| err g | max gz err g | violated |")
    print("|---|---|---|---|---|---|---|---|")
    for path in args.profiles:
        problem = load_problem(path)
        for method in args.methods:
            times, plan = [], None
            for _ in range(args.repeats):
                start = time.perf_counter()
                plan = planner(method)(problem.with_settings(method=method)).plan
                times.append(time.perf_counter() - start)
            v = verify(plan, problem.machine)
            bad = ", ".join(c.name for c in v.violated) or "none"
            print(f"| {problem.name} | {method} | {len(plan.t)} | {statistics.median(times):.3f} | "
                  f"{min(times):.3f} | {v.error('|g|').max:.3g} | {v.error('gz').max:.3g} | {bad} |")


if __name__ == "__main__":
    main()
