"""The centrifuge: geometry and limits, loaded from a machine file (TOML).

HTC-07 ships as package data and is the default machine.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from .errors import ProblemError
from .kinematics import g_magnitude_squared
from .tomlread import Table, read_toml

JOINTS = ("arm", "roll", "pitch")
AXES = ("gx", "gy", "gz")


@dataclass(frozen=True)
class JointLimits:
    """Limits of one joint. Angles in rad, speed in rad/s, acceleration in rad/s², jerk in rad/s³;
    None = unbounded."""

    name: str
    max_acceleration: float
    max_speed: float | None = None
    min_angle: float | None = None
    max_angle: float | None = None
    max_jerk: float | None = None


@dataclass(frozen=True)
class AxisLimits:
    """Cabin-frame load limits of one axis: G range in g, onset rate in g/s."""

    name: str
    min_g: float
    max_g: float
    max_onset: float


@dataclass(frozen=True)
class CabinLimits:
    """Optional limits on the cabin's motion as the trainee feels it (head axes): the magnitude
    of its angular rate (rad/s) and of the cross-coupled part of its angular acceleration
    (rad/s²); None = no limit (the default: Table 1 has none)."""

    max_rate: float | None = None
    max_coupled: float | None = None


@dataclass(frozen=True)
class Machine:
    """A three-joint centrifuge (arm, roll ring, pitch cabin) and its limits."""

    name: str
    arm_length_m: float
    gravity_m_per_s2: float
    arm: JointLimits
    roll: JointLimits
    pitch: JointLimits
    gx: AxisLimits
    gy: AxisLimits
    gz: AxisLimits
    source: str = ""
    points: tuple[tuple[str, tuple[float, float, float]], ...] = (("head", (0.0, 0.0, 0.0)),)
    cabin: CabinLimits = CabinLimits()
    stop_onset: float | None = None  # [stop] onset_g_per_s: a controlled stop's onset rate (g/s); None: the Gz limit

    def point(self, name: str) -> tuple[float, float, float]:
        """A named cabin point's offset from the gimbal centre (m, cabin axes)."""
        return dict(self.points)[name]

    @property
    def joints(self) -> tuple[JointLimits, JointLimits, JointLimits]:
        return (self.arm, self.roll, self.pitch)

    @property
    def axes(self) -> tuple[AxisLimits, AxisLimits, AxisLimits]:
        return (self.gx, self.gy, self.gz)

    @property
    def max_g_magnitude(self) -> float:
        """|G| at the arm's top speed in steady state (g): the |G|² identity at ψ̈ = 0."""
        return float(g_magnitude_squared(self.arm.max_speed or 0.0, 0.0, self.arm_length_m,
                                         self.gravity_m_per_s2)) ** 0.5


def default_machine() -> Machine:
    """HTC-07, the machine of the reference paper."""
    ref = resources.files("htc_plan") / "machines" / "htc-07.toml"
    with resources.as_file(ref) as path:
        return load_machine(path, label="HTC-07 (built in)")


def find_machine(name: str, relative_to: Path | None = None, file: str = "", key: str = "machine") -> Machine:
    """A machine by built-in name (case-insensitive, e.g. "HTC-07") or by a file path."""
    if name.lower() in ("htc-07", "htc07", "default"):
        return default_machine()
    path = Path(name)
    if relative_to is not None and not path.is_absolute():
        path = relative_to / path
    if not path.is_file():
        raise ProblemError(file, key, name, "must be 'HTC-07' or the path of a machine file (.toml)")
    return load_machine(path)


def load_machine(path: Path, label: str | None = None) -> Machine:
    """Load and validate a machine file; raise ProblemError naming the first bad value."""
    path = Path(path)
    return read_machine(read_toml(path), label or str(path), path.stem)


def machine_data(machine: Machine) -> dict[str, object]:
    """The machine as the contents of its file (what read_machine reads back to an equal machine;
    a limit that is None is left out: unlimited)."""
    def joint(j: JointLimits) -> dict[str, float]:
        fields = {"max_speed_rad_per_s": j.max_speed, "min_angle_rad": j.min_angle, "max_angle_rad": j.max_angle,
                  "max_acceleration_rad_per_s2": j.max_acceleration, "max_jerk_rad_per_s3": j.max_jerk}
        return {k: v for k, v in fields.items() if v is not None}

    cabin = {"max_rate_rad_per_s": machine.cabin.max_rate, "max_cross_coupled_rad_per_s2": machine.cabin.max_coupled}
    return {"name": machine.name, "arm_length_m": machine.arm_length_m, "gravity_m_per_s2": machine.gravity_m_per_s2,
            "points": {n: list(p) for n, p in machine.points},
            **{j.name: joint(j) for j in machine.joints},
            **{a.name: {"min_g": a.min_g, "max_g": a.max_g, "max_onset_g_per_s": a.max_onset} for a in machine.axes},
            "cabin": {k: v for k, v in cabin.items() if v is not None},
            **({"stop": {"onset_g_per_s": machine.stop_onset}} if machine.stop_onset is not None else {})}


