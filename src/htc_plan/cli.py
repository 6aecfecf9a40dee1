"""The htc-plan command: the only place that prints; it plans and writes through the package's API.

Exit codes: 0 the plan keeps every limit; 1 the plan or the demand breaks a limit, or the solver
failed; 2 bad input or usage.
"""

from __future__ import annotations

import argparse
import io
import json
import math
import os
import signal
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

import htc_plan as api

from .checks.diagnose import diagnose
from .checks.outcome import EXIT_INPUT, EXIT_LIMIT, EXIT_OK, Outcome, outcome
from .checks.verify import Verification
from .model.demand import Demand
from .model.errors import ProblemError
from .model.machine import Machine, default_machine, find_machine
from .model.plan import Plan, achieved_g, read_plan_csv
from .model.problem import SOLVERS, WARM_STARTS, Method, Problem
from .model.variants import machine_variant, parse_assignment
from .output.costs import sensitivity_text
from .output.files import jsonable, write_atomic, write_outputs
from .output.progress import Progress
from .output.report import (
    Reading,
    compare_row,
    compare_table,
    demand_text,
    departures_text,
    findings_text,
    limit_table,
    reading,
    solver_text,
    summary,
    tracking_table,
    vestibular_text,
    wrapped,
)
from .output.verdict import compare_verdict, demand_verdict, plan_verdict
from .planners.base import Hooks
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


def _methods() -> list[str]:
    return [str(m) for m in Method]


def _add_planner_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--solver", choices=[str(x) for x in SOLVERS], help="NLP solver for the optimal planner")
    p.add_argument("--warm-start", choices=[str(x) for x in WARM_STARTS], help="first guess of the optimal planner")
    p.add_argument("--control-dt", type=float, metavar="S", help="control grid of the optimal planner (s)")
    p.add_argument("--max-iter", type=int, metavar="N", help="iteration limit of the optimal planner")
    p.add_argument("--time-limit", type=float, metavar="S", help="wall-time limit of the optimal planner (s)")
    p.add_argument("--verbose", action="store_true", help="show the solver's iterations")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.add_argument("--machine-limit", action="append", default=[], metavar="KEY=VALUE",
                   help="plan for the machine with this limit changed (repeatable), e.g. pitch.acceleration=10")


def _add_sensitivity_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--sensitivity", nargs="?", const="resolve", choices=("predict", "resolve"),
                   help="what each binding limit costs, 10 %% more of it: predicted from the optimal plan's "
                        "multipliers, and re-solved (the default; 'predict': no re-solves)")


class _Version(argparse.Action):
    """--version, the package's metadata read only when asked for."""

    def __init__(self, option_strings: list[str], dest: str, **kwargs: object) -> None:
        super().__init__(option_strings, dest, nargs=0, help="show the version and exit")

    def __call__(self, parser: argparse.ArgumentParser, *args: object) -> None:
        parser.exit(message=f"htc-plan {api.__version__}\n")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="htc-plan", description="Plan and check human-centrifuge G profiles.")
    p.add_argument("--version", action=_Version)
    sub = p.add_subparsers(dest="verb", required=True)
    c = sub.add_parser("check", help="validate a problem and list what in its demand is infeasible")
    c.add_argument("file", help="problem .toml or demand .csv")
    pl = sub.add_parser("plan", help="plan a problem and verify every machine limit")
    pl.add_argument("file", help="problem .toml or demand .csv")
    pl.add_argument("--method", choices=_methods(),
                    help="planner (default: the problem's, else optimal)")
    pl.add_argument("--out", type=Path, help="folder for plan.csv and summary.json")
    pl.add_argument("--force", action="store_true", help="replace earlier outputs even by a failed plan")
    pl.add_argument("--plot", action="store_true", help="also write the figures (PNG) to --out")
    _add_planner_options(pl)
    _add_sensitivity_option(pl)
    cp = sub.add_parser("compare", help="run every planner on a problem and tabulate them side by side")
    cp.add_argument("file", help="problem .toml or demand .csv")
    cp.add_argument("--out", type=Path, help="folder for each plan and compare.json")
    cp.add_argument("--plot", action="store_true", help="also write compare.png (every plan's G and joints) to --out")
    cp.add_argument("--vs", action="append", default=[], metavar="KEY=VALUE",
                    help="also the optimal plan with this planner setting changed (repeatable), "
                         "e.g. coupled_weight=0.1")
    _add_planner_options(cp)
    vp = sub.add_parser("verify", help="check a plan file against every limit of a machine (and a demand)")
    vp.add_argument("plan", help="plan .csv: htc-plan's, or another program's with the same public columns")
    which = vp.add_mutually_exclusive_group()
    which.add_argument("--problem", help="problem .toml or demand .csv: its machine, and its demand to track")
    which.add_argument("--machine", help="machine: 'HTC-07' (default) or a machine .toml")
    vp.add_argument("--out", type=Path, help="folder for summary.json")
    vp.add_argument("--quiet", action="store_true", help="print nothing but errors")
    rp = sub.add_parser("report", help="plan and write figures and a self-contained report.html")
    rp.add_argument("file", help="problem .toml or demand .csv")
    rp.add_argument("--out", type=Path, required=True, help="folder for report.html, the PNGs and the plan")
    rp.add_argument("--method", choices=_methods(), help="planner (default: the problem's)")
    rp.add_argument("--compare", action="store_true", help="run every planner and compare them")
    rp.add_argument("--force", action="store_true", help="replace earlier outputs even by a failed plan")
    _add_planner_options(rp)
    study_cli.add_parsers(sub, _methods())
    _add_sensitivity_option(rp)
    return p


