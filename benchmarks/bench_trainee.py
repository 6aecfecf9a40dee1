"""What the trainee feels, traded against tracking: cross-coupled angular acceleration, head
angular rate and G error for weights on the cross-coupling and for direction cones (COHAM); and G
at head, heart and feet on the shipped problems with a seat-back angle.

    python benchmarks/bench_trainee.py
"""

from __future__ import annotations

import platform
import time
from datetime import date
from pathlib import Path

import numpy as np

from htc_plan.checks.verify import verify
from htc_plan.checks.vestibular import vestibular
from htc_plan.model.plan import achieved_g
from htc_plan.model.problem import load_problem
from htc_plan.optimal.planner import plan_optimal

HERE = Path(__file__).resolve().parent
PROFILES = ["paper-verification", "push-pull-banks", "lateral-frazier"]
WEIGHTS = [0.0, 0.01, 0.1, 1.0]
CONES = [0.0, 5.0]


def trade_off() -> None:
    print("| profile | coupled weight | cone ° | cross-coupled peak rad/s² | RMS | head rate peak rad/s | "
          "max err gx / gy / gz / |G| g | violated | s |\n" + "|---" * 9 + "|")
    for name in PROFILES:
        p = load_problem(HERE.parent / "problems" / f"{name}.toml")
        for cone in CONES:
            for w in WEIGHTS:
                start = time.perf_counter()
                plan = plan_optimal(p.with_settings(coupled_weight=w, cone_deg=cone))
                wall = time.perf_counter() - start
                v, ves = verify(plan, p.machine), vestibular(plan)
                cc = ves.measure("|coupled|")
                errs = " / ".join(f"{v.error(a).max:.3f}" for a in ("gx", "gy", "gz", "|g|"))
                bad = ", ".join(c.name for c in v.violated) or ("none" if plan.solver.success else "solver failed")
                print(f"| {name} | {w:g} | {cone:g} | {cc.peak:.3f} | {cc.rms:.3f} | "
                      f"{ves.measure('|omega|').peak:.3f} | {errs} | {bad} | {wall:.2f} |")


def body_points() -> None:
    print("\n| problem | seat back ° | peak Gz head g | peak Gz heart g | peak Gz feet g | "
          "largest |G_feet − G_head| g | at s |\n" + "|---" * 7 + "|")
    files = sorted((HERE.parent / "problems").glob("*.toml")) + sorted((HERE / "profiles").glob("*.toml"))
    for f in files:
        if "seat_back_deg" not in f.read_text():
            continue
        p = load_problem(f)
        plan = plan_optimal(p)
        g = {n: achieved_g(plan.joints, p.machine, r) for n, r in p.machine.points}
        diff = np.linalg.norm(g["feet"] - g["head"], axis=1)
        seat = next(line.split("=")[1].strip() for line in f.read_text().splitlines()
                    if line.strip().startswith("seat_back_deg"))
        print(f"| {f.stem} | {seat} | {g['head'][:, 2].max():.2f} | {g['heart'][:, 2].max():.2f} | "
              f"{g['feet'][:, 2].max():.2f} | {diff.max():.2f} | {plan.t[diff.argmax()]:.2f} |")


def main() -> None:
    print(f"{date.today()} · {platform.machine()} · python {platform.python_version()}\n")
    trade_off()
    body_points()


if __name__ == "__main__":
    main()
