"""The server's folder: the only place it reads problems and machines from and writes to.

Names come from the user: each is checked to be a plain file name (no folder part, no leading
dot), and every path is resolved and refused unless it lies inside the folder (or is a shipped
machine). A problem's `machine` and `[demand] csv` are held to the same rule."""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

from ..model.errors import ProblemError
from ..model.machine import Machine, default_machine, load_machine
from ..model.problem import Problem, load_problem
from ..output.files import write_atomic

BUILT_IN = ("HTC-07", "htc-07", "htc07", "default")  # the machine names find_machine knows
NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._ -]{0,99}$")  # a plain file name (no folder, no leading dot)


class Refused(Exception):
    """A path or name that leaves the folder, or is not a plain file name (HTTP 403)."""


class Exists(Exception):
    """A file that would be overwritten without the user's say (HTTP 409)."""


@dataclass(frozen=True)
class Folder:
    """root: the folder (resolved)."""

    root: Path

    @staticmethod
    def of(path: str | Path | None) -> Folder:
        """FOLDER, or the current folder's problems/ where there is one (a checkout's shipped
        problems), else the current folder."""
        if path is None:
            local = Path.cwd() / "problems"
            path = local if local.is_dir() else Path.cwd()
        root = Path(path).resolve()
        if not root.is_dir():
            raise ProblemError(str(path), "FOLDER", str(path), "must be a folder")
        return Folder(root)

    def inside(self, name: str, suffix: str = "") -> Path:
        """The path of a plain file name in the folder; Refused otherwise."""
        if not isinstance(name, str) or not NAME.match(name) or "/" in name or "\\" in name or ".." in name:
            raise Refused(f"{name!r} is not a plain file name (letters, digits, '.', '_', '-', ' ')")
        path = (self.root / (name if name.endswith(suffix) else name + suffix)).resolve()
        if not path.is_relative_to(self.root):
            raise Refused(f"{name!r} leaves the folder")
        return path

    def _kind(self, path: Path) -> str:
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
            return "unreadable"
        return "problem" if "demand" in data else "machine" if "arm" in data else "other"

    def problems(self) -> list[dict[str, str]]:
        """Every problem file of the folder: name (file stem) and its own name and description."""
        out = []
        for path in sorted(self.root.glob("*.toml")):
            if self._kind(path) == "problem":
                data = tomllib.loads(path.read_text(encoding="utf-8"))
                out.append({"file": path.name, "name": str(data.get("name", path.stem)),
                            "description": str(data.get("description", ""))})
        return out

    def machines(self) -> list[dict[str, str]]:
        """HTC-07 and every machine file of the folder."""
        out = [{"file": "HTC-07", "name": default_machine().name}]
        for path in sorted(self.root.glob("*.toml")):
            if self._kind(path) == "machine":
                try:
                    out.append({"file": path.name, "name": load_machine(path, path.name).name})
                except ProblemError:
                    continue
        return out

    def machine(self, name: str) -> Machine:
        if name in BUILT_IN:
            return default_machine()
        return load_machine(self.inside(name, ".toml"), name)

    def read(self, name: str) -> str:
        path = self.inside(name, ".toml")
        if not path.is_file():
            raise FileNotFoundError(name)
        return path.read_text(encoding="utf-8")

    def problem(self, text: str, name: str = "edited.toml") -> Problem:
        """A problem from TOML text as if it were the file name in the folder; its machine and
        demand csv must be built in or inside the folder (Refused otherwise)."""
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError:
            data = {}  # load_problem says what is wrong, naming the line
        machine = data.get("machine")
        if isinstance(machine, str) and machine not in BUILT_IN:
            self.inside(machine, ".toml")
        demand = data.get("demand")
        if isinstance(demand, dict) and isinstance(demand.get("csv"), str):
            self.inside(demand["csv"], ".csv")
        path = self.inside(name, ".toml")
        try:
            problem = load_problem(path, text)
        except ProblemError as exc:  # named as the user knows it, not by the server's path
            raise ProblemError(path.name if exc.file == str(path) else exc.file, exc.key, exc.value, exc.rule) from None
        return replace(problem, source=path.name)

    def save(self, name: str, data: bytes | str, overwrite: bool = False, suffix: str = "") -> Path:
        """Write a file of the folder (atomically); Exists unless overwrite where it is there."""
        path = self.inside(name, suffix)
        if path.exists() and not overwrite:
            raise Exists(f"{path.name} is there already")
        write_atomic(path, data)
        return path
