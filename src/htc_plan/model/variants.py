"""Machine variants: one limit or dimension of a machine changed by name, as `KEY=VALUE`.

The keys are the names `verify` gives the limits (`pitch.acceleration`, `gz.onset`, `arm.speed`,
...), plus the machine's dimensions (`arm.length_m`) and the two sides of each G range
(`gz.max_g`, `gz.min_g`). Values are in the machine file's units (rad, rad/s, rad/s², rad/s³,
g, g/s, m). Used by `plan --machine-limit` and by the studies' `--vary`.
"""

from __future__ import annotations

import math
from dataclasses import replace

from .errors import ProblemError
from .machine import AXES, JOINTS, Machine, machine_data, read_machine

_JOINT_UNITS = {"acceleration": "rad/s²", "jerk": "rad/s³"}  # a joint's keys, with their units
_AXIS_UNITS = {"onset": "g/s", "max_g": "g", "min_g": "g"}  # a G axis's


def machine_keys() -> dict[str, str]:
    """Every key a variant may change, with its unit."""
    keys = {f"{j}.{k}": unit for j in JOINTS for k, unit in _JOINT_UNITS.items()}
    keys |= {"arm.speed": "rad/s", "arm.length_m": "m", "cabin.rate": "rad/s", "cabin.coupled": "rad/s²"}
    keys |= {f"{a}.{k}": unit for a in AXES for k, unit in _AXIS_UNITS.items()}
    return keys


def file_key(key: str) -> tuple[str | None, str]:
    """Where a variant key is in a machine file: (its table, None for the top level; its key)."""
    part, _, item = key.partition(".")
    if key == "arm.length_m":
        return None, "arm_length_m"
    if part == "cabin":
        return "cabin", {"rate": "max_rate_rad_per_s", "coupled": "max_cross_coupled_rad_per_s2"}[item]
    if part in JOINTS:
        return part, {"speed": "max_speed_rad_per_s", "acceleration": "max_acceleration_rad_per_s2",
                      "jerk": "max_jerk_rad_per_s3"}[item]
    return part, {"onset": "max_onset_g_per_s", "max_g": "max_g", "min_g": "min_g"}[item]


def with_value(machine: Machine, key: str, value: float) -> Machine:
    """The machine with `key` set to `value` (units of machine_keys()), checked by the machine
    file's own rules (the machine is written as its file's contents, changed, and read again);
    ValueError names the rule."""
    if key not in machine_keys():
        raise ValueError(f"the key must be one of {', '.join(machine_keys())}")
    if not math.isfinite(value):
        raise ValueError("the value must be a finite number")
    label = f"{machine.name} ({key}={value:g})"
    data = machine_data(machine)
    table, name = file_key(key)
    (data if table is None else data[table])[name] = value  # type: ignore[index]
    data["name"] = label
    try:
        return replace(read_machine(data, label), source=machine.source)
    except ProblemError as exc:
        raise ValueError(exc.rule) from None


def parse_assignment(text: str, option: str, many: bool = False) -> tuple[str, tuple[float, ...]]:
    """`KEY=VALUE` (or `KEY=V1,V2,...` when many) from the command line; ProblemError naming the
    option, the text and the rule."""
    key, sep, values = text.partition("=")
    key = key.strip()
    if not sep or key not in machine_keys():
        rule = f"must be KEY=VALUE with KEY one of {', '.join(machine_keys())}"
        raise ProblemError("command line", option, text, rule)
    try:
        numbers = tuple(float(v) for v in values.split(",")) if many else (float(values),)
    except ValueError:
        rule = "the values must be numbers separated by commas" if many else "the value must be a number"
        raise ProblemError("command line", option, text, rule) from None
    return key, numbers


def machine_variant(machine: Machine, assignments: list[tuple[str, float]], option: str) -> Machine:
    """The machine with every (key, value) applied in turn; ProblemError naming the bad one."""
    for key, value in assignments:
        try:
            machine = with_value(machine, key, value)
        except ValueError as exc:
            raise ProblemError("command line", option, f"{key}={value:g}", str(exc)) from None
    return machine


def value_of(machine: Machine, key: str) -> float | None:
    """The machine's value for a variant key (None: unlimited), read where its file holds it."""
    table, name = file_key(key)
    data = machine_data(machine)
    return (data if table is None else data[table]).get(name)  # type: ignore[union-attr]
