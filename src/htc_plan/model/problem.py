"""A planning problem: machine + demand + settings, loaded from a problem TOML or a demand CSV."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path

import numpy as np

from .demand import Demand, demand_from_segments, read_demand_csv, read_segments, seat_to_cabin
from .errors import ProblemError
from .inverse import arm_k, arm_reversal
from .machine import AXES, Machine, default_machine, find_machine
from .settings import (  # noqa: F401 - the settings' names, also known here
    ARM_OFFSET_METHODS,
    METHODS,
    PLANNERS,
    SETTINGS,
    SOLVERS,
    WARM_STARTS,
    ArmOffset,
    Method,
    PlannerSettings,
    Solver,
    WarmStart,
    read_settings,
)
from .tomlread import Table, read_toml


@dataclass(frozen=True)
class VestibularThresholds:
    """Detection thresholds of the vestibular load (deg/s, deg/s²): typical perception thresholds
    of the semicircular canals (checks.vestibular says where from)."""

    rate_deg_per_s: float = 2.0
    acceleration_deg_per_s2: float = 0.5


@dataclass(frozen=True)
class Problem:
    """What to plan: the machine, the demand, the output rate (Hz) and the planner settings."""

    name: str
    machine: Machine
    demand: Demand
    rate_hz: float = 200.0
    settings: PlannerSettings = field(default_factory=PlannerSettings)
    source: str = ""
    point: str = "head"  # where in the cabin the demand is for: a machine point's name, or "custom"
    point_m: tuple[float, float, float] = (0.0, 0.0, 0.0)  # its offset from the gimbal centre (m, cabin axes)
    vestibular: VestibularThresholds = field(default_factory=VestibularThresholds)
    seat_back_deg: float = 0.0  # the pilot's recline; the demand's segments were along the body

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz

    @cached_property
    def exact_arm(self) -> tuple[np.ndarray, np.ndarray]:
        """The arm's speed and acceleration (rad/s, rad/s²) that give the demand's |G| exactly on
        the output grid (inverse.arm_reversal), whatever the arm's limits: the demand's diagnosis
        and the analytic planner both start from it, so it is marched once per problem."""
        g_ref = self.demand.sample(self.demand.grid(self.rate_hz))
        motion = arm_reversal(arm_k(g_ref, self.machine.arm_length_m, self.machine.gravity_m_per_s2), self.dt)
        for column in motion:
            column.setflags(write=False)  # shared by its readers
        return motion

    def with_settings(self, **changes: object) -> Problem:
        """The problem with settings changed, unchecked (the planners' own changes; a user's go
        through configured)."""
        return replace(self, settings=replace(self.settings, **changes))

    def configured(self, changes: Mapping[str, object], file: str = "settings",
                   names: Mapping[str, str] | None = None, text: bool = False) -> Problem:
        """The problem with the settings changed, each checked by its setting; ProblemError names
        file and the key (names: the name the user wrote it under, such as a command-line flag);
        text: values may be text to parse (the command line's)."""
        names = names or {}
        checked: dict[str, object] = {}
        for key, value in changes.items():
            if key not in SETTINGS:
                raise ProblemError(file, names.get(key, key), value, f"unknown setting (known: {', '.join(SETTINGS)})")
            checked[key] = SETTINGS[key].check(value, self.rate_hz, file, names.get(key, key), text)
        return replace(self, settings=replace(self.settings, **checked)) if checked else self


def load_problem(path: str | Path, text: str | None = None) -> Problem:
    """Load a problem `.toml`, or a demand `.csv` (then HTC-07 at 200 Hz); raise ProblemError.
    text: a problem TOML's contents, read as if it were the file at path (its machine and demand
    files found beside path)."""
    path = Path(path)
    if path.suffix.lower() == ".csv" and text is None:
        demand = read_demand_csv(path)
        return Problem(path.stem, default_machine(), demand, source=str(path))
    if path.suffix.lower() != ".toml":
        raise ProblemError(str(path), "", path.suffix, "must be a problem .toml or a demand .csv")
    file = str(path)
    top = Table(file, read_toml(path, text))
    top.check_keys(["name", "description", "machine", "rate_hz", "demand", "planner", "vestibular"])
    name = top.string("name", path.stem)
    top.string("description", "")
    machine = find_machine(top.string("machine", "HTC-07"), path.parent, file) if top.has("machine") \
        else default_machine()
    rate = top.number("rate_hz", 200.0, positive=True, low=1.0, high=10_000.0)
    table = top.table("demand", required=True)
    seat = table.number("seat_back_deg", 0.0, low=-90.0, high=90.0)
    demand = _read_demand(table, path, seat)
    point, point_m = _read_point(table, machine)
    settings = read_settings(top.table("planner"), rate)
    thresholds = _read_thresholds(top.table("vestibular"))
    return Problem(name, machine, demand, rate, settings, file, point, point_m, thresholds, seat)


def _read_thresholds(table: Table) -> VestibularThresholds:
    table.check_keys(["rate_threshold_deg_per_s", "acceleration_threshold_deg_per_s2"])
    d = VestibularThresholds()
    return VestibularThresholds(
        table.number("rate_threshold_deg_per_s", d.rate_deg_per_s, positive=True, high=1e4),
        table.number("acceleration_threshold_deg_per_s2", d.acceleration_deg_per_s2, positive=True, high=1e5))


def _read_point(table: Table, machine: Machine) -> tuple[str, tuple[float, float, float]]:
    """[demand] point = "heart" (a point of the machine file) or point_m = [x, y, z] (m, cabin axes)."""
    if table.has("point") and table.has("point_m"):
        raise table.fail("point_m", table.data["point_m"], "give point or point_m, not both")
    if table.has("point_m"):
        offset = table.numbers("point_m", 3)
        if max(abs(v) for v in offset) > 5.0:
            raise table.fail("point_m", list(offset), "a cabin point must lie within 5 m of the gimbal centre")
        return "custom", offset  # type: ignore[return-value]
    name = table.string("point", "head", [n for n, _ in machine.points])
    return name, machine.point(name)


def _read_demand(table: Table, path: Path, seat: float) -> Demand:
    """The demand along the cabin's axes (seat: the pilot's recline, deg, its segments along the body)."""
    if table.has("csv"):
        table.check_keys(["csv", "seat_back_deg", "point", "point_m"])
        csv_path = Path(table.string("csv"))
        demand = read_demand_csv(csv_path if csv_path.is_absolute() else path.parent / csv_path)
    else:
        table.check_keys(["start_g", "seat_back_deg", "point", "point_m", *AXES])
        start = table.numbers("start_g", 3, (0.0, 0.0, 1.0))
        axes = {a: read_segments(table, a) for a in AXES}
        if not any(axes.values()):
            raise table.fail("gz", "", "give segments for at least one axis ([[demand.gx]], gy, gz) or csv")
        demand = demand_from_segments(table.file, start, axes)
    return seat_to_cabin(demand, seat) if seat else demand


def variation(problem: Problem, text: str, option: str = "--vs") -> Problem:
    """The problem with one setting that compare --vs may change set from KEY=VALUE."""
    key, _, value = text.partition("=")
    key = key.strip()
    vary = [k for k, s in SETTINGS.items() if s.vary]
    if key not in vary:
        raise ProblemError("command line", option, text, f"the key must be one of {', '.join(vary)}")
    return problem.configured({key: value.strip()}, "command line", {key: f"{option} {key}"}, text=True)