def _terminate(signum, frame) -> None:  # noqa: ANN001
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        signal.signal(signal.SIGTERM, _terminate)  # a kill ends like Ctrl-C: nothing half-written
    except ValueError:
        pass
    try:
        if args.verb == "check":
            return cmd_check(args)
        if args.verb == "compare":
            return cmd_compare(args)
        if args.verb == "report":
            return cmd_report(args)
        if args.verb == "verify":
            return cmd_verify(args)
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
    problem = api.load_problem(args.file)
    findings = diagnose(problem)
    _print(demand_text(problem))
    _print(findings_text(findings))
    _print(wrapped(demand_verdict(findings, problem.machine)))
    return EXIT_LIMIT if findings else EXIT_OK


def _verbose(args: argparse.Namespace) -> bool:
    """--verbose, unless --quiet: quiet wins (it prints nothing but errors)."""
    return bool(args.verbose and not args.quiet)


def _load(args: argparse.Namespace) -> Problem:
    """The problem with the command line's planner options applied (validated like the file's)."""
    problem = api.load_problem(args.file)
    changes: dict[str, object] = {}
    if getattr(args, "method", None):
        changes["method"] = args.method
    if args.solver:
        changes["solver"] = args.solver
    if args.warm_start:
        changes["warm_start"] = args.warm_start
    if args.control_dt is not None:
        if not (math.isfinite(args.control_dt) and problem.dt <= args.control_dt <= 10.0):
            raise ProblemError("command line", "--control-dt", args.control_dt,
                               f"must be from the output step {problem.dt:g} s to 10 s")
        changes["control_dt_s"] = args.control_dt
    if args.time_limit is not None:
        if not (math.isfinite(args.time_limit) and args.time_limit > 0):
            raise ProblemError("command line", "--time-limit", args.time_limit,
                               "must be a positive number of seconds")
        changes["time_limit_s"] = args.time_limit
    if args.max_iter is not None:
        if args.max_iter < 1:
            raise ProblemError("command line", "--max-iter", args.max_iter, "must be at least 1")
        changes["max_iter"] = args.max_iter
    _optimal_only(args, str(changes.get("method", problem.settings.method)))
    problem = problem.with_settings(**changes) if changes else problem
    if args.machine_limit:
        pairs = [parse_assignment(text, "--machine-limit") for text in args.machine_limit]
        machine = machine_variant(problem.machine, [(k, v[0]) for k, v in pairs], "--machine-limit")
        problem = replace(problem, machine=machine)
    if getattr(args, "sensitivity", None) and problem.settings.method != Method.OPTIMAL:
        raise ProblemError("command line", "--sensitivity", problem.settings.method,
                           "needs the optimal planner (its multipliers)")
    return problem


def _machine_variant(args: argparse.Namespace) -> dict[str, float]:
    """summary.json's machine_variant: each --machine-limit KEY=VALUE (validated by _load)."""
    return {k: v[0] for k, v in (parse_assignment(t, "--machine-limit") for t in args.machine_limit)}


