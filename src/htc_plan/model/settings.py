"""The planner's settings, each once: its type, unit, range, default, help and the message when a
value is wrong. The problem file's [planner] table, the command line's options, compare's --vs,
the Python API (`Problem.configured`) and a web form (`form`) all read and check settings here.

    SETTINGS["cone_deg"].rule(200.0)       # 'must be a number from 0 to 45 (°)'
    problem.configured({"cone_deg": 10})   # the problem with it set, or ProblemError naming it
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from enum import StrEnum

from .errors import ProblemError
from .tomlread import Table


class Method(StrEnum):
    """What made a plan: a planner (the paper's analytic inverse kinematics, its limited version,
    the optimal one), or another program (a plan read from a file)."""

    ANALYTIC = "analytic"
    LIMITED = "limited"
    OPTIMAL = "optimal"
    FOLLOW = "follow"  # the live follower (htc-plan follow)
    FILE = "file"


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


PLANNERS = (Method.ANALYTIC, Method.LIMITED, Method.OPTIMAL)  # the methods that plan
METHODS = PLANNERS
ARM_OFFSET_METHODS = tuple(ArmOffset)
SOLVERS = tuple(Solver)
WARM_STARTS = tuple(WarmStart)
_ENUMS = {"method": Method, "arm_offset": ArmOffset, "solver": Solver, "warm_start": WarmStart}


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


OUTPUT_STEP = "output step"  # Setting.low of control_dt_s: the problem's own output step 1/rate_hz


@dataclass(frozen=True)
class Setting:
    """One planner setting. kind: "number", "integer", "choice" or "weights" (three numbers, not
    negative, at least one above 0); low/high: the inclusive range (low OUTPUT_STEP: 1/rate_hz);
    positive: above 0 (an open low end); optional: may be left unset (None: no limit); flag: its
    command-line option; optimal: an option of the optimal planner only; vary: compare --vs may
    change it."""

    key: str
    kind: str
    unit: str
    help: str
    low: float | str | None = None
    high: float | None = None
    positive: bool = False
    choices: tuple[str, ...] = ()
    optional: bool = False
    flag: str | None = None
    optimal: bool = False
    vary: bool = False

    @property
    def default(self) -> object:
        value = getattr(PlannerSettings(), self.key)
        return list(value) if isinstance(value, tuple) else str(value) if isinstance(value, StrEnum) else value

    def bounds(self, rate_hz: float) -> tuple[float | None, float | None]:
        """The range (low, high) for a problem at rate_hz (Hz)."""
        return (1.0 / rate_hz if self.low == OUTPUT_STEP else self.low), self.high  # type: ignore[return-value]

    def rule(self, rate_hz: float) -> str:
        """What a value must be, in words (the message when it is not)."""
        if self.kind == "choice":
            return f"must be one of {', '.join(self.choices)}"
        if self.kind == "weights":
            return "must be a list of 3 numbers, none negative, at least one greater than 0"
        low, high = self.bounds(rate_hz)
        noun = "a whole number" if self.kind == "integer" else "a number"
        unit = f" {self.unit}" if self.unit else ""
        if self.positive and high is None:
            return f"must be {noun} greater than 0{unit}"
        if self.positive:
            return f"must be {noun} greater than 0 and at most {high:g}{unit}"
        start = f"the output step {low:g}{unit}" if self.low == OUTPUT_STEP else f"{low:g}"
        return f"must be {noun} from {start} to {high:g}{unit}"

    def check(self, value: object, rate_hz: float, file: str, key: str | None = None, text: bool = False) -> object:
        """value as the setting's type, or ProblemError naming file, key (default: the setting's
        own), the value and the rule. text: the value may be text to parse (the command line's
        "0.1" or "1,2,1"); a typed source (TOML, JSON) must give numbers as numbers."""
        where = key or self.key
        fail = ProblemError(file, where, value, self.rule(rate_hz))
        if value is None and self.optional:
            return None
        if self.kind == "choice":
            if not isinstance(value, str) or value not in self.choices:
                raise fail
            return value
        if self.kind == "weights":
            if isinstance(value, str) and text:
                value = value.split(",")
            if not isinstance(value, list | tuple) or len(value) != 3:
                raise fail
            numbers = tuple(_number(v, fail, text) for v in value)
            if min(numbers) < 0 or sum(numbers) <= 0:
                raise fail
            return numbers
        x = _number(value, fail, text)
        if self.kind == "integer":
            if x != int(x) or (isinstance(value, float) and not isinstance(value, bool) and value != int(value)):
                raise fail
            x = int(x)
        low, high = self.bounds(rate_hz)
        if (self.positive and x <= 0) or (low is not None and x < low) or (high is not None and x > high):
            raise fail
        return x

    def as_dict(self, rate_hz: float = 200.0) -> dict[str, object]:
        """The setting for a form: key, kind, unit, help, default, range or choices, rule, flag."""
        low, high = self.bounds(rate_hz)
        return {"key": self.key, "kind": self.kind, "unit": self.unit, "help": self.help, "default": self.default,
                "low": low, "high": high, "positive": self.positive, "choices": list(self.choices),
                "optional": self.optional, "flag": self.flag, "optimal_only": self.optimal,
                "rule": self.rule(rate_hz)}


def _number(value: object, fail: ProblemError, text: bool) -> float:
    """A finite number from a number, or from its text where text is allowed."""
    if isinstance(value, bool) or (isinstance(value, str) and not text):
        raise fail
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise fail from None
    if not math.isfinite(x):
        raise fail
    return x


def _choices(kind: type[StrEnum]) -> tuple[str, ...]:
    return tuple(str(x) for x in kind)


_TABLE = (
    Setting("method", "choice", "", "the planner", choices=tuple(str(m) for m in (Method.ANALYTIC, Method.LIMITED,
                                                                                   Method.OPTIMAL)),
            flag="--method"),
    Setting("arm_offset", "choice", "", "how the analytic planner lowers |G| (time reversal or the paper's "
            "elliptic series)", choices=_choices(ArmOffset)),
    Setting("control_dt_s", "number", "s", "the optimal planner's control step", low=OUTPUT_STEP, high=10.0,
            flag="--control-dt", optimal=True, vary=True),
    Setting("weights", "weights", "1/g²", "weights of the x, y, z squared G error"),
    Setting("regularisation", "number", "", "weight of the controls' smoothness", low=0.0, high=1.0, vary=True),
    Setting("solver", "choice", "", "the optimal planner's NLP solver", choices=_choices(Solver), flag="--solver",
            optimal=True),
    Setting("warm_start", "choice", "", "the optimal planner's first guess", choices=_choices(WarmStart),
            flag="--warm-start", optimal=True),
    Setting("max_iter", "integer", "", "the optimal planner's iteration limit", low=1, high=100_000,
            flag="--max-iter", optimal=True),
    Setting("tol", "number", "", "the optimal planner's convergence tolerance", positive=True, high=1.0),
    Setting("time_limit_s", "number", "s", "the optimal planner's wall-time limit (none: no limit)", positive=True,
            optional=True, flag="--time-limit", optimal=True),
    Setting("rate_weight", "number", "g² per (rad/s)²", "weight of the head's squared angular rate", low=0.0,
            high=1e6, vary=True),
    Setting("coupled_weight", "number", "g² per (rad/s²)²", "weight of the squared cross-coupled angular "
            "acceleration", low=0.0, high=1e6, vary=True),
    Setting("cone_deg", "number", "°", "G may point this far off the demanded direction at no cost", low=0.0,
            high=45.0, vary=True),
)
SETTINGS: dict[str, Setting] = {s.key: s for s in _TABLE}
assert set(SETTINGS) == {f.name for f in fields(PlannerSettings)}, "every planner setting is in the table"


def read_settings(table: Table, rate_hz: float) -> PlannerSettings:
    """The [planner] table of a problem file, each key checked by its setting."""
    table.check_keys(SETTINGS)
    values = {k: SETTINGS[k].check(v, rate_hz, table.file, table.key(k)) for k, v in table.data.items()}
    return PlannerSettings(**values)  # type: ignore[arg-type]


def optimal_only(changes: Mapping[str, object], method: str, file: str = "command line") -> None:
    """ProblemError where a setting of the optimal planner only is given for another planner."""
    if method == Method.OPTIMAL:
        return
    for key, value in changes.items():
        s = SETTINGS[key]
        if s.optimal and value is not None:
            raise ProblemError(file, s.flag or key, value,
                               f"is an option of the optimal planner; the method here is {method}")


def form(rate_hz: float = 200.0) -> list[dict[str, object]]:
    """Every setting as a dict (SETTINGS order), for a form that checks what a user types."""
    return [s.as_dict(rate_hz) for s in _TABLE]
