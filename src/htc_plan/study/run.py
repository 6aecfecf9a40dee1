"""A whole study: its tasks run on the engine, then its table, figures and report written.

This is the Python API for notebooks as well as what `htc-plan batch` and `htc-plan envelope` run::

    from htc_plan.study.run import batch, envelope
    rows = batch(["problems"], "out/library", vary=[("pitch.acceleration", (6, 8, 10, 12))])
    rows = envelope(EnvelopeSpec(axes=("gz",)), "out/envelope")     # a list of dicts, one per plan
    frame = pandas.DataFrame(rows)                                   # if pandas is installed
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from ..model.errors import ProblemError
from ..model.machine import Machine, default_machine
from ..model.problem import Problem
from ..model.variants import value_of
from ..output.files import write_atomic
from .engine import Row, default_workers, run_tasks
from .envelope import EnvelopeSpec, envelope_tasks
from .inputs import Vary, expand, load_all, tasks_for
from .tasks import Job

DEFAULT_TIME_LIMIT_S = 300.0


def with_time_limit(problem: Problem, seconds: float | None) -> Problem:
    """The problem with its planner's time limit at most `seconds` (None: unchanged)."""
    if seconds is None:
        return problem
    own = problem.settings.time_limit_s
    return problem.with_settings(time_limit_s=seconds if own is None else min(own, seconds))


def run_study(tasks: Sequence[Job], out: str | Path, meta: dict[str, object], vary_keys: Sequence[str] = (),
              workers: int | None = None, scheduler: str | None = None, show_progress: bool = False,
              on_row: Callable[[Row], None] | None = None, base: dict[str, float] | None = None) -> list[Row]:
    """Run the tasks (skipping those finished in out before), write out/batch.csv, batch.json and
    report.html; return the rows."""
    from . import figures
    from .page import study_page
    from .table import write_table

    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ProblemError(str(out), "--out", str(out), f"the output folder cannot be made ({exc.strerror})") from None
    engine = "serial (no dask)" if workers == 0 and scheduler is None else \
        f"dask scheduler {scheduler}" if scheduler else f"dask local cluster, {workers or default_workers()} workers"
    meta = {**meta, "plans": len(tasks), "engine": engine}
    rows = run_tasks(tasks, out, workers, scheduler, show_progress, on_row)
    write_table(out, rows, meta)
    pictures = {"largest G error of every plan, coloured by verdict": figures.batch_figure(rows)}
    for axis in dict.fromkeys(str(r["axis"]) for r in rows if "axis" in r):
        pictures[f"{axis} envelope: what stops each demand, and the largest G error"] = \
            figures.envelope_figure(rows, axis)
    if vary_keys:
        pictures[f"what if: largest G error against {', '.join(vary_keys)}"] = \
            figures.whatif_figure(rows, vary_keys, base)
    write_atomic(out / "report.html", study_page(str(meta.get("study", "study")), meta, rows, pictures))
    return rows


def batch(items: Sequence[str | Path], out: str | Path, method: str | None = None, vary: Vary = (),
          time_limit_s: float | None = DEFAULT_TIME_LIMIT_S, workers: int | None = None,
          scheduler: str | None = None, show_progress: bool = False,
          on_row: Callable[[Row], None] | None = None) -> tuple[list[Row], list[str]]:
    """Plan every problem file named (paths, globs, folders) on every machine variant; the rows,
    and one line per bad input (those files are not planned; the others are)."""
    files, missing = expand([str(i) for i in items])
    named, bad = load_all(files)
    named = [(n, with_time_limit(p, time_limit_s)) for n, p in named]
    tasks = tasks_for(named, tuple(vary), method)
    meta = {"study": "batch", "inputs": [str(i) for i in items], "method": method or "each problem's own",
            "vary": {k: list(v) for k, v in vary}, "time_limit_s": time_limit_s,
            "bad_inputs": [*missing, *bad]}  # not planned: each with its reason
    machines = {p.machine.name: p.machine for _, p in named}
    base = _base(next(iter(machines.values())), vary) if len(machines) == 1 else None
    rows = run_study(tasks, out, meta, [k for k, _ in vary], workers, scheduler, show_progress, on_row, base) \
        if tasks else []
    return rows, [*missing, *bad]


def envelope(spec: EnvelopeSpec, out: str | Path, machine: Machine | None = None, method: str | None = None,
             vary: Vary = (), time_limit_s: float | None = DEFAULT_TIME_LIMIT_S, workers: int | None = None,
             scheduler: str | None = None, show_progress: bool = False,
             on_row: Callable[[Row], None] | None = None) -> list[Row]:
    """The machine's envelope over spec's grid (on every machine variant): a row per cell."""
    machine = machine or default_machine()
    cells = envelope_tasks(spec, machine, method)
    named = [(t.name, with_time_limit(t.problem, time_limit_s)) for t in cells]
    labels = {t.name: t.labels for t in cells}
    tasks = tasks_for(named, tuple(vary), method, labels)
    meta = {"study": f"envelope of {machine.name}", "machine": machine.name, "axes": list(spec.axes),
            "levels_g": list(spec.levels_g), "onsets_g_per_s": list(spec.onsets_g_per_s),
            "baseline_g": list(spec.baseline_g), "hold_s": spec.hold_s, "rate_hz": spec.rate_hz,
            "method": method or "optimal", "vary": {k: list(v) for k, v in vary}, "time_limit_s": time_limit_s}
    return run_study(tasks, out, meta, [k for k, _ in vary], workers, scheduler, show_progress, on_row,
                     _base(machine, vary))


def _base(machine: Machine, vary: Vary) -> dict[str, float]:
    """The unvaried machine's value of each varied key (those it limits)."""
    values = {k: value_of(machine, k) for k, _ in vary}
    return {k: v for k, v in values.items() if v is not None}
