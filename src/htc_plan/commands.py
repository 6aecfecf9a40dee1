"""The planning verbs of the htc-plan command (plan, verify, compare, report): each loads and
checks its input, plans through `planning.solve`, writes through `output` and prints through the
`say` it is given (cli's, which survives a closed stdout). Loaded only when one of them runs, so
that `htc-plan check` and `--help` do not import the planners."""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from .arguments import methods
from .checks.diagnose import diagnose
from .checks.outcome import EXIT_OK
from .model.demand import Demand
from .model.errors import ProblemError
from .model.machine import Machine, default_machine, find_machine
from .model.plan import Plan, achieved_g, read_plan_csv
from .model.problem import Method, Problem, load_problem, variation
from .model.settings import SETTINGS, optimal_only
from .model.variants import machine_variant, parse_assignment
from .output.console import compare_document, compare_text, plan_text
from .output.files import jsonable, write_atomic, write_outputs
from .output.progress import Progress
from .output.verdict import compare_verdict
from .planners.base import Hooks
from .planning import Result, judged, sensitivity, solve


def _load(args: argparse.Namespace) -> Problem:
    """The problem with the command line's planner options and --machine-limit applied (each
    checked by the settings table, as a file's are)."""
    problem = load_problem(args.file)
    changes = {k: getattr(args, k) for k in SETTINGS if getattr(args, k, None) is not None}
    if not getattr(args, "compare", False):
        optimal_only(changes, str(changes.get("method", problem.settings.method)))
    problem = problem.configured(changes, "command line", {k: SETTINGS[k].flag or k for k in changes}, text=True)
    if args.machine_limit:
        pairs = [parse_assignment(text, "--machine-limit") for text in args.machine_limit]
        problem = replace(problem, machine=machine_variant(problem.machine, [(k, v[0]) for k, v in pairs],
                                                           "--machine-limit"))
    if getattr(args, "sensitivity", None) and problem.settings.method != Method.OPTIMAL:
        raise ProblemError("command line", "--sensitivity", problem.settings.method,
                           "needs the optimal planner (its multipliers)")
    return problem


def _solve(args: argparse.Namespace, problem: Problem, method: str, progress: Progress, say: Callable[[str], None],
           findings: tuple | None = None) -> Result:
    """One planner's result, its progress and (with --verbose) the solver's log shown."""
    verbose = bool(args.verbose and not args.quiet)  # quiet wins: it prints nothing but errors
    progress.stage(f"{problem.name}: {method}")
    hooks = Hooks(on_iteration=progress.iteration if progress.enabled else None,
                  on_log=say if verbose else None, verbose=verbose)
    return solve(problem, method, hooks, findings)


def _info(args: argparse.Namespace, result: Result, costs: list[dict] | None = None) -> dict[str, object]:
    """summary.json: the result's, with machine_variant (each --machine-limit) and the sensitivity."""
    variant = {k: v[0] for k, v in (parse_assignment(t, "--machine-limit") for t in args.machine_limit)}
    return result.summary(machine_variant=variant, **({"sensitivity": costs} if costs is not None else {}))


def _costs(args: argparse.Namespace, result: Result, progress: Progress) -> list[dict] | None:
    """The --sensitivity records of the optimal result (ranked), or None unless asked for."""
    if not getattr(args, "sensitivity", None):
        return None
    found = sensitivity(result, re_solve=args.sensitivity == "resolve", on_stage=progress.stage)
    return [s.as_dict() for s in found]


def _text(result: Result, costs: list[dict] | None = None) -> str:
    return plan_text(result.problem, result.plan, result.verification, result.findings, result.reading,
                     result.verdict, costs)


def cmd_verify(args: argparse.Namespace, say: Callable[[str], None]) -> int:
    """Check a plan file on its own grid: the same report and exit codes as plan."""
    start = time.perf_counter()
    plan = read_plan_csv(Path(args.plan))
    if args.problem:
        problem = load_problem(args.problem)
        plan = replace(plan, g_ref=problem.demand.sample(plan.t), point_m=problem.point_m,
                       g=achieved_g(plan.joints, problem.machine, problem.point_m))
        findings = None
    else:
        machine = find_machine(args.machine, Path.cwd(), "command line", "--machine") if args.machine \
            else default_machine()
        rate = 1.0 / float(np.median(np.diff(plan.t)))
        problem = Problem(Path(args.plan).stem, machine, Demand(plan.t, plan.g_ref), rate, source=args.plan)
        findings = ()
    if args.out is not None:
        check_writable(args.out)
    result = judged(problem, plan, findings, start=start)
    if args.out is not None:
        write_atomic(args.out / "summary.json", json.dumps(jsonable(result.summary()), indent=2, allow_nan=False)
                     + "\n")
    if not args.quiet:
        say(_text(result))
    return result.code


