"""Planning for many browsers at once: each client's newest edit is planned, an older one still
solving is abandoned at the solver's next iteration, and finished results are kept a while for
their files (plan.csv, summary.json, report.html)."""

from __future__ import annotations

import math
import threading
import time
import uuid
from collections import OrderedDict
from dataclasses import asdict, dataclass, field, replace

from ..model.problem import Problem
from ..planners.base import Cancelled, Hooks
from ..planning import Result, solve

KEPT = 16  # results kept for their files (the oldest dropped first; a long profile's is ~15 MB)


@dataclass
class Counts:
    """What the planner did since the start: plans finished, abandoned (superseded), failed."""

    planned: int = 0
    cancelled: int = 0
    iterations_after_cancel: int = 0  # iterations run by a solve whose edit was already replaced
    failed: int = 0


@dataclass(frozen=True)
class EditProgress:
    """A client's edit in the planner: waiting its turn, or solving (the solver's last iteration
    and objective; -1 and nan before the first, and for planners that do not iterate)."""

    edit: int
    waiting: bool = True
    iteration: int = -1
    objective: float = math.nan
    started: float = field(default_factory=time.perf_counter)  # s, time.perf_counter

    def as_dict(self) -> dict[str, object]:
        out = asdict(self)
        out["elapsed_s"] = round(time.perf_counter() - out.pop("started"), 3)
        out["objective"] = None if math.isnan(self.objective) else self.objective
        return out


@dataclass
class Jobs:
    """One solve at a time (the rest wait their turn): the optimal planner keeps its compiled
    functions and their evaluation buffers per problem structure in the process, shared by every
    solve of that structure, and spreads one solve's evaluations over the cores itself; two solves
    at once in one process would write into each other's buffers."""

    counts: Counts = field(default_factory=Counts)

    def __post_init__(self) -> None:
        self._lock = threading.Lock()
        self._latest: dict[str, int] = {}
        self._turns = threading.Lock()
        self._kept: OrderedDict[str, Result] = OrderedDict()
        self._progress: dict[str, EditProgress] = {}

    def plan(self, client: str | None, problem: Problem, method: str | None = None) -> tuple[str, Result]:
        """Plan problem for client (None: a caller of its own, never superseded); raises Cancelled
        when the client sent a newer edit before this one finished. Returns (plan id, result)."""
        anonymous, client = client is None, client or uuid.uuid4().hex
        with self._lock:
            mine = self._latest.get(client, 0) + 1
            self._latest[client] = mine
            self._progress[client] = EditProgress(mine)
        stale = lambda: self._latest.get(client) != mine  # noqa: E731

        def on_iteration(k: int, objective: float) -> None:
            if stale():
                with self._lock:
                    self.counts.iterations_after_cancel += 1
                raise Cancelled(f"edit {mine} of {client} was replaced")
            self._report(client, mine, iteration=k, objective=objective)

        try:
            with self._turns:
                if stale():
                    raise Cancelled(f"edit {mine} of {client} was replaced while waiting")
                self._report(client, mine, waiting=False, started=time.perf_counter())
                result = solve(problem, method, Hooks(on_iteration=on_iteration))
            if stale():
                raise Cancelled(f"edit {mine} of {client} was replaced")
        except Cancelled:
            with self._lock:
                self.counts.cancelled += 1
            raise
        finally:
            with self._lock:
                if self._edit_of(client, mine) is not None:
                    del self._progress[client]
                if anonymous:  # no later edit can replace it: nothing to remember
                    del self._latest[client]
        plan_id = uuid.uuid4().hex[:16]
        with self._lock:
            self.counts.planned += 1
            self.counts.failed += not result.success and result.solver is not None and not result.solver.success
            self._kept[plan_id] = result
            while len(self._kept) > KEPT:
                self._kept.popitem(last=False)
        return plan_id, result

    def _edit_of(self, client: str, edit: int) -> EditProgress | None:
        """The client's edit in the planner where it is still this edit (the lock held)."""
        now = self._progress.get(client)
        return now if now is not None and now.edit == edit else None

    def _report(self, client: str, edit: int, **changes: object) -> None:
        with self._lock:
            if (now := self._edit_of(client, edit)) is not None:
                self._progress[client] = replace(now, **changes)

    def progress(self, client: str) -> EditProgress | None:
        """The client's edit in the planner now, None where it has none there."""
        with self._lock:
            return self._progress.get(client)

    def result(self, plan_id: str) -> Result | None:
        with self._lock:
            return self._kept.get(plan_id)
