"""Running a study's tasks on dask's distributed scheduler.

By default an in-process local cluster of one single-threaded worker process per core, started
and closed here; or an existing cluster by its scheduler's address (its workers need htc_plan
installed). Tasks already finished in the output folder (same task key) are not run again.
`workers=0` runs the tasks one after another in this process, without dask (for comparison
and debugging).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Sequence
from contextlib import nullcontext
from pathlib import Path

from ..model.errors import ProblemError
from .tasks import Job, finished_row, run_task

Row = dict[str, object]


def default_workers() -> int:
    """One worker per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def run_tasks(tasks: Sequence[Job], out: Path, workers: int | None = None, scheduler: str | None = None,
              show_progress: bool = False, on_row: Callable[[Row], None] | None = None) -> list[Row]:
    """Every task's row, in the order of tasks; each task writes its outputs under out/<name>/."""
    out = Path(out)
    rows: list[Row | None] = []
    todo: list[int] = []
    for i, task in enumerate(tasks):
        earlier = finished_row(task, out / task.name)
        rows.append(None if earlier is None else earlier | {"resumed": True})
        if earlier is None:
            todo.append(i)
    with _bar(len(tasks), len(tasks) - len(todo), show_progress) as advance:
        def done(i: int, row: Row) -> None:
            rows[i] = row | {"resumed": False}
            advance(str(row.get("name")))
            if on_row is not None:
                on_row(rows[i])

        if workers == 0 and scheduler is None:
            for i in todo:
                done(i, run_task(tasks[i], str(out / tasks[i].name)))
        elif todo:
            _on_dask(tasks, todo, out, workers, scheduler, done)
    return [r for r in rows if r is not None]


def _on_dask(tasks: Sequence[Job], todo: list[int], out: Path, workers: int | None, scheduler: str | None,
             done: Callable[[int, Row], None]) -> None:
    from distributed import Client, LocalCluster, as_completed

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, ValueError, TypeError) as exc:  # no scheduler there, or not an address
            raise ProblemError("command line", "--scheduler", scheduler,
                               f"no dask scheduler could be reached there ({type(exc).__name__}: {exc})") from None
    else:
        cluster = LocalCluster(n_workers=workers or default_workers(), threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.ERROR,  # any free port: no clash
                               env={"HTC_PLAN_THREADS": "1"})  # one plan per core: no threads inside it
        client = Client(cluster)
    try:
        futures = [client.submit(run_task, tasks[i], str((out / tasks[i].name).resolve()), pure=False,
                                 key=f"plan-{i}-{tasks[i].key}") for i in todo]
        where = {f.key: i for f, i in zip(futures, todo, strict=True)}
        for future in as_completed(futures):
            i = where[future.key]
            try:
                row = future.result()
            except Exception as exc:  # noqa: BLE001 - a lost worker or task: a row with the reason
                row = {"name": tasks[i].name, "source": tasks[i].problem.source, **dict(tasks[i].labels),
                       "method": tasks[i].method or str(tasks[i].problem.settings.method), "verdict": "error",
                       "exit_code": 1, "reason": f"{type(exc).__name__}: {exc}", "worker": "", "key": tasks[i].key}
            done(i, row)
    finally:
        client.close()
        if scheduler is None:
            cluster.close()


def _bar(total: int, already: int, show: bool):  # noqa: ANN202
    """A context giving advance(name): a live rich progress bar on a terminal, else nothing."""
    if not show:
        return nullcontext(lambda name: None)
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    class Bar:
        def __enter__(self):  # noqa: ANN204
            self.progress = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                     TimeElapsedColumn(), transient=True)
            self.progress.start()
            self.task = self.progress.add_task("planning", total=total, completed=already)
            return lambda name: self.progress.update(self.task, advance=1, description=f"planned {name}")

        def __exit__(self, *exc: object) -> None:
            self.progress.stop()

    return Bar()
