"""The G demand in the cabin frame: piecewise-linear (Gx, Gy, Gz) over time, in g.

Built from per-axis segments (onset rate to a level, then a hold), the way training profiles are
written in the literature, or read from a CSV with columns t, gx, gy, gz.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ProblemError
from .machine import AXES
from .tomlread import Table

MAX_CSV_ROWS = 1_000_000
MAX_DURATION_S = 4 * 3600.0


@dataclass(frozen=True)
class Demand:
    """Knots of a piecewise-linear demand: times t (s, increasing) and loads g (n×3, g)."""

    t: np.ndarray
    g: np.ndarray
    source: str = ""

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0])

    def grid(self, rate_hz: float) -> np.ndarray:
        """The output grid: from the first knot at 1/rate_hz steps, up to the last knot (s)."""
        dt = 1.0 / rate_hz
        n = int(math.floor(self.duration_s / dt + 1e-9)) + 1
        return self.t[0] + dt * np.arange(n)

    def sample(self, t: np.ndarray) -> np.ndarray:
        """The demand at times t (n×3, g), linear between knots, held beyond the ends."""
        return np.column_stack([np.interp(t, self.t, self.g[:, i]) for i in range(3)])


def seat_to_cabin(demand: Demand, seat_back_deg: float) -> Demand:
    """A demand written as the seat sees it (G along the body) in the cabin frame. The seat back
    is reclined by seat_back_deg about the cabin's y axis: a reclined pilot at rest feels +Gx."""
    b = np.radians(seat_back_deg)
    gx, gy, gz = demand.g.T
    cabin = np.column_stack([gx * np.cos(b) - gz * np.sin(b), gy, gx * np.sin(b) + gz * np.cos(b)])
    return Demand(demand.t, cabin, demand.source)


@dataclass(frozen=True)
class Segment:
    """One step of an axis: ramp to level_g at onset_g_per_s (g/s), then hold for hold_s (s)."""

    level_g: float
    onset_g_per_s: float | None
    hold_s: float


def read_segments(table: Table, axis: str) -> list[Segment]:
    """The segments of one axis from a [[demand.<axis>]] array of tables."""
    out = []
    for seg in table.tables(axis):
        seg.check_keys(["level_g", "onset_g_per_s", "hold_s"])
        level = seg.number("level_g", low=-100.0, high=100.0)
        onset = None
        if seg.has("onset_g_per_s"):
            onset = seg.number("onset_g_per_s", positive=True, high=1e4)
        hold = seg.number("hold_s", 0.0, nonnegative=True, high=MAX_DURATION_S)
        out.append(Segment(level, onset, hold))
    return out


def axis_knots(file: str, key: str, start: float, segments: list[Segment]) -> tuple[list[float], list[float]]:
    """Knot times and values of one axis built from its segments."""
    t, v = [0.0], [start]
    for i, seg in enumerate(segments):
        change = seg.level_g - v[-1]
        if change != 0.0:
            if seg.onset_g_per_s is None:
                raise ProblemError(file, f"{key}[{i}].onset_g_per_s", "",
                                   f"is required to go from {v[-1]:g} g to {seg.level_g:g} g")
            t.append(t[-1] + abs(change) / seg.onset_g_per_s)
            v.append(seg.level_g)
        if seg.hold_s > 0.0:
            t.append(t[-1] + seg.hold_s)
            v.append(seg.level_g)
    return t, v


def _distinct(t: np.ndarray) -> np.ndarray:
    """The sorted distinct values of t (finite): np.unique's, without its import of numpy.ma (~8 ms
    of every command's start)."""
    t = np.sort(t)
    return t[np.concatenate([[True], t[1:] != t[:-1]])]


def demand_from_segments(
    file: str, start: tuple[float, float, float], axes: dict[str, list[Segment]]
) -> Demand:
    """Merge per-axis segment timelines; an axis that ends early holds its last level."""
    knots = [axis_knots(file, f"demand.{a}", start[i], axes.get(a, [])) for i, a in enumerate(AXES)]
    end = max(k[0][-1] for k in knots)
    if end <= 0.0:
        raise ProblemError(file, "demand", "", "has zero duration: give at least one segment with hold_s > 0")
    if end > MAX_DURATION_S:
        raise ProblemError(file, "demand", f"{end:g} s", f"must last at most {MAX_DURATION_S:g} s")
    t = _distinct(np.concatenate([np.asarray(k[0]) for k in knots] + [np.array([end])]))
    g = np.column_stack([np.interp(t, k[0], k[1]) for k in knots])
    return Demand(t, g, file)


def read_demand_csv(path: Path) -> Demand:
    """A demand from a CSV with header t, gx, gy, gz (other columns ignored) on any increasing grid."""
    file = str(path)
    try:
        handle = open(path, newline="", encoding="utf-8")
    except OSError as exc:
        raise ProblemError(file, "", "", f"cannot be read ({exc.strerror})") from None
    with handle:
        try:
            rows = csv.reader(handle)
            header = next(rows, None)
            if header is None:
                raise ProblemError(file, "", "", "the file is empty; expected a header t,gx,gy,gz")
            names = [h.strip().lower() for h in header]
            missing = [c for c in ("t", *AXES) if c not in names]
            if missing:
                raise ProblemError(file, "line 1", ",".join(header),
                                   f"the header lacks column(s) {', '.join(missing)}")
            cols = [names.index(c) for c in ("t", *AXES)]
            data = []
            for lineno, row in enumerate(rows, start=2):
                if not row or all(not c.strip() for c in row):
                    continue
                if len(data) >= MAX_CSV_ROWS:
                    raise ProblemError(file, f"line {lineno}", "", f"more than {MAX_CSV_ROWS} rows")
                data.append(_csv_row(file, lineno, row, cols, names))
        except UnicodeDecodeError:
            raise ProblemError(file, "", "", "is not UTF-8 text") from None
        except csv.Error as exc:
            raise ProblemError(file, "", "", f"CSV syntax error: {exc}") from None
    if len(data) < 2:
        raise ProblemError(file, "", f"{len(data)} row(s)", "needs at least 2 data rows")
    arr = np.asarray([r[1] for r in data])
    steps = np.diff(arr[:, 0])
    bad = np.flatnonzero(steps <= 0.0)
    if bad.size:
        i = int(bad[0]) + 1
        raise ProblemError(file, f"line {data[i][0]}, t", f"{arr[i, 0]:g}",
                           f"time must increase (previous row has t = {arr[i - 1, 0]:g})")
    if arr[-1, 0] - arr[0, 0] > MAX_DURATION_S:
        span = f"{arr[-1, 0] - arr[0, 0]:g} s"
        raise ProblemError(file, "t", span, f"must span at most {MAX_DURATION_S:g} s")
    return Demand(arr[:, 0] - arr[0, 0], arr[:, 1:], file)


def _csv_row(
    file: str, lineno: int, row: list[str], cols: list[int], names: list[str]
) -> tuple[int, list[float]]:
    values = []
    for c in cols:
        name = names[c]
        if c >= len(row):
            raise ProblemError(file, f"line {lineno}, {name}", "", "the value is missing")
        text = row[c].strip()
        try:
            x = float(text)
        except ValueError:
            raise ProblemError(file, f"line {lineno}, {name}", text, "must be a number") from None
        if not math.isfinite(x):
            raise ProblemError(file, f"line {lineno}, {name}", text, "must be a finite number")
        if name != "t" and abs(x) > 100.0:
            raise ProblemError(file, f"line {lineno}, {name}", text, "a load must lie within ±100 g")
        values.append(x)
    return lineno, values
