"""A machine's flight envelope: a grid of ramp-hold-return demands (level x onset rate) per axis.

Each cell's demand starts at rest in the baseline load, holds it for `lead_s`, ramps one axis
(or |G| along a direction) at the onset rate to the level, holds it for `hold_s`, ramps back at
the same rate and holds the baseline for `lead_s` again. The other axes keep their baseline
values. Loads in g, onset rates in g/s, times in s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..model.demand import Demand
from ..model.errors import ProblemError
from ..model.machine import AXES, Machine
from ..model.problem import Problem
from ..model.tomlread import Table, read_toml
from ..model.variants import machine_keys
from .tasks import Job

NATO_LEVEL_G, NATO_ONSET_G_PER_S = 9.0, 3.0  # the sustained level and onset a training centrifuge must reach
ENVELOPE_AXES = (*AXES, "g")  # "g": |G| along the spec's direction
MAX_CELLS = 100_000


@dataclass(frozen=True)
class EnvelopeSpec:
    """What to sweep: axes, levels (g) and onset rates (g/s), and the demand's template."""

    axes: tuple[str, ...] = ("gz",)
    levels_g: tuple[float, ...] = tuple(float(v) for v in range(2, 17))
    onsets_g_per_s: tuple[float, ...] = (0.5, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 12.0, 15.0)
    baseline_g: tuple[float, float, float] = (0.0, 0.0, 1.4)
    direction: tuple[float, float, float] = (0.0, 0.0, 1.0)  # for the "g" axis
    hold_s: float = 15.0
    lead_s: float = 2.0
    rate_hz: float = 200.0

    @property
    def cells(self) -> int:
        return len(self.axes) * len(self.levels_g) * len(self.onsets_g_per_s)


def demand(spec: EnvelopeSpec, axis: str, level: float, onset: float) -> Demand:
    """The cell's ramp-hold-return demand (knots), from rest in the baseline load."""
    base = np.array(spec.baseline_g, dtype=float)
    if axis == "g":
        unit = np.array(spec.direction, dtype=float) / np.linalg.norm(spec.direction)
        start, peak, lo = unit * np.linalg.norm(base), unit * level, float(np.linalg.norm(base))
    else:
        i = AXES.index(axis)
        start, peak, lo = base, base.copy(), float(base[i])
        peak[i] = level
    ramp = abs(level - lo) / onset
    t = np.cumsum([0.0, spec.lead_s, ramp, spec.hold_s, ramp, spec.lead_s])
    g = np.array([start, start, peak, peak, start, start])
    return Demand(t, g, source=f"envelope {axis} {level:g} g at {onset:g} g/s")


def cell_name(axis: str, level: float, onset: float) -> str:
    return f"{'g-magnitude' if axis == 'g' else axis}-{level:g}g-{onset:g}gps"


def envelope_tasks(spec: EnvelopeSpec, machine: Machine, method: str | None = None) -> list[Job]:
    """A task per cell, named by axis, level and onset rate, with those as its row's columns."""
    tasks = []
    for axis in spec.axes:
        for level in spec.levels_g:
            for onset in spec.onsets_g_per_s:
                name = cell_name(axis, level, onset)
                problem = Problem(name, machine, demand(spec, axis, level, onset), spec.rate_hz,
                                  source=f"envelope: {axis} to {level:g} g at {onset:g} g/s")
                labels = (("axis", axis), ("level_g", level), ("onset_g_per_s", onset))
                tasks.append(Job(name, problem, method, labels))
    return tasks


def parse_values(text: str, option: str, positive: bool = False) -> tuple[float, ...]:
    """`2:16:1` (from, to inclusive, step) or `0.5,1,2,3` (a list) from the command line."""
    try:
        if ":" in text:
            lo, hi, step = (float(v) for v in text.split(":"))
            if not step > 0 or hi < lo:
                raise ValueError
            n = int(math.floor((hi - lo) / step + 1e-9)) + 1
            if n > MAX_CELLS:
                raise ValueError
            values = tuple(round(lo + k * step, 10) for k in range(n))
        else:
            values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise ProblemError("command line", option, text, "must be FROM:TO:STEP (STEP > 0, TO >= FROM) "
                           "or a list of numbers separated by commas") from None
    if not all(math.isfinite(v) and (v > 0 or not positive) for v in values):
        rule = "every value must be a positive number" if positive else "every value must be finite"
        raise ProblemError("command line", option, text, rule)
    return values


