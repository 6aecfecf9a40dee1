"""A study's table of rows: batch.csv and batch.json (public formats: extend, never rename)."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from ..output.files import jsonable, write_atomic
from .tasks import ERROR_COLUMNS

COLUMNS = ["name", "source", "method", "verdict", "exit_code", "reason", "stopped_by", *ERROR_COLUMNS.values(),
           "binding", "violated", "findings", "planning_time_s", "worker", "resumed"]


def columns(rows: list[dict[str, object]]) -> list[str]:
    """The public columns first, then the study's own (axis, level, onset, varied keys) in order seen."""
    extra: list[str] = []
    for row in rows:
        extra += [k for k in row if k not in COLUMNS and k not in extra and k != "key"]
    return [*COLUMNS[:3], *extra, *COLUMNS[3:]]


def verdict_counts(rows: list[dict[str, object]]) -> dict[str, int]:
    """How many plans have each verdict."""
    counts: dict[str, int] = {}
    for row in rows:
        counts[str(row.get("verdict"))] = counts.get(str(row.get("verdict")), 0) + 1
    return counts


def csv_text(rows: list[dict[str, object]]) -> str:
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=columns(rows), extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: ("" if v is None else f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
    return out.getvalue()


def write_table(out: Path, rows: list[dict[str, object]], meta: dict[str, object]) -> None:
    """batch.csv (a row per plan) and batch.json ({"study": meta, "counts": ..., "rows": [...]})."""
    names = columns(rows)  # once: it scans every row
    doc = {"study": meta, "counts": verdict_counts(rows), "rows": [{k: row.get(k) for k in names} for row in rows]}
    write_atomic(out / "batch.csv", csv_text(rows))
    write_atomic(out / "batch.json", json.dumps(jsonable(doc), indent=1, allow_nan=False) + "\n")
