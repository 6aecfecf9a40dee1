"""The optimal planner: NLP size, iterations, setup and solve time, errors, per profile and solver;
what each warm start costs; and how time grows with the profile's length.

    python benchmarks/bench_optimal.py [--repeats 3] [--skip-scaling]

Wall-clock seconds, medians of --repeats runs (the machine is shared and noisy: compare within
one run). Setup is NLP construction plus the warm start; solve is the solver's own time.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from datetime import date
from pathlib import Path

import numpy as np

from htc_plan.checks.verify import verify
from htc_plan.model.demand import Demand
from htc_plan.model.kinematics import arm_frame_g
from htc_plan.model.plan import JOINT_COLUMNS, Plan, make_plan
from htc_plan.model.problem import Problem, load_problem
from htc_plan.optimal.backends import backend
from htc_plan.optimal.planner import plan_optimal
from htc_plan.optimal.warmstart import quasi_static
from htc_plan.planners.analytic import plan_analytic
from htc_plan.planners.limited import plan_limited

HERE = Path(__file__).resolve().parent
PROFILES = [HERE.parent / "problems" / "paper-verification.toml", HERE / "profiles" / "verification-90s.toml",
            HERE / "profiles" / "ten-minute-sequence.toml"]
FATROP_MAX_INTERVALS = 2000  # casadi's fatrop interface set-up grows quadratically with N


def timed(problem: Problem, repeats: int, warm_start: Plan | None = None) -> tuple[Plan, float]:
    times, plan = [], None
    for _ in range(repeats):
        backend.cache_clear()  # construction is part of the cost
        start = time.perf_counter()
        plan = plan_optimal(problem, warm_start=warm_start)
        times.append(time.perf_counter() - start)
    return plan, statistics.median(times)


def row(name: str, solver: str, problem: Problem, plan: Plan, wall: float) -> str:
    v = verify(plan, problem.machine)
    s = plan.solver
    bad = ", ".join(c.name for c in v.violated) or "none"
    binding = ", ".join(c.name for c in v.binding) or "none"
    return (f"| {name} | {solver} | {plan.settings['control_dt_s']:.3f} s × {s.extra['intervals']} | "
            f"{s.extra['nlp_variables']} / {s.extra['nlp_constraints']} | {s.iterations} | "
            f"{s.setup_s:.2f} | {s.solve_s:.2f} | {wall:.2f} | {v.error('gz').max:.3f} | "
            f"{v.error('|g|').max:.3f} | {bad} | {binding} |")


def printed_branch_start(problem: Problem) -> Plan:
    """The analytic plan with its pitch from 6.25 exactly as printed (sign typo, arctan branch)."""
    an = plan_analytic(problem)
    c = {n: an.column(n) for n in JOINT_COLUMNS}
    gx0, gy0, _ = arm_frame_g(c["psi_d"], c["psi_dd"], problem.machine.arm_length_m,
                              problem.machine.gravity_m_per_s2)
    d = gx0 * np.sin(c["phi"]) + np.cos(c["phi"])
    gx = an.g_ref[:, 0]
    theta = np.arctan((gy0 * d + gx * np.sqrt(np.maximum(d**2 + gy0**2 - gx**2, 0.0))) / (d**2 - gx**2))
    joints = an.joints.copy()
    joints[:, JOINT_COLUMNS.index("theta")] = theta
    return make_plan(an.t, joints, an.g_ref, problem.machine, "file")  # the paper's printed series


def quasi_static_start(problem: Problem) -> Plan:
    t = problem.demand.grid(problem.rate_hz)
    g_ref = problem.demand.sample(t)
    x = quasi_static(problem.machine, g_ref)
    joints = np.column_stack([np.zeros_like(t), x[:, 0], x[:, 1], x[:, 2], x[:, 3], np.zeros_like(t),
                              x[:, 4], x[:, 5], np.zeros_like(t)])
    return make_plan(t, joints, g_ref, problem.machine, "file")  # a quasi-static guess


def stretched(problem: Problem, factor: float) -> Problem:
    """The verification profile with every hold scaled by factor (onsets unchanged)."""
    t, g = problem.demand.t, problem.demand.g
    dt = np.diff(t)
    hold = np.all(np.diff(g, axis=0) == 0, axis=1)
    new_t = np.concatenate([[0.0], np.cumsum(np.where(hold, dt * factor, dt))])
    return replace(problem, demand=Demand(new_t, g))


def cold_and_warm(repeats: int) -> None:
    """The banded solver's stage functions: compiled on first use, then loaded from the cache;
    without a C compiler, casadi's virtual machine. And the whole command line, process start
    included."""
    print("\nCompiled-code cache (banded):\n")
    print("| profile | stage functions | total s |")
    print("|---|---|---|")
    for path in (PROFILES[0], PROFILES[2]):
        p = load_problem(path)
        with tempfile.TemporaryDirectory() as cache:
            os.environ["HTC_PLAN_CACHE"] = cache
            _, cold = timed(p, 1)
            _, warm = timed(p, repeats)
            os.environ["HTC_PLAN_NO_COMPILE"] = "1"
            _, vm = timed(p, repeats)
            del os.environ["HTC_PLAN_NO_COMPILE"], os.environ["HTC_PLAN_CACHE"]
        print(f"| {p.name} | compiled now (empty cache) | {cold:.2f} |")
        print(f"| {p.name} | compiled before (cache) | {warm:.2f} |")
        print(f"| {p.name} | not compiled (HTC_PLAN_NO_COMPILE) | {vm:.2f} |")
    print("\nThe command line, `htc-plan plan FILE --out DIR` (process start, imports, plan, report, files):\n")
    print("| profile | wall s |")
    print("|---|---|")
    for path in (PROFILES[0], PROFILES[2]):
        times = []
        for _ in range(repeats):
            with tempfile.TemporaryDirectory() as out:
                start = time.perf_counter()
                subprocess.run([sys.executable, "-m", "htc_plan.cli", "plan", str(path), "--out", out],
                               check=False, capture_output=True)
                times.append(time.perf_counter() - start)
        print(f"| {load_problem(path).name} | {statistics.median(times):.2f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--skip-scaling", action="store_true")
    args = ap.parse_args()
    print(f"# {date.today()} · {platform.machine()} · python {platform.python_version()} · "
          f"median of {args.repeats}\n")
    print("| profile | solver | grid | NLP vars / cons | iterations | setup s | solve s | total s | "
          "max gz err g | max |G| err g | violated | binding |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for path in PROFILES:
        problem = load_problem(path)
        for solver in ("banded", "ipopt", "fatrop"):
            p = problem.with_settings(method="optimal", solver=solver)
            n = round(p.demand.duration_s / p.settings.control_dt_s)
            if solver == "fatrop" and n > FATROP_MAX_INTERVALS:
                print(f"| {p.name} | fatrop | {n} intervals | | | | | | | | not run: set-up grows as N² |")
                continue
            plan, wall = timed(p, args.repeats)
            print(row(p.name, solver, p, plan, wall))

    cold_and_warm(args.repeats)

    print("\nWarm starts (banded, the default solver):\n")
    print("| profile | warm start | iterations | solve s | objective | max |G| err g | guesses tried |")
    print("|---|---|---|---|---|---|---|")
    for path in (PROFILES[0], HERE / "profiles" / "reclined-gx.toml"):
        p = load_problem(path)
        for name, start in (("analytic", None), ("limited", plan_limited(p)),
                            ("quasi-static", quasi_static_start(p)),
                            ("printed 6.25 branch", printed_branch_start(p))):
            plan, _ = timed(p, 1, start)
            v = verify(plan, p.machine)
            s = plan.solver
            print(f"| {p.name} | {name} | {s.iterations} | {s.solve_s:.2f} | {s.objective:.4g} | "
                  f"{v.error('|g|').max:.3f} | {', '.join(s.extra['guesses_tried'])} |")

    if args.skip_scaling:
        return
    print("\nGrowth with length (verification profile, holds stretched; banded):\n")
    print("| duration s | intervals | total s | s per profile minute |")
    print("|---|---|---|---|")
    base = load_problem(PROFILES[0])
    for factor in (0.5, 1, 2, 4, 8):
        p = stretched(base, factor)
        plan, wall = timed(p, args.repeats)
        print(f"| {p.demand.duration_s:.0f} | {plan.solver.extra['intervals']} | {wall:.2f} | "
              f"{wall / p.demand.duration_s * 60:.2f} |")


if __name__ == "__main__":
    main()
