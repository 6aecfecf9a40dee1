"""The htc-plan command: the only place that writes files or prints.

Exit codes: 0 the plan keeps every limit; 1 the plan or the demand breaks a limit, or the solver
failed; 2 bad input or usage.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from . import __version__
from .diagnose import diagnose
from .errors import ProblemError
from .plan import Plan
from .problem import Problem, load_problem
from .report import demand_text, findings_text, limit_table, summary, tracking_table
from .verify import verify

EXIT_OK, EXIT_LIMIT, EXIT_INPUT = 0, 1, 2


def planners() -> dict[str, Callable[..., Plan]]:
    """Planner functions by method name."""
    from .analytic import plan_analytic

    return {"analytic": plan_analytic}


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="htc-plan", description="Plan and check human-centrifuge G profiles.")
    p.add_argument("--version", action="version", version=f"htc-plan {__version__}")
    sub = p.add_subparsers(dest="verb", required=True)
    c = sub.add_parser("check", help="validate a problem and list what in its demand is infeasible")
    c.add_argument("file", help="problem .toml or demand .csv")
    pl = sub.add_parser("plan", help="plan a problem and verify every machine limit")
    pl.add_argument("file", help="problem .toml or demand .csv")
    pl.add_argument("--method", choices=sorted(planners()), help="planner (default: the problem's)")
    pl.add_argument("--out", type=Path, help="folder for plan.csv and summary.json")
    pl.add_argument("--force", action="store_true", help="replace earlier outputs even by a failed plan")
    pl.add_argument("--verbose", action="store_true", help="show the solver's iterations")
    pl.add_argument("--quiet", action="store_true", help="print nothing but errors")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.verb == "check":
            return cmd_check(args)
        return cmd_plan(args)
    except ProblemError as exc:
        print(f"htc-plan: {exc.line()}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("htc-plan: interrupted; no output was written", file=sys.stderr)
        return 130


def cmd_check(args: argparse.Namespace) -> int:
    problem = load_problem(args.file)
    findings = diagnose(problem)
    print(demand_text(problem))
    print(findings_text(findings))
    return EXIT_LIMIT if findings else EXIT_OK


def cmd_plan(args: argparse.Namespace) -> int:
    start = time.perf_counter()
    problem = load_problem(args.file)
    if args.method:
        problem = problem.with_settings(method=args.method)
    if args.out is not None:
        _check_writable(args.out)
    findings = diagnose(problem)
    plan = planners()[problem.settings.method](problem)
    verification = verify(plan, problem.machine)
    solver_ok = plan.solver is None or plan.solver.success
    code = EXIT_OK if (verification.ok and solver_ok and not findings) else EXIT_LIMIT
    info = summary(problem, plan, verification, findings, code, time.perf_counter() - start)
    if not args.quiet:
        _print_plan(problem, plan, verification, findings)
    if args.out is not None:
        _write_outputs(args.out, plan, info, replace_good=(code == EXIT_OK or args.force))
    return code


def _print_plan(problem: Problem, plan: Plan, v, findings) -> None:  # noqa: ANN001
    print(f"{problem.name}: method {plan.method}, {len(plan.t)} samples at {problem.rate_hz:g} Hz")
    if plan.solver is not None:
        s = plan.solver
        print(f"solver: {s.status} ({s.message}); {s.iterations} iterations, "
              f"setup {s.setup_s:.3f} s, solve {s.solve_s:.3f} s")
    if findings:
        print(findings_text(findings))
    print(limit_table(v))
    print(tracking_table(v))
    bad = ", ".join(c.name for c in v.violated) or "none"
    binding = ", ".join(c.name for c in v.binding) or "none"
    print(f"violated: {bad}\nbinding: {binding}")


def _check_writable(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as exc:
        rule = f"the output folder cannot be written ({exc.strerror})"
        raise ProblemError(str(out), "--out", str(out), rule) from None


def _jsonable(x: object) -> object:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    return x


def write_atomic(path: Path, text: str) -> None:
    """Write text to a temporary file beside path, then rename it over path."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _write_outputs(out: Path, plan: Plan, info: dict[str, object], replace_good: bool) -> None:
    """plan.csv and summary.json; a failed plan does not replace a successful earlier one."""
    csv_path, json_path = out / "plan.csv", out / "summary.json"
    if not replace_good and json_path.exists():
        try:
            earlier = json.loads(json_path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            earlier = {}
        if earlier.get("exit_code") == EXIT_OK:
            csv_path, json_path = out / "plan.failed.csv", out / "summary.failed.json"
            print(f"htc-plan: kept the earlier successful plan in {out}; this one went to "
                  f"{csv_path.name} and {json_path.name} (--force replaces it)", file=sys.stderr)
    text = json.dumps(_jsonable(info), indent=2, allow_nan=False)
    write_atomic(csv_path, plan.to_csv_text())
    write_atomic(json_path, text + "\n")


if __name__ == "__main__":
    sys.exit(main())
