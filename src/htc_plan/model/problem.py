"""A planning problem: machine + demand + settings, loaded from a problem TOML or a demand CSV."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from enum import StrEnum
from pathlib import Path

from .demand import Demand, demand_from_segments, read_demand_csv, read_segments, seat_to_cabin
from .errors import ProblemError
from .machine import AXES, Machine, default_machine, find_machine
from .tomlread import Table, read_toml


class Method(StrEnum):
    """Planners: the paper's analytic inverse kinematics, its limited version, the optimal one."""

    ANALYTIC = "analytic"
    LIMITED = "limited"
    OPTIMAL = "optimal"


class ArmOffset(StrEnum):
    """How the analytic planner lowers |G|: by time reversal (ours) or the paper's elliptic series."""

    REVERSAL = "reversal"
    ELLIPTIC = "elliptic"


class Solver(StrEnum):
    """NLP solvers of the optimal planner."""

    BANDED = "banded"
    IPOPT = "ipopt"
    FATROP = "fatrop"


class WarmStart(StrEnum):
    """First guesses of the optimal planner."""

    ANALYTIC = "analytic"
    LIMITED = "limited"
    QUASI_STATIC = "quasi-static"


METHODS = tuple(Method)
ARM_OFFSET_METHODS = tuple(ArmOffset)
SOLVERS = tuple(Solver)
WARM_STARTS = tuple(WarmStart)
_ENUMS = {"method": Method, "arm_offset": ArmOffset, "solver": Solver, "warm_start": WarmStart}


@dataclass(frozen=True)
class VestibularThresholds:
    """Detection thresholds of the vestibular load (deg/s, deg/s²): typical perception thresholds
    of the semicircular canals (checks.vestibular says where from)."""

    rate_deg_per_s: float = 2.0
    acceleration_deg_per_s2: float = 0.5


@dataclass(frozen=True)
class PlannerSettings:
    """How to plan. Times in s; weights on the (x, y, z) squared G error."""

    method: Method = Method.OPTIMAL
    arm_offset: ArmOffset = ArmOffset.REVERSAL
    control_dt_s: float = 0.05
    weights: tuple[float, float, float] = (1.0, 1.0, 1.0)
    regularisation: float = 1e-4
    solver: Solver = Solver.BANDED
    warm_start: WarmStart = WarmStart.ANALYTIC
    max_iter: int = 500
    tol: float = 1e-10
    time_limit_s: float | None = None
    rate_weight: float = 0.0  # on the head's squared angular rate (g² per (rad/s)²)
    coupled_weight: float = 0.0  # on the squared cross-coupled angular acceleration (g² per (rad/s²)²)
    cone_deg: float = 0.0  # G may point this far off the demanded direction at no cost (COHAM)

    def __post_init__(self) -> None:
        for name, kind in _ENUMS.items():  # the same spellings in TOML, on the command line and in JSON
            object.__setattr__(self, name, kind(getattr(self, name)))

    def as_dict(self) -> dict[str, object]:
        return {k: (list(v) if isinstance(v, tuple) else str(v) if isinstance(v, StrEnum) else v)
                for k, v in self.__dict__.items()}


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

    def with_settings(self, **changes: object) -> Problem:
        return replace(self, settings=replace(self.settings, **changes))


def load_problem(path: str | Path) -> Problem:
    """Load a problem `.toml`, or a demand `.csv` (then HTC-07 at 200 Hz); raise ProblemError."""
    path = Path(path)
    if path.suffix.lower() == ".csv":
        demand = read_demand_csv(path)
        return Problem(path.stem, default_machine(), demand, source=str(path))
    if path.suffix.lower() != ".toml":
        raise ProblemError(str(path), "", path.suffix, "must be a problem .toml or a demand .csv")
    file = str(path)
    top = Table(file, read_toml(path))
    top.check_keys(["name", "description", "machine", "rate_hz", "demand", "planner", "vestibular"])
    name = top.string("name", path.stem)
    top.string("description", "")
    machine = find_machine(top.string("machine", "HTC-07"), path.parent, file) if top.has("machine") \
        else default_machine()
    rate = top.number("rate_hz", 200.0, positive=True, low=1.0, high=10_000.0)
    table = top.table("demand", required=True)
    demand = _read_demand(table, path)
    point, point_m = _read_point(table, machine)
    settings = _read_settings(top.table("planner"), rate)
    thresholds = _read_thresholds(top.table("vestibular"))
    seat = table.number("seat_back_deg", 0.0, low=-90.0, high=90.0)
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


def _read_demand(table: Table, path: Path) -> Demand:
    seat = table.number("seat_back_deg", 0.0, low=-90.0, high=90.0)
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


def _read_settings(table: Table, rate_hz: float) -> PlannerSettings:
    table.check_keys(["method", "arm_offset", "control_dt_s", "weights", "regularisation",
                      "solver", "warm_start", "max_iter", "tol", "time_limit_s", "rate_weight",
                      "coupled_weight", "cone_deg"])
    d = PlannerSettings()
    control_dt = table.number("control_dt_s", d.control_dt_s, positive=True, low=1.0 / rate_hz, high=10.0)
    weights = table.numbers("weights", 3, d.weights, nonnegative=True)
    if sum(weights) <= 0:
        raise table.fail("weights", list(weights), "at least one weight must be greater than 0")
    limit = table.number("time_limit_s", positive=True) if table.has("time_limit_s") else None
    return PlannerSettings(
        method=table.string("method", d.method, METHODS),
        arm_offset=table.string("arm_offset", d.arm_offset, ARM_OFFSET_METHODS),
        control_dt_s=control_dt,
        weights=weights,  # type: ignore[arg-type]
        regularisation=table.number("regularisation", d.regularisation, nonnegative=True, high=1.0),
        solver=table.string("solver", d.solver, SOLVERS),
        warm_start=table.string("warm_start", d.warm_start, WARM_STARTS),
        max_iter=table.integer("max_iter", d.max_iter, low=1, high=100_000),
        tol=table.number("tol", d.tol, positive=True, high=1.0),
        time_limit_s=limit,
        rate_weight=table.number("rate_weight", d.rate_weight, nonnegative=True, high=1e6),
        coupled_weight=table.number("coupled_weight", d.coupled_weight, nonnegative=True, high=1e6),
        cone_deg=table.number("cone_deg", d.cone_deg, nonnegative=True, high=45.0),
    )
