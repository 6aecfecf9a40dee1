"""Mutation testing of the physics and checking modules with mutmut (pip install '.[mutation]'),
a seeded sample of mutants per module, one worker; not in CI. From the repository's root:

    CI=1 python benchmarks/mutation.py [--per-module 50] [--seed 14] [--modules planners/limited ...]
                                       [--only NAME ...]

Configuration (modules, the fast test subset) in pyproject.toml, [tool.mutmut]; the mutants and
their results in mutants/ (not committed). Prints per module the sampled mutants, killed (a test
failed), timed out (counted as killed: the mutant made a test hang), survived, and the score
(killed + timed out over the mutants with tests), then the survivors by name; `mutmut show NAME`
prints one's diff. --only re-runs the named mutants (e.g. the survivors, after new tests).
CI=1 makes the property tests draw the same examples every run (tests/conftest.py).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
from pathlib import Path

MODULES = ("model/kinematics", "model/inverse", "checks/verify", "planners/analytic", "planners/limited", "optimal/ipm",
           "optimal/newton", "optimal/linesearch", "optimal/declaration", "optimal/spline")
ROOT = Path(__file__).resolve().parents[1]
MUTANTS = ROOT / "mutants" / "src" / "htc_plan"
KILLED, TIMEOUT, SURVIVED = {1, 3}, {36, -24, 24, 152, 255}, {0}


def meta(module: str) -> dict[str, int | None]:
    path = MUTANTS / f"{module}.py.meta"
    return json.loads(path.read_text())["exit_code_by_key"] if path.exists() else {}


def mutmut(*names: str) -> None:
    """mutmut run on names, its tests importing htc_plan from mutants/src (an editable install
    of htc_plan would otherwise be found first: every mutant would run the unmutated code), on
    one thread (mutmut forks each mutant's run from a process whose evaluation threads do not
    survive the fork: the stage functions' pool would wait for them, and every mutant time out), and
    with nothing compiled (a mutant of the declaration would otherwise be compiled for its run;
    tests/conftest.py empties the caches before each test under mutmut)."""
    path = os.pathsep.join(filter(None, [str(ROOT / "mutants" / "src"), os.environ.get("PYTHONPATH")]))
    env = {**os.environ, "PYTHONPATH": path, "HTC_PLAN_THREADS": "1", "HTC_PLAN_NO_COMPILE": "1"}
    subprocess.run([sys.executable, "-m", "mutmut", "run", "--max-children", "1", *names], cwd=ROOT, check=False,
                   stdout=subprocess.DEVNULL, env=env)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--per-module", type=int, default=50)
    ap.add_argument("--modules", nargs="+", default=list(MODULES), choices=MODULES)
    ap.add_argument("--seed", type=int, default=14)
    ap.add_argument("--only", nargs="*", default=None)
    args = ap.parse_args()
    if args.only:
        names = args.only
    else:
        if not any(meta(m) for m in MODULES):
            mutmut("htc_plan.no_such_module.none")  # generate the mutants and map tests to functions only
        rng = random.Random(args.seed)
        names = []
        for m in args.modules:
            keys = sorted(meta(m))
            names += rng.sample(keys, min(args.per_module, len(keys)))
    mutmut(*names)
    chosen = set(names)
    print("| module | mutants (sampled of all) | killed | timed out | survived | no tests | score |")
    print("|---|---|---|---|---|---|---|")
    survivors = []
    for m in args.modules:
        codes = {k: v for k, v in meta(m).items() if k in chosen}
        k = sum(v in KILLED for v in codes.values())
        t = sum(v in TIMEOUT for v in codes.values())
        s = [n for n, v in codes.items() if v in SURVIVED]
        other = len(codes) - k - t - len(s)
        survivors += s
        tested = k + t + len(s)
        score = f"{(k + t) / tested:.0%}" if tested else "-"
        print(f"| {m.split('/')[-1]} | {len(codes)} of {len(meta(m))} | {k} | {t} | {len(s)} | {other} | {score} |")
    print("\nsurvivors: " + " ".join(sorted(survivors)))


if __name__ == "__main__":
    main()