def machine_toml(machine: Machine) -> str:
    """The machine as a machine file's text (TOML; every number as Python writes it, which reads
    back the same float)."""
    data = machine_data(machine)
    tables = {k: v for k, v in data.items() if isinstance(v, dict)}
    lines = [f"{k} = {_toml_value(v)}" for k, v in data.items() if k not in tables]
    for name, table in tables.items():
        lines += ["", f"[{name}]", *(f"{k} = {_toml_value(v)}" for k, v in table.items())]
    return "\n".join(lines) + "\n"


def _toml_value(value: object) -> str:
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)  # a TOML basic string: JSON's escapes are TOML's
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(float(value))  # type: ignore[arg-type]


def read_machine(data: dict[str, object], file: str, name: str = "machine") -> Machine:
    """A machine from the contents of a machine file, every value checked by the file's rules;
    ProblemError naming file, the first bad key, its value and the rule. name: where the file
    has none."""
    top = Table(file, data)
    top.check_keys(["name", "arm_length_m", "gravity_m_per_s2", "points", "cabin", "stop", *JOINTS, *AXES])
    arm_length = top.number("arm_length_m", positive=True, high=1000.0)
    gravity = top.number("gravity_m_per_s2", 9.81, positive=True, high=1000.0)

    def joint(name: str, angle_range: bool, speed: bool) -> JointLimits:
        t = top.table(name, required=True)
        keys = ["max_acceleration_rad_per_s2", "max_jerk_rad_per_s3"]
        keys += ["max_speed_rad_per_s"] if speed else []
        keys += ["min_angle_rad", "max_angle_rad"] if angle_range else []
        t.check_keys(keys)
        acc = t.number("max_acceleration_rad_per_s2", nonnegative=True, high=1e4)
        top_speed = t.number("max_speed_rad_per_s", positive=True, high=1e3) if speed else None
        lo = hi = None
        if angle_range:
            lo = t.number("min_angle_rad", low=-1e3, high=1e3)
            hi = t.number("max_angle_rad", low=-1e3, high=1e3)
            if not lo < hi:
                raise t.fail("max_angle_rad", hi, f"must be greater than min_angle_rad ({lo:g})")
            if not lo <= 0.0 <= hi:
                raise t.fail("min_angle_rad", lo, "the range must contain 0 (the upright cabin)")
        # no max_jerk_rad_per_s3: the joint's jerk is unlimited
        jerk = t.number("max_jerk_rad_per_s3", positive=True, high=1e5) if t.has("max_jerk_rad_per_s3") else None
        return JointLimits(name, acc, top_speed, lo, hi, jerk)

    def axis(name: str, rest_g: float) -> AxisLimits:
        t = top.table(name, required=True)
        t.check_keys(["min_g", "max_g", "max_onset_g_per_s"])
        lo = t.number("min_g", low=-1e3, high=1e3)
        hi = t.number("max_g", low=-1e3, high=1e3)
        if not lo < hi:
            raise t.fail("max_g", hi, f"must be greater than min_g ({lo:g})")
        if not lo <= rest_g <= hi:
            raise t.fail("min_g", lo, f"the range must contain the at-rest load {rest_g:g} g")
        onset = t.number("max_onset_g_per_s", positive=True, high=1e3)
        return AxisLimits(name, lo, hi, onset)

    points = {"head": (0.0, 0.0, 0.0)}  # the paper's head, at the gimbal centre, unless the file says otherwise
    if top.has("points"):
        pt = top.table("points")
        for key in pt.data:
            points[key] = tuple(float(v) for v in pt.numbers(key, 3))
            if max(abs(v) for v in points[key]) > 5.0:
                raise pt.fail(key, list(points[key]), "a cabin point must lie within 5 m of the gimbal centre")
    cab = top.table("cabin")
    cab.check_keys(["max_rate_rad_per_s", "max_cross_coupled_rad_per_s2"])
    cabin = CabinLimits(*(cab.number(k, positive=True, high=1e3) if cab.has(k) else None
                          for k in ("max_rate_rad_per_s", "max_cross_coupled_rad_per_s2")))
    stop = top.table("stop")
    stop.check_keys(["onset_g_per_s"])
    stop_onset = stop.number("onset_g_per_s", positive=True, high=1e3) if stop.has("onset_g_per_s") else None
    return Machine(
        name=top.string("name", name),
        arm_length_m=arm_length,
        gravity_m_per_s2=gravity,
        arm=joint("arm", angle_range=False, speed=True),
        roll=joint("roll", angle_range=True, speed=False),
        pitch=joint("pitch", angle_range=True, speed=False),
        gx=axis("gx", 0.0),
        gy=axis("gy", 0.0),
        gz=axis("gz", 1.0),
        source=file,
        points=tuple(points.items()),  # type: ignore[arg-type]
        cabin=cabin,
        stop_onset=stop_onset,
    )
