"""Whole-process wall times of the htc-plan command (medians of repeated runs), and the import
time of htc_plan.cli (python -X importtime), as a user meets them.

    python benchmarks/bench_startup.py [--runs 9] [--src SRC]

--src puts another source tree first on PYTHONPATH (e.g. an older checkout's src, to compare).
Prints a Markdown table. The machine may be shared: quote medians, and compare within one run.
"""

from __future__ import annotations

import argparse
import os
import re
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


def wall(cmd: list[str], env: dict[str, str]) -> float:
    start = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def import_time_ms(env: dict[str, str]) -> float:
    """The cumulative import time of htc_plan.cli (ms), from python -X importtime."""
    res = subprocess.run([sys.executable, "-X", "importtime", "-c", "import htc_plan.cli"], cwd=ROOT, env=env,
                         capture_output=True, text=True, check=True)
    line = next(ln for ln in res.stderr.splitlines() if re.search(r"\|\s*htc_plan\.cli$", ln))
    return int(line.split("|")[1]) / 1000.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=9)
    ap.add_argument("--src", type=Path, default=ROOT / "src", help="source tree to import htc_plan from")
    args = ap.parse_args()
    env = dict(os.environ, PYTHONPATH=str(args.src.resolve()), CI="1")
    with tempfile.TemporaryDirectory() as out:
        print("| command | median s | min s | runs |\n| --- | --- | --- | --- |")
        for label, cmd in commands(out):
            wall(cmd, env)  # once to warm the file cache (and the optimal planner's compiled functions)
            times = [wall(cmd, env) for _ in range(args.runs)]
            print(f"| {label} | {statistics.median(times):.3f} | {min(times):.3f} | {args.runs} |", flush=True)
    ms = [import_time_ms(env) for _ in range(args.runs)]
    print(f"| import htc_plan.cli (-X importtime, ms) | {statistics.median(ms):.0f} | {min(ms):.0f} | {args.runs} |")


if __name__ == "__main__":
    main()