def _sensitivity(args: argparse.Namespace, solved: list, progress: Progress) -> list[dict] | None:  # noqa: ANN001
    """The --sensitivity records of the optimal plan (ranked), or None unless asked for."""
    if not getattr(args, "sensitivity", None) or not solved:
        return None
    from .optimal.sensitivity import sensitivities

    found = sensitivities(solved[-1], re_solve=args.sensitivity == "resolve", on_stage=progress.stage)
    return [s.as_dict() for s in found]


OPTIMAL_ONLY = (("solver", "--solver"), ("warm_start", "--warm-start"), ("control_dt", "--control-dt"),
                ("max_iter", "--max-iter"), ("time_limit", "--time-limit"))  # options of the optimal planner


def _optimal_only(args: argparse.Namespace, method: str) -> None:
    """A usage error where an option of the optimal planner is given for another planner only."""
    if method == "optimal" or getattr(args, "compare", False):
        return
    for attr, flag in OPTIMAL_ONLY:
        if getattr(args, attr, None) is not None:
            raise ProblemError("command line", flag, getattr(args, attr),
                               f"is an option of the optimal planner; the method here is {method}")


@dataclass(frozen=True)
class Run:
    """One planner's run: its outcome and the summary.json contents."""

    outcome: Outcome
    info: dict[str, object]
    reading: Reading

    @property
    def plan(self) -> Plan:
        return self.outcome.plan

    @property
    def verification(self) -> Verification:
        return self.outcome.verification

    @property
    def code(self) -> int:
        return self.outcome.code


def run_planner(problem: Problem, method: str, findings: tuple, verbose: bool,  # noqa: ANN001
                progress: Progress | None = None, on_result=None) -> Run:  # noqa: ANN001
    start = time.perf_counter()
    if progress is not None:
        progress.stage(f"{problem.name}: {method}")
    solved: list = []

    def result_of(s: object) -> None:
        solved.append(s)
        if on_result is not None:
            on_result(s)

    hooks = Hooks(on_iteration=progress.iteration if progress is not None and progress.enabled else None,
                  on_log=_print if verbose else None, verbose=verbose, on_result=result_of)
    try:
        plan = api.plan(problem, method, hooks)
    except ProblemError:
        raise
    except Exception as exc:  # noqa: BLE001 - a planner's fault is a result with its reason, never a traceback
        from .planners.base import failed_plan

        plan = failed_plan(problem, method, exc)
    if solved and getattr(solved[-1], "plan", None) is plan:  # the optimal planner verified this plan to choose it
        result = Outcome(plan, solved[-1].verification, tuple(findings))
    else:
        result = outcome(plan, problem.machine, findings)
    read = reading(problem, result)
    return Run(result, summary(problem, result, time.perf_counter() - start, read), read)


def cmd_verify(args: argparse.Namespace) -> int:
    """Check a plan file on its own grid: the same report and exit codes as plan."""
    start = time.perf_counter()
    plan = read_plan_csv(Path(args.plan))
    if args.problem:
        problem = api.load_problem(args.problem)
        plan = replace(plan, g_ref=problem.demand.sample(plan.t), point_m=problem.point_m,
                       g=achieved_g(plan.joints, problem.machine, problem.point_m))
        findings = diagnose(problem)
    else:
        machine = find_machine(args.machine, Path.cwd(), "command line", "--machine") if args.machine \
            else default_machine()
        rate = 1.0 / float(np.median(np.diff(plan.t)))
        problem = Problem(Path(args.plan).stem, machine, Demand(plan.t, plan.g_ref), rate, source=args.plan)
        findings = ()
    if args.out is not None:
        _check_writable(args.out)
    result = outcome(plan, problem.machine, findings)
    if args.out is not None:
        info = summary(problem, result, time.perf_counter() - start)
        write_atomic(args.out / "summary.json", json.dumps(jsonable(info), indent=2, allow_nan=False) + "\n")
    if not args.quiet:
        _print_plan(problem, plan, result.verification, findings)
    return result.code


