"""htc_plan: motion planning for human training centrifuges.

The Python API, the one the `htc-plan` command uses::

    import htc_plan
    problem = htc_plan.load_problem("problems/paper-verification.toml")
    result = htc_plan.solve(problem)                 # one call: plan, verification, findings, verdict
    result.plan, result.verification, result.code    # (a frozen htc_plan.Result)
    htc_plan.write_outputs("out", problem, result)   # plan.csv and summary.json

    problem = htc_plan.configured(problem, {"cone_deg": 10})   # settings checked as a file's are
    plan = htc_plan.plan(problem, "limited")         # the plan alone
    outcome = htc_plan.judge(plan, problem)          # verification, success, exit code

Many plans at once, on dask (a list of row dicts, or a pandas DataFrame with as_frame=True)::

    rows = htc_plan.batch(["problems"], "out/library", vary=[("pitch.acceleration", (6, 8, 10))])
    frame = htc_plan.envelope(htc_plan.EnvelopeSpec(axes=("gz", "gx")), "out/envelope", as_frame=True)

Imports are deferred, so `import htc_plan` stays cheap.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from .version import __version__  # noqa: F401 - the package's version (written in version.py)

if TYPE_CHECKING:
    from .checks.outcome import Outcome
    from .checks.verify import Verification
    from .model.machine import Machine
    from .model.plan import Plan
    from .model.problem import Problem
    from .planners.base import Hooks
    from .planning import Result


def __getattr__(name: str) -> object:
    """htc_plan.EnvelopeSpec (the studies' envelope grid), htc_plan.Result (what solve returns)
    and htc_plan.ProblemError (what a bad problem or setting raises), imported on first use."""
    if name == "EnvelopeSpec":
        from .study.envelope import EnvelopeSpec

        return EnvelopeSpec
    if name == "Result":
        from .planning import Result

        return Result
    if name == "ProblemError":
        from .model.problem import ProblemError

        return ProblemError
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def load_problem(path: str | Path) -> Problem:
    """A problem from a problem .toml or a demand .csv; raises ProblemError naming the bad value."""
    from .model.problem import load_problem as load

    return load(path)


def solve(problem: Problem, method: str | None = None, hooks: Hooks | None = None) -> Result:
    """Plan with a method ("analytic", "limited", "optimal"; default: the problem's own) and judge
    the plan once: a frozen Result with the plan, its verification, the demand's findings, the
    solver's report, the outcome (success, exit code, verdict) and summary()."""
    from .planning import solve as run

    return run(problem, method, hooks)


def configured(problem: Problem, changes: dict[str, object]) -> Problem:
    """The problem with planner settings changed ({"cone_deg": 10}), each checked by the settings
    table as a problem file's are; ProblemError names the key, the value and the rule."""
    return problem.configured(changes)


def plan(problem: Problem, method: str | None = None, hooks: Hooks | None = None) -> Plan:
    """The plan alone (solve's): a planner's fault is a plan at rest whose report says why."""
    return solve(problem, method, hooks).plan


def verify(plan: Plan, machine: Machine) -> Verification:
    """Every named limit of the machine checked on the plan's own grid, and the tracking errors."""
    from .checks.verify import verify as check

    return check(plan, machine)


def judge(plan: Plan, problem: Problem) -> Outcome:
    """The plan's verification, success and exit code (0: every limit kept and the demand feasible)."""
    from .planning import judged

    return judged(problem, plan).outcome


def write_outputs(folder: str | Path, problem: Problem, result: Outcome | Result, run_time_s: float | None = None,
                  replace_good: bool = True) -> str:
    """plan.csv and summary.json in folder, written atomically; with replace_good False a failed
    plan does not replace an earlier successful one (it goes to plan.failed.csv). result: solve's
    Result (its own run time) or judge's Outcome (run_time_s, default 0). Returns the suffix used
    ("" or ".failed")."""
    from .output.files import write_outputs as write
    from .output.report import summary

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    if hasattr(result, "summary"):
        info = result.summary() if run_time_s is None else {**result.summary(), "run_time_s": run_time_s}
    else:
        info = summary(problem, result, run_time_s or 0.0)
    return write(out, result.plan, info, replace_good or result.success, problem.machine)


def batch(items: list[str | Path], out: str | Path, method: str | None = None,
          vary: tuple[tuple[str, tuple[float, ...]], ...] = (), as_frame: bool = False,
          **engine: object) -> object:
    """Plan every problem file named (paths, globs, folders), on every machine variant of `vary`,
    as dask tasks (engine: workers=N, scheduler="tcp://...", time_limit_s=S); outputs under
    out/<name>/ and out/batch.csv. Returns the rows (dicts, or a DataFrame); raises ProblemError
    naming the first bad input file."""
    from .model.errors import ProblemError
    from .study.run import batch as run

    rows, bad = run(items, out, method, tuple(vary), **engine)  # type: ignore[arg-type]
    if bad:
        raise ProblemError("batch", "", "", "; ".join(bad))
    return _frame(rows) if as_frame else rows


def envelope(spec: object, out: str | Path, machine: Machine | None = None, method: str | None = None,
             vary: tuple[tuple[str, tuple[float, ...]], ...] = (), as_frame: bool = False,
             **engine: object) -> object:
    """A machine's flight envelope over an EnvelopeSpec's grid (levels x onset rates per axis), as
    dask tasks; outputs under out/. Returns the rows (dicts, or a DataFrame)."""
    from .study.run import envelope as run

    rows = run(spec, out, machine, method, tuple(vary), **engine)  # type: ignore[arg-type]
    return _frame(rows) if as_frame else rows


def _frame(rows: list[dict[str, object]]) -> object:
    try:
        import pandas
    except ImportError:
        raise ImportError("as_frame=True needs pandas (pip install pandas); the rows are plain dicts") from None
    return pandas.DataFrame(rows)
