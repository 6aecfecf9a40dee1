"""A large plan's plan.csv formatted on two cores: the second half of its rows by a helper process
started as soon as the plan is known (it runs while the command verifies, reads and summarises the
plan), the first half by the command when the file is written. Every column is a function of its
own row, so the bytes are those of Plan.csv_parts over the whole plan (tested). The helper is a
fresh interpreter (`python -m htc_plan.output.plancsv`), not a fork of this multi-threaded one;
where it cannot start, fails or is late, the command formats its half itself."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

from ..model.machine import Machine
from ..model.plan import Plan, extra_columns

PARALLEL_ROWS = 50_000  # from this many rows a helper process formats the second half
HELPER_TIMEOUT_S = 60.0  # a helper not done this long after it is needed is ended and not waited for


def _slice(plan: Plan, start: int, stop: int) -> Plan:
    """Rows start … stop − 1 of plan (its arrays, not its report)."""
    return replace(plan, t=plan.t[start:stop], joints=plan.joints[start:stop], g=plan.g[start:stop],
                   g_ref=plan.g_ref[start:stop], solver=None, settings={})


def _rows(plan: Plan, machine: Machine | None, start: int, stop: int) -> tuple[bytes, bytes]:
    """Header and rows start … stop − 1 of plan.csv."""
    part = _slice(plan, start, stop)
    return part.csv_parts(extra_columns(part, machine) if machine is not None else None)


class PlanCsv:
    """plan.csv's bytes of plan (with the machine's extra columns where it is given), begun now."""

    def __init__(self, plan: Plan, machine: Machine | None, folder: Path) -> None:
        self.plan, self.machine = plan, machine
        self.split = len(plan.t)
        self._helper: tuple[subprocess.Popen, Path, Path] | None = None
        if self.split >= PARALLEL_ROWS:
            self.split //= 2
            self._start(folder)

    def _start(self, folder: Path) -> None:
        fd, name = tempfile.mkstemp(dir=folder, prefix=".plan.csv.", suffix=".part")
        part, job = Path(name), Path(name + ".job")
        try:
            with os.fdopen(fd, "wb"):
                pass
            rest = _slice(self.plan, self.split, len(self.plan.t))
            job.write_bytes(pickle.dumps((rest, self.machine), protocol=pickle.HIGHEST_PROTOCOL))
            proc = subprocess.Popen([sys.executable, "-m", __name__, str(job), str(part)],
                                    stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        except (OSError, pickle.PicklingError):
            part.unlink(missing_ok=True)
            job.unlink(missing_ok=True)
            self.split = len(self.plan.t)
            return
        self._helper = (proc, part, job)

    def parts(self) -> tuple[bytes, ...]:
        """The header and every row, in order (waits for the helper)."""
        header, first = _rows(self.plan, self.machine, 0, self.split)
        if self._helper is None:
            return header, first
        rest = self._collect(HELPER_TIMEOUT_S)
        return header, first, rest if rest is not None else _rows(self.plan, self.machine, self.split,
                                                                   len(self.plan.t))[1]

    def _collect(self, timeout_s: float) -> bytes | None:
        """The helper's rows once it has ended, or None where it failed or took longer than
        timeout_s (it is ended then); its files removed."""
        assert self._helper is not None
        proc, part, job = self._helper
        self._helper = None
        try:
            code = proc.wait(timeout=timeout_s)
            return part.read_bytes() if code == 0 else None
        except (subprocess.TimeoutExpired, OSError):
            proc.kill()
            proc.wait()
            return None
        finally:
            part.unlink(missing_ok=True)
            job.unlink(missing_ok=True)

    def discard(self) -> None:
        """End the helper and remove its files (the plan is not written)."""
        if self._helper is not None:
            self._helper[0].kill()
            self._collect(HELPER_TIMEOUT_S)


def _helper_main(job: Path, part: Path) -> int:
    """The helper: the rows of the pickled half plan into part."""
    plan, machine = pickle.loads(job.read_bytes())
    part.write_bytes(_rows(plan, machine, 0, len(plan.t))[1])
    return 0


if __name__ == "__main__":
    sys.exit(_helper_main(Path(sys.argv[1]), Path(sys.argv[2])))
