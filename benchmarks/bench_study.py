"""Studies on dask: wall time of batches (serial, 1 and 2 local workers), an envelope, a what-if.

    python benchmarks/bench_study.py [--random 500] [--parts batch,random,envelope,whatif] [--figures DIR]

- batch: the shipped problems (problems/*.toml), serial (no dask) and on 1 and 2 local workers:
  wall time, the dask overhead per task ((1 worker - serial) / tasks) and the speed-up.
- random: --random seeded random demands (benchmarks/stress.py's "ramps" generator), the same.
- envelope: HTC-07 on Gz (levels 2-16 g by 1, 15 onsets 0.5-15 g/s: 225 cells) and on Gx
  (levels 1-12 g by 1 from the 1.4 g Gz baseline): time, counts by what stops the cells; figures.
- whatif: pitch acceleration 6, 8, 10, 12 rad/s² on the shipped problems: verdicts that change,
  and the largest G error against it; figure.
Every run plans into a fresh temporary folder (nothing resumed).
"""

from __future__ import annotations

import argparse
import collections
import os
import platform
import sys
import tempfile
import time
from datetime import date
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))

from stress import ramps_problem  # noqa: E402

from htc_plan.model.machine import default_machine  # noqa: E402
from htc_plan.study import figures  # noqa: E402
from htc_plan.study.engine import run_tasks  # noqa: E402
from htc_plan.study.envelope import EnvelopeSpec, envelope_tasks  # noqa: E402
from htc_plan.study.inputs import expand, load_all, tasks_for  # noqa: E402
from htc_plan.study.run import with_time_limit  # noqa: E402
from htc_plan.study.tasks import Job  # noqa: E402


def timed(tasks: list[Job], workers: int) -> tuple[float, list[dict]]:
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        rows = run_tasks(tasks, Path(out), workers)
        return time.perf_counter() - start, rows


def cluster_start(workers: int) -> float:
    """Wall time to start and close a local cluster of `workers` processes with no task (s)."""
    from distributed import Client, LocalCluster

    start = time.perf_counter()
    with LocalCluster(n_workers=workers, threads_per_worker=1, dashboard_address=None) as cluster, Client(cluster):
        pass
    return time.perf_counter() - start


def engines(label: str, tasks: list[Job]) -> None:
    """Serial, 1 and 2 workers on the same tasks."""
    starts = {w: cluster_start(w) for w in (1, 2)}
    print(f"\n{label}: {len(tasks)} plans; starting and closing an empty local cluster takes "
          f"{starts[1]:.1f} s (1 worker), {starts[2]:.1f} s (2 workers)")
    print(f"{'engine':<22}{'wall s':>9}{'per plan s':>12}{'speed-up':>10}   verdicts")
    walls = {}
    for name, workers in (("serial (no dask)", 0), ("dask, 1 worker", 1), ("dask, 2 workers", 2)):
        wall, rows = timed(tasks, workers)
        walls[workers] = wall
        verdicts = collections.Counter(str(r["verdict"]) for r in rows)
        print(f"{name:<22}{wall:>9.1f}{wall / len(tasks):>12.3f}{walls[0] / wall:>10.2f}   {dict(verdicts)}")
    per_task = (walls[1] - starts[1] - walls[0]) / len(tasks)
    print(f"dask overhead per task (1 worker - cluster start - serial) / plans: {per_task * 1000:.0f} ms; "
          f"speed-up of 2 workers over 1: {walls[1] / walls[2]:.2f}, over serial: {walls[0] / walls[2]:.2f}")


def shipped() -> list[Job]:
    files, _ = expand([str(ROOT / "problems")])
    named, bad = load_all(files)
    assert not bad, bad
    return tasks_for([(n, with_time_limit(p, 300.0)) for n, p in named])


def envelope_part(figdir: Path | None) -> None:
    machine = default_machine()
    onsets = (0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 12.0, 14.0, 15.0)
    for axis, levels in (("gz", tuple(float(v) for v in range(2, 17))), ("gx", tuple(float(v) for v in range(1, 13)))):
        spec = EnvelopeSpec(axes=(axis,), levels_g=levels, onsets_g_per_s=onsets)
        tasks = [Job(t.name, with_time_limit(t.problem, 300.0), t.method, t.labels)
                 for t in envelope_tasks(spec, machine)]
        wall, rows = timed(tasks, 2)
        stops = collections.Counter("flies" if r["verdict"] == "ok" else str(r["stopped_by"]) for r in rows)
        times = sorted(float(r["planning_time_s"]) for r in rows)
        print(f"\nenvelope {axis}: {len(rows)} cells on 2 workers in {wall:.1f} s wall "
              f"(plan median {times[len(times) // 2]:.2f} s, slowest {times[-1]:.2f} s); {dict(stops)}")
        nato = [r for r in rows if r["level_g"] == 9.0 and r["onset_g_per_s"] == 3.0]
        if nato:
            r = nato[0]
            print(f"  9 g at 3 g/s: {r['verdict']}, largest G error {figures._worst(r):.3f} g")
        if figdir is not None:
            (figdir / f"envelope-{axis}.png").write_bytes(figures.envelope_figure(rows, axis))


def whatif_part(figdir: Path | None) -> None:
    files, _ = expand([str(ROOT / "problems")])
    named, _ = load_all(files)
    values = (6.0, 8.0, 10.0, 12.0)
    tasks = tasks_for([(n, with_time_limit(p, 300.0)) for n, p in named], (("pitch.acceleration", values),))
    wall, rows = timed(tasks, 2)
    print(f"\nwhat-if pitch.acceleration {values}: {len(rows)} plans on 2 workers in {wall:.1f} s wall")
    by: dict[str, dict[float, dict]] = collections.defaultdict(dict)
    for r in rows:
        by[str(r["name"]).split("@")[0]][float(r["pitch.acceleration"])] = r
    print(f"{'problem':<26}" + "".join(f"{f'{v:g} rad/s²':>22}" for v in values) + "   verdict changes")
    for name in sorted(by):
        cells = [by[name][v] for v in values]
        changed = len({c["verdict"] for c in cells}) > 1
        print(f"{name:<26}" + "".join(f"{c['verdict']:>11} {figures._worst(c):>8.4f} g" for c in cells)
              + ("   yes" if changed else ""))
    if figdir is not None:
        picture = figures.whatif_figure(rows, ["pitch.acceleration"], {"pitch.acceleration": 8.0})
        (figdir / "whatif-pitch-acceleration.png").write_bytes(picture)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--random", type=int, default=500)
    ap.add_argument("--parts", default="batch,random,envelope,whatif")
    ap.add_argument("--figures", type=Path, help="folder for the envelope and what-if figures")
    args = ap.parse_args()
    parts = args.parts.split(",")
    if args.figures is not None:
        args.figures.mkdir(parents=True, exist_ok=True)
    print(f"# {date.today()} on {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"load average {os.getloadavg()[0]:.2f}")
    if "batch" in parts:
        engines("shipped problems", shipped())
    if "random" in parts:
        rng = np.random.default_rng(2026)
        problems = [with_time_limit(ramps_problem(rng, i), 300.0) for i in range(args.random)]
        engines("random demands (ramps generator, seed 2026)", [Job(p.name, p) for p in problems])
    if "envelope" in parts:
        envelope_part(args.figures)
    if "whatif" in parts:
        whatif_part(args.figures)


if __name__ == "__main__":
    main()
