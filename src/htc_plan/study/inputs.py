"""A study's inputs: problem files from paths, globs and folders; machine variants (what-ifs)."""

from __future__ import annotations

import glob
import itertools
from dataclasses import replace
from pathlib import Path

from ..model.errors import ProblemError
from ..model.problem import Problem, load_problem
from ..model.variants import machine_variant
from .tasks import Job

SUFFIXES = (".toml", ".csv")

Vary = tuple[tuple[str, tuple[float, ...]], ...]  # (key, values) per varied machine key


def expand(items: list[str]) -> tuple[list[Path], list[str]]:
    """The files that paths, globs (`problems/*.toml`, `**`) and folders (their .toml and .csv
    files, not recursing) name, each once, in order; and a message for each that names nothing."""
    files: list[Path] = []
    missing: list[str] = []
    for item in items:
        path = Path(item)
        if path.is_dir():
            found = sorted(p for p in path.iterdir() if p.suffix.lower() in SUFFIXES and p.is_file())
        elif any(c in item for c in "*?["):
            found = sorted(Path(p) for p in glob.glob(item, recursive=True)
                           if Path(p).suffix.lower() in SUFFIXES and Path(p).is_file())
        else:
            found = [path] if path.is_file() else []
        if not found:
            what = "folder holds no .toml or .csv file" if path.is_dir() else "names no file"
            missing.append(f"{item}: {what}")
        files += [f for f in found if f not in files]
    return files, missing


def load_all(files: list[Path]) -> tuple[list[tuple[str, Problem]], list[str]]:
    """(name, problem) for every file that loads, with names unique; one line per bad file."""
    loaded: list[tuple[str, Problem]] = []
    bad: list[str] = []
    names: set[str] = set()
    for path in files:
        try:
            problem = load_problem(path)
        except ProblemError as exc:
            bad.append(exc.line())
            continue
        name = path.stem
        for k in itertools.count(2):
            if name not in names:
                break
            name = f"{path.stem}-{k}"
        names.add(name)
        loaded.append((name, problem))
    return loaded, bad


def combinations(vary: Vary) -> list[tuple[tuple[str, float], ...]]:
    """Every machine variant of a cartesian what-if ([()] when nothing is varied)."""
    keys = [k for k, _ in vary]
    return [tuple(zip(keys, values, strict=True)) for values in itertools.product(*(v for _, v in vary))]


def variant_label(assignments: tuple[tuple[str, float], ...]) -> str:
    """`key=value,...`, each value as short as it reads back exactly (8, 8.5, 8.0000001)."""
    return ",".join(f"{k}={v:g}" if float(f"{v:g}") == v else f"{k}={v!r}" for k, v in assignments)


def tasks_for(named: list[tuple[str, Problem]], vary: Vary = (), method: str | None = None,
              labels: dict[str, tuple[tuple[str, object], ...]] | None = None) -> list[Job]:
    """A task per problem and machine variant; the variant's values are columns of the rows, and
    its folder is `<name>@<key>=<value>,...`. ProblemError names a variant no machine can take."""
    tasks = []
    for assignments in combinations(vary):
        for name, problem in named:
            machine = machine_variant(problem.machine, list(assignments), "--vary")
            label = variant_label(assignments)
            extra = (labels or {}).get(name, ())
            tasks.append(Job(f"{name}@{label}" if label else name, replace(problem, machine=machine), method,
                              (*extra, *((k, v) for k, v in assignments))))
    return tasks
