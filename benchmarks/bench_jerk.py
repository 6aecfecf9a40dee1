"""Smoothness against tracking: the optimal plan under roll and pitch jerk limits, and every
shipped problem's largest jerk and sign-change count.

    python benchmarks/bench_jerk.py [--limits none 80 40 20]

Sign changes: of a gimbal's acceleration on the 200 Hz grid, counted where |acceleration|
exceeds 0.05 rad/s² (a chattering plan flips it from sample to sample).
"""

from __future__ import annotations

import argparse
import platform
import time
from dataclasses import replace
from datetime import date
from pathlib import Path

import numpy as np

from htc_plan.checks.verify import verify
from htc_plan.model.plan import Plan
from htc_plan.model.problem import Problem, load_problem
from htc_plan.optimal.planner import plan_optimal

HERE = Path(__file__).resolve().parent
PROFILES = ["paper-verification", "qualification-7.5g", "sacm-4.5-7g"]


def sign_changes(a: np.ndarray, threshold: float = 0.05) -> int:
    idx = np.flatnonzero(np.abs(a) > threshold)
    s = np.sign(a[idx])
    return int(np.sum(s[1:] != s[:-1]))


def largest_jerk(plan: Plan, col: str) -> float:
    return float(np.abs(np.diff(plan.column(col)) / np.diff(plan.t)).max())


def with_jerk(problem: Problem, limit: float | None) -> Problem:
    m = problem.machine
    return replace(problem, machine=replace(m, roll=replace(m.roll, max_jerk=limit),
                                            pitch=replace(m.pitch, max_jerk=limit)))


def row(name: str, problem: Problem) -> str:
    start = time.perf_counter()
    plan = plan_optimal(problem)
    wall = time.perf_counter() - start
    v = verify(plan, problem.machine)
    bad = ", ".join(c.name for c in v.violated) or "none"
    return (f"| {name} | {v.error('gz').max:.4f} | {v.error('|g|').max:.4f} | {v.error('gx').max:.4f} | "
            f"{largest_jerk(plan, 'phi_dd'):.0f} | {largest_jerk(plan, 'theta_dd'):.0f} | "
            f"{sign_changes(plan.column('phi_dd'))} | {sign_changes(plan.column('theta_dd'))} | {bad} | "
            f"{len(plan.solver.extra['handovers'])} | {wall:.2f} |")


HEADER = ("| {} | max gz err g | max |G| err g | max gx err g | roll jerk rad/s³ | pitch jerk rad/s³ | "
          "roll sign changes | pitch sign changes | violated | hand-overs | s |\n" + "|---" * 11 + "|")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--limits", nargs="+", default=["none", "80", "40", "20"])
    args = ap.parse_args()
    print(f"{date.today()} · {platform.machine()} · python {platform.python_version()}\n")
    print("Roll and pitch jerk limit (rad/s³; arm 20 rad/s³ throughout), default settings otherwise:\n")
    print(HEADER.format("profile, jerk limit"))
    for name in PROFILES:
        p = load_problem(HERE.parent / "problems" / f"{name}.toml")
        for lim in args.limits:
            print(row(f"{name}, {lim}", with_jerk(p, None if lim == "none" else float(lim))))
    print("\nEvery shipped problem and benchmark profile with HTC-07's limits:\n")
    print(HEADER.format("problem"))
    files = sorted((HERE.parent / "problems").glob("*.toml")) + sorted((HERE / "profiles").glob("*.toml"))
    for f in files:
        print(row(f.stem, load_problem(f)))


if __name__ == "__main__":
    main()