def cmd_plan(args: argparse.Namespace) -> int:
    problem = _load(args)
    if args.plot and args.out is None:
        raise ProblemError("command line", "--plot", "", "needs --out DIR for the figures")
    if args.out is not None:
        _check_writable(args.out)
    findings = diagnose(problem)
    solved: list = []
    with Progress(args.quiet or args.verbose) as progress:
        out = run_planner(problem, problem.settings.method, findings, _verbose(args), progress, solved.append)
        costs = _sensitivity(args, solved, progress)
        out.info["machine_variant"] = _machine_variant(args)
        if costs is not None:
            out.info["sensitivity"] = costs
        if args.plot:
            progress.stage("figures")
            pngs = figure_pngs(out, problem)
    if args.out is not None:  # the outputs first: a reader that closes stdout early loses nothing
        suffix = _write_outputs(args.out, out.plan, out.info, (out.code == EXIT_OK or args.force), problem.machine)
        if args.plot:
            _write_pngs(args.out, pngs, suffix)
    if not args.quiet:
        _print_plan(problem, out.plan, out.verification, findings, costs, out.reading)
    return out.code


def figure_pngs(out: Run, problem: Problem) -> dict[str, bytes]:
    """The plan's figures as PNG bytes, by file stem."""
    from .output.plots import plan_figures

    return {name: _png(fig) for name, fig in plan_figures(out.plan, out.verification, problem.machine).items()}


def _png(fig) -> bytes:  # noqa: ANN001
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    return buf.getvalue()


def _write_pngs(folder: Path, pngs: dict[str, bytes], suffix: str) -> None:
    for name, data in pngs.items():
        write_atomic(folder / f"{name}{suffix}.png", data)


def cmd_report(args: argparse.Namespace) -> int:
    """Plan (or compare) and write the PNGs, plan.csv, summary.json and one report.html."""
    from .output.htmlpage import page
    from .output.interactive import compare_figure as interactive_compare
    from .output.interactive import divs
    from .output.interactive import plan_figures as interactive_figures
    from .output.plots import compare_figure

    problem = _load(args)
    _check_writable(args.out)
    findings = diagnose(problem)
    methods = _methods() if args.compare else [problem.settings.method]
    main_method = "optimal" if args.compare else problem.settings.method
    solved: list = []
    with Progress(args.quiet or args.verbose) as progress:
        outcomes = {m: run_planner(problem, m, findings, _verbose(args), progress,
                                   solved.append if m == main_method else None) for m in methods}
        main = outcomes[main_method]
        costs = _sensitivity(args, solved, progress)
        main.info["machine_variant"] = _machine_variant(args)
        if costs is not None:
            main.info["sensitivity"] = costs
        progress.stage("figures")
        pngs = figure_pngs(main, problem)
        rows = None
        figs = interactive_figures(main.plan, main.verification, problem.machine)
        if args.compare:
            plans = {m: o.plan for m, o in outcomes.items()}
            pngs["compare"] = _png(compare_figure(plans, problem.machine))
            figs["compare"] = interactive_compare(plans, problem.machine)
            rows = [compare_row(m, o.outcome, o.info["run_time_s"]) for m, o in outcomes.items()]
        interactive = divs(figs)
    suffix = _write_outputs(args.out, main.plan, main.info, (main.code == EXIT_OK or args.force), problem.machine)
    _write_pngs(args.out, pngs, suffix)
    report = args.out / f"report{suffix}.html"
    write_atomic(report, page(main.info, pngs, rows, interactive))
    if not args.quiet:
        if rows:
            _print(compare_table(rows))
            _print(wrapped(compare_verdict(main.outcome, problem.machine)))
        else:
            _print_plan(problem, main.plan, main.verification, findings, costs, main.reading)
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
    variants = {f"optimal {text}": _varied(problem, text) for text in args.vs}
    with Progress(args.quiet or args.verbose) as progress:
        outcomes = {m: run_planner(problem, m, findings, _verbose(args), progress) for m in _methods()}
        for label, varied in variants.items():
            outcomes[label] = run_planner(varied, "optimal", findings, _verbose(args), progress)
        for o in outcomes.values():
            o.info["machine_variant"] = _machine_variant(args)
    rows = [compare_row(m, o.outcome, o.info["run_time_s"]) for m, o in outcomes.items()]
    if args.out is not None:
        for m, o in outcomes.items():
            folder = args.out / m.replace(" ", "_")
            folder.mkdir(exist_ok=True)
            _write_outputs(folder, o.plan, o.info, True, problem.machine)
        table = {"problem": problem.source, "rows": rows, "findings": [f.as_dict() for f in findings],
                 "verdict": compare_verdict(outcomes["optimal"].outcome, problem.machine)}
        text = json.dumps(jsonable(table), indent=2, allow_nan=False)
        write_atomic(args.out / "compare.json", text + "\n")
        if args.plot:
            from .output.plots import compare_figure

            fig = compare_figure({m: o.plan for m, o in outcomes.items()}, problem.machine)
            write_atomic(args.out / "compare.png", _png(fig))
    if not args.quiet:
        samples = len(problem.demand.grid(problem.rate_hz))
        _print(f"{problem.name}: {samples} samples at {problem.rate_hz:g} Hz")
        if args.machine_limit:
            _print(f"machine: {problem.machine.name}")
        if findings:
            _print(findings_text(findings))
        _print(compare_table(rows))
        _print(wrapped(compare_verdict(outcomes["optimal"].outcome, problem.machine)))
    return outcomes["optimal"].code


