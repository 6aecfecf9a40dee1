"""What each limit costs, predicted from the optimal plan's multipliers against re-solved.

    python benchmarks/bench_sensitivity.py [--share 0.1] [--solver banded] [PROBLEM.toml ...]

For every binding limit of each problem's optimal plan (as `plan --sensitivity` finds them), 10 %
more of it: the objective (g²·s) now, predicted to first order (the multipliers at the optimum),
predicted by the trapezoid rule (the one `plan --sensitivity` reports), and re-solved (the
optimal planner afresh on the changed machine); the largest G error likewise; and what the
prediction and the re-solve cost. A problem without a binding limit gets two limits that do not
bind (their cost should be zero). Wall-clock seconds on a shared machine: compare within one run.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from datetime import date
from pathlib import Path

from htc_plan.model.problem import load_problem
from htc_plan.optimal.planner import Solved, solve_optimal
from htc_plan.optimal.sensitivity import sensitivities

HERE = Path(__file__).resolve().parent
PROBLEMS = [HERE.parent / "problems" / f"{n}.toml"
            for n in ("paper-verification", "push-pull-banks", "exceeds-12gx", "long-low-g-yajima")]
NOT_BINDING = ["pitch.acceleration", "gz.onset"]  # for a plan where nothing binds


def pct(new: float, old: float) -> str:
    return f"{100 * (new - old) / old:+.2f} %"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("problems", nargs="*", type=Path, default=PROBLEMS)
    ap.add_argument("--share", type=float, default=0.1)
    ap.add_argument("--solver", default="banded")
    args = ap.parse_args()
    print(f"{date.today()} · {platform.machine()} · python {platform.python_version()} · solver {args.solver}"
          f" · {100 * args.share:g} % more of each limit\n")
    print("| problem | change | objective now | predicted, 1st order | predicted | re-solved | "
          "max error now g | predicted | re-solved | predict s | re-solve s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for path in args.problems:
        problem = load_problem(path).with_settings(solver=args.solver)
        start = time.perf_counter()
        got: list[Solved] = [solve_optimal(problem)]
        plan_s = time.perf_counter() - start
        keys = None if sensitivities(got[-1], share=args.share) else NOT_BINDING
        start = time.perf_counter()
        costs = sensitivities(got[-1], keys=keys, share=args.share)
        predict_s = time.perf_counter() - start
        start = time.perf_counter()
        costs = sensitivities(got[-1], keys=keys, share=args.share, re_solve=True)
        both_s = time.perf_counter() - start
        per_limit = predict_s / max(len(costs), 1)
        for s in costs:
            p, r, j0 = s.predicted, s.resolved, s.now.objective
            bind = "" if keys is None else " (not binding)"
            print(f"| {problem.name} | {s.key} {s.value:g} → {s.changed_value:.4g} {s.unit}{bind} | {j0:.4g} | "
                  f"{p.first_order:.4g} ({pct(p.first_order, j0)}) | {p.objective:.4g} ({pct(p.objective, j0)}) | "
                  f"{r.objective:.4g} ({pct(r.objective, j0)}) | {s.now.max_error_g:.4f} {s.now.axis} | "
                  f"{p.max_error_g:.4f} | {r.max_error_g:.4f}{'' if r.success else ' (fails)'} | "
                  f"{per_limit:.2f} | {r.planning_s:.2f} |")
        print(f"<!-- {problem.name}: plan {plan_s:.2f} s, predictions {predict_s:.2f} s, "
              f"predictions and re-solves {both_s:.2f} s -->", file=sys.stderr)


if __name__ == "__main__":
    main()
