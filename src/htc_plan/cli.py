"""The htc-plan command: the only place that prints; it parses, plans through `planning.solve`,
writes through `output` and prints what `output.console` composes.

Exit codes: 0 the plan keeps every limit; 1 the plan or the demand breaks a limit, or the solver
failed; 2 bad input or usage.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from .arguments import methods, parser
from .checks.diagnose import diagnose
from .checks.outcome import EXIT_INPUT, EXIT_LIMIT, EXIT_OK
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
from .output.report import demand_text, findings_text
from .output.text import wrapped
from .output.verdict import compare_verdict, demand_verdict
from .planners.base import Hooks
from .planning import Result, judged, sensitivity, solve
from .study import cli as study_cli


def _print(text: str = "") -> None:
    """Print a line to stdout; once stdout is closed (a pipe to `head`), print nothing more and
    finish as usual (outputs are written before anything is printed)."""
    try:
        print(text, flush=True)
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # later prints and the interpreter's own flush go nowhere
        os.close(devnull)


def _terminate(signum, frame) -> None:  # noqa: ANN001
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        signal.signal(signal.SIGTERM, _terminate)  # a kill ends like Ctrl-C: nothing half-written
    except ValueError:
        pass
    try:
        own = {"check": cmd_check, "compare": cmd_compare, "report": cmd_report, "verify": cmd_verify}
        if args.verb in own:
            return own[args.verb](args)
        if args.verb == "serve":
            from .serve.server import serve

            return serve(args.folder, args.host, args.port, args.open, _print)
        if args.verb == "follow":
            from .follow.cli import cmd_follow

            return cmd_follow(args, _print, _check_writable, _write_outputs)
        if args.verb == "batch":
            return study_cli.cmd_batch(args, _print)
        if args.verb == "envelope":
            return study_cli.cmd_envelope(args, _print)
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
    _print(demand_text(problem))
    _print(findings_text(findings))
    _print(wrapped(demand_verdict(findings, problem.machine)))
    return EXIT_LIMIT if findings else EXIT_OK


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


def _solve(args: argparse.Namespace, problem: Problem, method: str, progress: Progress,
           findings: tuple | None = None) -> Result:  # noqa: ANN001
    """One planner's result, its progress and (with --verbose) the solver's log shown."""
    verbose = bool(args.verbose and not args.quiet)  # quiet wins: it prints nothing but errors
    progress.stage(f"{problem.name}: {method}")
    hooks = Hooks(on_iteration=progress.iteration if progress.enabled else None,
                  on_log=_print if verbose else None, verbose=verbose)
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


def cmd_verify(args: argparse.Namespace) -> int:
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
        _check_writable(args.out)
    result = judged(problem, plan, findings, start=start)
    if args.out is not None:
        write_atomic(args.out / "summary.json", json.dumps(jsonable(result.summary()), indent=2, allow_nan=False)
                     + "\n")
    if not args.quiet:
        _print(_text(result))
    return result.code


def cmd_plan(args: argparse.Namespace) -> int:
    problem = _load(args)
    if args.plot and args.out is None:
        raise ProblemError("command line", "--plot", "", "needs --out DIR for the figures")
    if args.out is not None:
        _check_writable(args.out)
    with Progress(args.quiet or args.verbose) as progress:
        result = _solve(args, problem, problem.settings.method, progress)
        costs = _costs(args, result, progress)
        info = _info(args, result, costs)
        if args.plot:
            from .output.plots import plan_pngs

            progress.stage("figures")
            pngs = plan_pngs(result.plan, result.verification, problem.machine)
    if args.out is not None:  # the outputs first: a reader that closes stdout early loses nothing
        suffix = _write_outputs(args.out, result.plan, info, result.code == EXIT_OK or args.force, problem.machine)
        if args.plot:
            _write_pngs(args.out, pngs, suffix)
    if not args.quiet:
        _print(_text(result, costs))
    return result.code


def _write_pngs(folder: Path, pngs: dict[str, bytes], suffix: str) -> None:
    for name, data in pngs.items():
        write_atomic(folder / f"{name}{suffix}.png", data)


def cmd_report(args: argparse.Namespace) -> int:
    """Plan (or compare) and write the PNGs, plan.csv, summary.json and one report.html."""
    from .output.bundle import report_files

    problem = _load(args)
    _check_writable(args.out)
    findings = diagnose(problem)
    chosen = methods() if args.compare else [str(problem.settings.method)]
    main_method = str(Method.OPTIMAL) if args.compare else str(problem.settings.method)
    with Progress(args.quiet or args.verbose) as progress:
        results = {m: _solve(args, problem, m, progress, findings) for m in chosen}
        main = results[main_method]
        costs = _costs(args, main, progress)
        info = _info(args, main, costs)
        progress.stage("figures")
        rows = [r.compare_row() for r in results.values()] if args.compare else None
        plans = {m: r.plan for m, r in results.items()} if args.compare else None
        pngs, html = report_files(info, main.plan, main.verification, problem.machine, plans, rows)
    suffix = _write_outputs(args.out, main.plan, info, main.code == EXIT_OK or args.force, problem.machine)
    _write_pngs(args.out, pngs, suffix)
    report = args.out / f"report{suffix}.html"
    write_atomic(report, html)
    if not args.quiet:
        if rows:
            _print(compare_text(None, rows, (), compare_verdict(main.outcome, problem.machine)))
        else:
            _print(_text(main, costs))
        _print(f"report: {report}")
    return main.code


def cmd_compare(args: argparse.Namespace) -> int:
    """Every planner on one problem; exit code that of the default method (optimal)."""
    problem = _load(args)
    if args.out is not None:
        _check_writable(args.out)
    if args.plot and args.out is None:
        raise ProblemError("command line", "--plot", "", "needs --out DIR for the figure")
    findings = diagnose(problem)
    variants = {f"optimal {text}": variation(problem, text) for text in args.vs}
    with Progress(args.quiet or args.verbose) as progress:
        results = {m: _solve(args, problem, m, progress, findings) for m in methods()}
        for label, varied in variants.items():
            results[label] = _solve(args, varied, str(Method.OPTIMAL), progress, findings)
    rows = [r.compare_row(label) for label, r in results.items()]
    verdict = compare_verdict(results[str(Method.OPTIMAL)].outcome, problem.machine)
    if args.out is not None:
        for label, r in results.items():
            folder = args.out / label.replace(" ", "_")
            folder.mkdir(exist_ok=True)
            _write_outputs(folder, r.plan, _info(args, r), True, problem.machine)
        text = json.dumps(jsonable(compare_document(problem, rows, findings, verdict)), indent=2, allow_nan=False)
        write_atomic(args.out / "compare.json", text + "\n")
        if args.plot:
            from .output.plots import compare_figure, png

            write_atomic(args.out / "compare.png",
                         png(compare_figure({m: r.plan for m, r in results.items()}, problem.machine)))
    if not args.quiet:
        _print(compare_text(problem, rows, findings, verdict, bool(args.machine_limit)))
    return results[str(Method.OPTIMAL)].code


def _check_writable(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as exc:
        rule = f"the output folder cannot be written ({exc.strerror})"
        raise ProblemError(str(out), "--out", str(out), rule) from None


def _write_outputs(out: Path, plan: Plan, info: dict[str, object], replace_good: bool, machine: Machine) -> str:
    suffix = write_outputs(out, plan, info, replace_good, machine)
    if suffix:
        print(f"htc-plan: kept the earlier successful plan in {out}; this one went to "
              f"plan{suffix}.csv and summary{suffix}.json (--force replaces it)", file=sys.stderr)
    return suffix


def run() -> None:
    """The htc-plan command: exits with main's code. It exits normally (atexit handlers run, the
    streams are flushed); gc.freeze() only spares the interpreter's last collection the objects
    still alive then, which the system frees with the process (~15 ms of every command)."""
    import gc

    from .heap import keep_heap

    keep_heap()
    code = main(sys.argv[1:])
    gc.freeze()
    sys.exit(code)


if __name__ == "__main__":
    run()