def _print_plan(problem: Problem, plan: Plan, v, findings, costs: list[dict] | None = None,  # noqa: ANN001
                read: Reading | None = None) -> None:
    seat = f", seat reclined {problem.seat_back_deg:g}°" if problem.seat_back_deg else ""
    _print(f"{problem.name}: method {plan.method}, {len(plan.t)} samples at {problem.rate_hz:g} Hz{seat}")
    if problem.machine.name != default_machine().name or "=" in problem.machine.name:
        _print(f"machine: {problem.machine.name}")
    if plan.solver is not None:
        _print(solver_text(plan))
    if findings:
        _print(findings_text(findings))
    _print(limit_table(v))
    if costs is not None:
        _print(sensitivity_text(costs, binding=tuple(c.name for c in v.binding)))
    _print(tracking_table(v))
    read = read or reading(problem, Outcome(plan, v, tuple(findings)))
    if read.departures:
        _print(departures_text(read.departures))
    _print(vestibular_text(read.motion))
    bad = ", ".join(c.name for c in v.violated) or "none"
    binding = ", ".join(c.name for c in v.binding) or "none"
    _print(f"violated: {bad}\nbinding: {binding}")
    _print(wrapped(plan_verdict(Outcome(plan, v, tuple(findings)), problem.machine)))


VARIABLE_SETTINGS = {"coupled_weight": 1e6, "rate_weight": 1e6, "cone_deg": 45.0, "regularisation": 1.0,
                     "control_dt_s": 10.0}  # the settings --vs may change, and their largest values (as in a file)


def _varied(problem: Problem, text: str) -> Problem:
    """The problem with one numeric planner setting changed, from KEY=VALUE (validated)."""
    key, _, value = text.partition("=")
    key = key.strip()
    if key not in VARIABLE_SETTINGS:
        raise ProblemError("command line", "--vs", text, f"the key must be one of {', '.join(VARIABLE_SETTINGS)}")
    try:
        number = float(value)
    except ValueError:
        raise ProblemError("command line", "--vs", text, "the value must be a number") from None
    low = problem.dt if key == "control_dt_s" else 0.0
    if not (math.isfinite(number) and low <= number <= VARIABLE_SETTINGS[key]):
        rule = f"the value must be from {low:g} to {VARIABLE_SETTINGS[key]:g}"
        raise ProblemError("command line", "--vs", text, rule)
    return problem.with_settings(**{key: number})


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


STUDY_VERBS = ("batch", "envelope")  # their dask clusters' own exit handlers run: these end as usual


def run() -> None:
    """The htc-plan command: main's exit code. A verb that plans in this process ends without the
    interpreter's tear-down once its output is flushed (freeing every module and array costs
    ~35 ms after the work is done; every file is closed by then), unless a profiler, a tracer or
    coverage is watching (they write their data at exit)."""
    argv = sys.argv[1:]
    code = main(argv)
    observed = sys.gettrace() is not None or sys.getprofile() is not None or "coverage" in sys.modules
    if (argv[:1] and argv[0] in STUDY_VERBS) or observed:
        sys.exit(code)
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (BrokenPipeError, OSError, ValueError):  # a closed pipe: nothing more to say there
            pass
    os._exit(code)


if __name__ == "__main__":
    run()