def cmd_plan(args: argparse.Namespace, say: Callable[[str], None]) -> int:
    problem = _load(args)
    if args.plot and args.out is None:
        raise ProblemError("command line", "--plot", "", "needs --out DIR for the figures")
    if args.out is not None:
        check_writable(args.out)
    with Progress(args.quiet or args.verbose) as progress:
        result = _solve(args, problem, problem.settings.method, progress, say)
        costs = _costs(args, result, progress)
        info = _info(args, result, costs)
        if args.plot:
            from .output.plots import plan_pngs

            progress.stage("figures")
            pngs = plan_pngs(result.plan, result.verification, problem.machine)
    if args.out is not None:  # the outputs first: a reader that closes stdout early loses nothing
        suffix = write_plan_outputs(args.out, result.plan, info, result.code == EXIT_OK or args.force, problem.machine)
        if args.plot:
            _write_pngs(args.out, pngs, suffix)
    if not args.quiet:
        say(_text(result, costs))
    return result.code


def _write_pngs(folder: Path, pngs: dict[str, bytes], suffix: str) -> None:
    for name, data in pngs.items():
        write_atomic(folder / f"{name}{suffix}.png", data)


def cmd_report(args: argparse.Namespace, say: Callable[[str], None]) -> int:
    """Plan (or compare) and write the PNGs, plan.csv, summary.json and one report.html."""
    from .output.bundle import report_files

    problem = _load(args)
    check_writable(args.out)
    findings = diagnose(problem)
    chosen = methods() if args.compare else [str(problem.settings.method)]
    main_method = str(Method.OPTIMAL) if args.compare else str(problem.settings.method)
    with Progress(args.quiet or args.verbose) as progress:
        results = {m: _solve(args, problem, m, progress, say, findings) for m in chosen}
        main = results[main_method]
        costs = _costs(args, main, progress)
        info = _info(args, main, costs)
        progress.stage("figures")
        rows = [r.compare_row() for r in results.values()] if args.compare else None
        plans = {m: r.plan for m, r in results.items()} if args.compare else None
        pngs, html = report_files(info, main.plan, main.verification, problem.machine, plans, rows)
    suffix = write_plan_outputs(args.out, main.plan, info, main.code == EXIT_OK or args.force, problem.machine)
    _write_pngs(args.out, pngs, suffix)
    report = args.out / f"report{suffix}.html"
    write_atomic(report, html)
    if not args.quiet:
        if rows:
            say(compare_text(None, rows, (), compare_verdict(main.outcome, problem.machine)))
        else:
            say(_text(main, costs))
        say(f"report: {report}")
    return main.code


def cmd_compare(args: argparse.Namespace, say: Callable[[str], None]) -> int:
    """Every planner on one problem; exit code that of the default method (optimal)."""
    problem = _load(args)
    if args.out is not None:
        check_writable(args.out)
    if args.plot and args.out is None:
        raise ProblemError("command line", "--plot", "", "needs --out DIR for the figure")
    findings = diagnose(problem)
    variants = {f"optimal {text}": variation(problem, text) for text in args.vs}
    with Progress(args.quiet or args.verbose) as progress:
        results = {m: _solve(args, problem, m, progress, say, findings) for m in methods()}
        for label, varied in variants.items():
            results[label] = _solve(args, varied, str(Method.OPTIMAL), progress, say, findings)
    rows = [r.compare_row(label) for label, r in results.items()]
    verdict = compare_verdict(results[str(Method.OPTIMAL)].outcome, problem.machine)
    if args.out is not None:
        for label, r in results.items():
            folder = args.out / label.replace(" ", "_")
            folder.mkdir(exist_ok=True)
            write_plan_outputs(folder, r.plan, _info(args, r), True, problem.machine)
        text = json.dumps(jsonable(compare_document(problem, rows, findings, verdict)), indent=2, allow_nan=False)
        write_atomic(args.out / "compare.json", text + "\n")
        if args.plot:
            from .output.plots import compare_figure, png

            write_atomic(args.out / "compare.png",
                         png(compare_figure({m: r.plan for m, r in results.items()}, problem.machine)))
    if not args.quiet:
        say(compare_text(problem, rows, findings, verdict, bool(args.machine_limit)))
    return results[str(Method.OPTIMAL)].code


def check_writable(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as exc:
        rule = f"the output folder cannot be written ({exc.strerror})"
        raise ProblemError(str(out), "--out", str(out), rule) from None


def write_plan_outputs(out: Path, plan: Plan, info: dict[str, object], replace_good: bool, machine: Machine) -> str:
    suffix = write_outputs(out, plan, info, replace_good, machine)
    if suffix:
        print(f"htc-plan: kept the earlier successful plan in {out}; this one went to "
              f"plan{suffix}.csv and summary{suffix}.json (--force replaces it)", file=sys.stderr)
    return suffix