def check_spec(spec: EnvelopeSpec, where: str = "command line") -> EnvelopeSpec:
    """The spec, or ProblemError naming what no envelope can have."""
    for axis in spec.axes:
        if axis not in ENVELOPE_AXES:
            raise ProblemError(where, "axis", axis, f"must be one of {', '.join(ENVELOPE_AXES)}")
    if not all(v > 0 for v in spec.onsets_g_per_s):
        raise ProblemError(where, "onsets", list(spec.onsets_g_per_s), "every onset rate must be positive")
    if np.linalg.norm(spec.baseline_g) < 1.0 - 1e-9:
        raise ProblemError(where, "baseline_g", list(spec.baseline_g), "|G| at rest is at least 1 g")
    if np.linalg.norm(spec.direction) == 0:
        raise ProblemError(where, "direction", list(spec.direction), "must not be the zero vector")
    if not 0 < spec.cells <= MAX_CELLS:
        raise ProblemError(where, "levels", spec.cells, f"the grid must have 1 to {MAX_CELLS} cells")
    return spec


def read_study(path: Path) -> tuple[EnvelopeSpec, str | None, tuple[tuple[str, tuple[float, ...]], ...]]:
    """A study file: [envelope] (axes, levels_g, onsets_g_per_s: lists or {from, to, step}, baseline_g,
    direction, hold_s, lead_s, rate_hz), optional machine = "..." and [vary] key = [values]."""
    file = str(path)
    top = Table(file, read_toml(path))
    top.check_keys(["machine", "envelope", "vary"])
    env = top.table("envelope")
    env.check_keys(["axes", "levels_g", "onsets_g_per_s", "baseline_g", "direction", "hold_s", "lead_s", "rate_hz"])
    base = EnvelopeSpec()

    def values(key: str, default: tuple[float, ...]) -> tuple[float, ...]:
        if not env.has(key):
            return default
        raw = env.data[key]
        if isinstance(raw, dict):
            sweep = env.table(key)
            sweep.check_keys(["from", "to", "step"])
            text = f"{sweep.number('from')}:{sweep.number('to')}:{sweep.number('step', positive=True)}"
        elif isinstance(raw, list) and raw and all(isinstance(v, int | float) and not isinstance(v, bool) for v in raw):
            text = ",".join(str(v) for v in raw)
        else:
            raise env.fail(key, raw, "must be a list of numbers or a table {from, to, step}")
        try:
            return parse_values(text, key)
        except ProblemError as exc:
            raise env.fail(key, raw, exc.rule) from None

    axes = env.data.get("axes", list(base.axes))
    if not isinstance(axes, list) or not all(isinstance(a, str) for a in axes) or not axes:
        raise env.fail("axes", axes, f"must be a list of axis names ({', '.join(ENVELOPE_AXES)})")
    for a in axes:
        if a not in ENVELOPE_AXES:
            raise env.fail("axes", a, f"must be one of {', '.join(ENVELOPE_AXES)}")
    spec = EnvelopeSpec(
        axes=tuple(axes),
        levels_g=values("levels_g", base.levels_g),
        onsets_g_per_s=values("onsets_g_per_s", base.onsets_g_per_s),
        baseline_g=env.numbers("baseline_g", 3, base.baseline_g),  # type: ignore[arg-type]
        direction=env.numbers("direction", 3, base.direction),  # type: ignore[arg-type]
        hold_s=env.number("hold_s", base.hold_s, nonnegative=True, high=3600.0),
        lead_s=env.number("lead_s", base.lead_s, nonnegative=True, high=3600.0),
        rate_hz=env.number("rate_hz", base.rate_hz, positive=True, high=1000.0),
    )
    vary = []
    varied = top.table("vary")
    for key in varied.data:
        raw = varied.data[key]
        if key not in machine_keys():
            raise varied.fail(key, raw, f"unknown key (known: {', '.join(machine_keys())})")
        if not isinstance(raw, list) or not raw or not all(isinstance(v, int | float) for v in raw):
            raise varied.fail(key, raw, "must be a list of numbers")
        vary.append((key, tuple(float(v) for v in raw)))
    machine = top.string("machine") if top.has("machine") else None
    return check_spec(spec, file), machine, tuple(vary)
