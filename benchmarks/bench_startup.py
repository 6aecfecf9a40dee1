"""Whole-process wall times of the htc-plan command (medians of repeated runs), and the import
time of htc_plan.cli (python -X importtime), as a user meets them.

    python benchmarks/bench_startup.py [--runs 9] [--src SRC ...]

--src puts a source tree first on PYTHONPATH (default: this checkout's src); given more than once
(e.g. an older checkout's src, then this one), the trees' runs are interleaved, so that both meet
the same load on a shared machine, and the last column is the ratio of each tree's median to
the first tree's. Prints a Markdown table: quote medians, and compare within one run.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def commands(out: str) -> list[tuple[str, list[str]]]:
    cli = [sys.executable, "-m", "htc_plan.cli"]
    return [
        ("python -c pass (the interpreter alone)", [sys.executable, "-c", "pass"]),
        ("python -c 'import numpy'", [sys.executable, "-c", "import numpy"]),
        ("htc-plan --help", [*cli, "--help"]),
        ("htc-plan check problems/paper-verification.toml", [*cli, "check", "problems/paper-verification.toml"]),
        ("htc-plan plan problems/paper-verification.toml --out DIR",
         [*cli, "plan", "problems/paper-verification.toml", "--out", f"{out}/v"]),
        ("htc-plan plan benchmarks/profiles/ten-minute-sequence.toml --out DIR",
         [*cli, "plan", "benchmarks/profiles/ten-minute-sequence.toml", "--out", f"{out}/s"]),
    ]


def wall(cmd: list[str], env: dict[str, str]) -> tuple[float, float]:
    """Wall seconds and CPU seconds (user + system) of one run of cmd. On a loaded machine the
    CPU time is the steadier estimate of what the command costs."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    seconds = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return seconds, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def import_time_ms(env: dict[str, str]) -> float:
    """The cumulative import time of htc_plan.cli (ms), from python -X importtime."""
    res = subprocess.run([sys.executable, "-X", "importtime", "-c", "import htc_plan.cli"], cwd=ROOT, env=env,
                         capture_output=True, text=True, check=True)
    line = next(ln for ln in res.stderr.splitlines() if re.search(r"\|\s*htc_plan\.cli$", ln))
    return int(line.split("|")[1]) / 1000.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=9)
    ap.add_argument("--src", type=Path, action="append", help="source tree to import htc_plan from (repeatable)")
    args = ap.parse_args()
    trees = args.src or [ROOT / "src"]
    # as a user's Python runs: bytecode cached (PYTHONDONTWRITEBYTECODE would compile every
    # module from source on every run, ~50 ms of htc_plan's own)
    base = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    envs = [dict(base, PYTHONPATH=str(tree.resolve()), CI="1") for tree in trees]
    names = [f"tree {i + 1}" for i in range(len(trees))]
    for name, tree in zip(names, trees, strict=True):
        print(f"{name}: {tree}")
    print("\n| command | tree | median wall s | min wall s | median CPU s | runs | median wall / tree 1 |"
          "\n| --- | --- | --- | --- | --- | --- | --- |")
    with tempfile.TemporaryDirectory() as out:
        for label, cmd in commands(out):
            for env in envs:
                wall(cmd, env)  # once to warm the file cache, the bytecode and the compiled stage functions
            times: list[list[float]] = [[] for _ in envs]
            cpu: list[list[float]] = [[] for _ in envs]
            for _ in range(args.runs):
                for k, env in enumerate(envs):
                    w, c = wall(cmd, env)
                    times[k].append(w)
                    cpu[k].append(c)
            _rows(label, names, times, cpu, "{:.3f}")
    ms: list[list[float]] = [[] for _ in envs]
    for _ in range(args.runs):
        for k, env in enumerate(envs):
            ms[k].append(import_time_ms(env))
    _rows("import htc_plan.cli (-X importtime, ms)", names, ms, None, "{:.0f}")


def _rows(label: str, names: list[str], times: list[list[float]], cpu: list[list[float]] | None,
          fmt: str) -> None:
    first = statistics.median(times[0])
    for k, (name, ts) in enumerate(zip(names, times, strict=True)):
        med = statistics.median(ts)
        c = f"{statistics.median(cpu[k]):.3f}" if cpu else ""
        print(f"| {label} | {name} | {fmt.format(med)} | {fmt.format(min(ts))} | {c} | {len(ts)} | "
              f"{med / first:.2f} |", flush=True)


if __name__ == "__main__":
    main()
