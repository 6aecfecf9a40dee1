"""Typed, validated reading of TOML tables with errors that name file, key, value and rule."""

from __future__ import annotations

import math
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import ProblemError

_MISSING = object()


def read_toml(path: Path, text: str | None = None) -> dict[str, Any]:
    """Parse a TOML file (or the given text) into a dict, or raise ProblemError."""
    try:
        raw = path.read_bytes() if text is None else text.encode()
    except OSError as exc:
        raise ProblemError(str(path), "", "", f"cannot be read ({exc.strerror})") from None
    if not raw.strip():
        raise ProblemError(str(path), "", "", "the file is empty")
    try:
        return tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise ProblemError(str(path), "", "", "is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise ProblemError(str(path), "", "", f"TOML syntax error: {exc}") from None


@dataclass(frozen=True)
class Table:
    """One TOML table with its file and dotted key path, for error messages."""

    file: str
    data: dict[str, Any]
    prefix: str = ""

    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def fail(self, name: str, value: object, rule: str) -> ProblemError:
        return ProblemError(self.file, self.key(name), value, rule)

    def check_keys(self, allowed: Iterable[str]) -> None:
        """Reject unknown keys, suggesting the closest known one."""
        allowed = list(allowed)
        for name in self.data:
            if name not in allowed:
                import difflib  # only for a misspelt key's suggestion

                close = difflib.get_close_matches(name, allowed, n=1)
                hint = f"; did you mean '{close[0]}'?" if close else ""
                known = ", ".join(sorted(allowed))
                raise self.fail(name, self.data[name], f"unknown key (known: {known}){hint}")

    def has(self, name: str) -> bool:
        return name in self.data

    def table(self, name: str, required: bool = False) -> Table:
        value = self.data.get(name, _MISSING)
        if value is _MISSING:
            if required:
                raise self.fail(name, "", "is required")
            value = {}
        if not isinstance(value, dict):
            raise self.fail(name, value, "must be a table")
        return Table(self.file, value, self.key(name))

    def tables(self, name: str) -> list[Table]:
        """An array of tables ([[name]]), possibly empty."""
        value = self.data.get(name, [])
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise self.fail(name, value, "must be an array of tables ([[...]])")
        return [Table(self.file, v, f"{self.key(name)}[{i}]") for i, v in enumerate(value)]

    def string(self, name: str, default: Any = _MISSING, choices: Iterable[str] | None = None) -> str:
        value = self.data.get(name, default)
        if value is _MISSING:
            raise self.fail(name, "", "is required")
        if not isinstance(value, str):
            raise self.fail(name, value, "must be a string")
        if choices is not None:
            choices = list(choices)
            if value not in choices:
                raise self.fail(name, value, f"must be one of {', '.join(choices)}")
        return value

    def number(
        self,
        name: str,
        default: Any = _MISSING,
        *,
        positive: bool = False,
        nonnegative: bool = False,
        low: float | None = None,
        high: float | None = None,
    ) -> float:
        """A finite real number, with optional sign and range rules."""
        value = self.data.get(name, default)
        if value is _MISSING:
            raise self.fail(name, "", "is required")
        return check_number(self, name, value, positive, nonnegative, low, high)

    def integer(self, name: str, default: Any = _MISSING, *, low: int = 1, high: int | None = None) -> int:
        value = self.data.get(name, default)
        if value is _MISSING:
            raise self.fail(name, "", "is required")
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(name, value, "must be a whole number")
        if value < low or (high is not None and value > high):
            bound = f"from {low} to {high}" if high is not None else f"at least {low}"
            raise self.fail(name, value, f"must be {bound}")
        return value

    def numbers(
        self, name: str, count: int, default: Any = _MISSING, *, nonnegative: bool = False
    ) -> tuple[float, ...]:
        value = self.data.get(name, default)
        if value is _MISSING:
            raise self.fail(name, "", "is required")
        if not isinstance(value, list | tuple) or len(value) != count:
            raise self.fail(name, value, f"must be a list of {count} numbers")
        return tuple(check_number(self, name, v, False, nonnegative, None, None) for v in value)


def check_number(
    table: Table,
    name: str,
    value: object,
    positive: bool = False,
    nonnegative: bool = False,
    low: float | None = None,
    high: float | None = None,
) -> float:
    """Validate one number read from a table; raise the table's error when a rule is broken."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise table.fail(name, value, "must be a number")
    x = float(value)
    if not math.isfinite(x):
        raise table.fail(name, value, "must be a finite number")
    if positive and x <= 0:
        raise table.fail(name, value, "must be greater than 0")
    if nonnegative and x < 0:
        raise table.fail(name, value, "must not be negative")
    if low is not None and x < low:
        raise table.fail(name, value, f"must be at least {low:g}")
    if high is not None and x > high:
        raise table.fail(name, value, f"must be at most {high:g}")
    return x
