"""Writing a plan's files: atomically, and never replacing a successful plan by a failed one."""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

from ..checks.outcome import EXIT_OK
from ..model.machine import Machine
from ..model.plan import Plan, extra_columns


def jsonable(x: object) -> object:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    return x


def write_atomic(path: Path, data: str | bytes | Iterable[bytes]) -> None:
    """Write text, bytes or byte parts (one after another, as an iterable yields them) to a
    temporary file beside path, then rename it over path; nothing is left of it if making a part
    fails or is interrupted."""
    parts = (data.encode("utf-8"),) if isinstance(data, str) else (data,) if isinstance(data, bytes) else data
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            for part in parts:
                f.write(part)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)  # as an ordinary new file, not mkstemp's 0600
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_outputs(out: Path, plan: Plan, info: dict[str, object], replace_good: bool,
                  machine: Machine | None = None) -> str:
    """plan.csv (with the machine's cabin points and the cabin's motion after the public columns,
    where the machine is given) and summary.json; a failed plan does not replace a successful
    earlier one: it goes to plan.failed.csv and summary.failed.json. Returns the suffix used
    ("" or ".failed")."""
    suffix = ""
    if not replace_good and (out / "summary.json").exists():
        try:
            earlier = json.loads((out / "summary.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            earlier = {}
        if earlier.get("exit_code") == EXIT_OK:
            suffix = ".failed"
    text = json.dumps(jsonable(info), indent=2, allow_nan=False)
    extra = extra_columns(plan, machine) if machine is not None else None
    write_atomic(out / f"plan{suffix}.csv", plan.csv_parts(extra))
    write_atomic(out / f"summary{suffix}.json", text + "\n")
    if not suffix:  # a plan written in place: an earlier failed one beside it is stale now
        for stale in [out / "plan.failed.csv", out / "summary.failed.json", out / "report.failed.html",
                      *out.glob("*.failed.png")]:
            stale.unlink(missing_ok=True)
    return suffix
