"""Plan every shipped problem and benchmark profile with every method and keep the outputs, or
compare two such folders: plan.csv byte for byte, summary.json apart from its run times.

    python benchmarks/same_plans.py write OUT      # plan everything into OUT/<problem>/<method>/
    python benchmarks/same_plans.py compare A B    # what differs between two such folders

Run `write` on the tree before a change and on the tree after, then `compare`.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
METHODS = ("analytic", "limited", "optimal")
TIMES = {"run_time_s", "setup_s", "solve_s", "planning_s"}  # keys whose values are times of this run


def problems() -> list[Path]:
    return sorted((ROOT / "problems").glob("*.toml")) + sorted((ROOT / "benchmarks" / "profiles").glob("*.toml"))


def write(out: Path) -> None:
    for path in problems():
        for method in METHODS:
            folder = out / path.stem / method
            cmd = ["htc-plan", "plan", str(path), "--method", method, "--out", str(folder), "--quiet", "--force"]
            code = subprocess.run(cmd, check=False).returncode
            (folder / "exit_code").write_text(f"{code}\n")
            print(f"{path.stem:32s} {method:9s} exit {code}", flush=True)


def _without_times(x: object) -> object:
    """x without the run's times, and its problem's path as the file's name (trees differ in place)."""
    if isinstance(x, dict):
        return {k: (Path(v).name if k == "problem" else _without_times(v)) for k, v in x.items() if k not in TIMES}
    if isinstance(x, list):
        return [_without_times(v) for v in x]
    return x


def compare(a: Path, b: Path) -> int:
    differ = 0
    rows = sorted(p.parent.relative_to(a) for p in a.glob("*/*/exit_code"))
    for rel in rows:
        notes = []
        for name in ("plan.csv", "exit_code"):
            if (a / rel / name).read_bytes() != (b / rel / name).read_bytes():
                notes.append(f"{name} differs")
        sa, sb = (json.loads((x / rel / "summary.json").read_text()) for x in (a, b))
        if _without_times(sa) != _without_times(sb):
            ta, tb = _without_times(sa), _without_times(sb)
            keys = sorted(k for k in set(ta) | set(tb) if ta.get(k) != tb.get(k))
            notes.append("summary.json differs in " + ", ".join(keys))
        differ += bool(notes)
        print(f"{str(rel):42s} {'; '.join(notes) or 'same'}")
    print(f"{len(rows)} plans, {differ} differ")
    return 1 if differ else 0


if __name__ == "__main__":
    verb, *rest = sys.argv[1:]
    if verb == "write":
        write(Path(rest[0]))
    else:
        sys.exit(compare(Path(rest[0]), Path(rest[1])))
