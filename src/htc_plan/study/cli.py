"""The study verbs of the htc-plan command: `batch` and `envelope` (dask; see study.engine).

Exit codes. batch: 0 every plan keeps every limit (and its demand is feasible), 1 any does not,
2 any input is bad (each named on its own line; the others are still planned). envelope: 0 every
cell was planned and every plan keeps the machine's limits (cells whose demand the machine
cannot fly are the envelope's answer, not a failure), 1 a cell's task failed (error, timed out,
solver failed) or its plan breaks a limit, 2 bad input.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from ..model.errors import ProblemError
from ..model.variants import parse_assignment

EXIT_OK, EXIT_LIMIT, EXIT_INPUT = 0, 1, 2


def _study_options(p: argparse.ArgumentParser, methods: list[str]) -> None:
    p.add_argument("--out", type=Path, required=True, help="folder for every plan, batch.csv, batch.json, report.html")
    p.add_argument("--method", choices=methods, help="planner for every plan (default: each problem's own / optimal)")
    p.add_argument("--vary", action="append", default=[], metavar="KEY=V1,V2,...",
                   help="plan on each machine variant (repeatable: every combination), e.g. pitch.acceleration=6,8,10")
    p.add_argument("--workers", type=int, metavar="N",
                   help="local dask workers (default: one per core; 0: no dask, one plan after another here)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing dask cluster, e.g. tcp://host:8786")
    p.add_argument("--time-limit", type=float, default=300.0, metavar="S",
                   help="wall-time limit of each plan's optimal planner (s; default 300)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")


def add_parsers(sub: argparse._SubParsersAction, methods: list[str]) -> None:
    b = sub.add_parser("batch", help="plan many problems (files, globs, folders) on dask, with one table of all")
    b.add_argument("files", nargs="+", help="problem .toml or demand .csv files, globs or folders")
    _study_options(b, methods)
    e = sub.add_parser("envelope", help="a machine's flight envelope: levels x onset rates per axis, on dask")
    e.add_argument("--machine", help="machine: 'HTC-07' (default) or a machine .toml")
    e.add_argument("--study", type=Path, help="a study .toml ([envelope], machine, [vary]); options override it")
    e.add_argument("--axis", action="append", metavar="AXIS",
                   help="gx, gy, gz, or g (|G| along --direction); repeatable (default gz)")
    e.add_argument("--levels", metavar="FROM:TO:STEP|LIST", help="levels (g), default 2:16:1")
    e.add_argument("--onsets", metavar="FROM:TO:STEP|LIST", help="onset rates (g/s), default 0.5,1,2,...,10,12,15")
    e.add_argument("--baseline", metavar="GX,GY,GZ", help="the load the demand starts from and returns to (g), "
                   "default 0,0,1.4")
    e.add_argument("--direction", metavar="X,Y,Z", help="direction of |G| for --axis g, default 0,0,1")
    e.add_argument("--hold", type=float, metavar="S", help="time at the level (s), default 15")
    e.add_argument("--rate-hz", type=float, metavar="HZ", help="output rate of every plan (Hz), default 200")
    _study_options(e, methods)


def _vary(args: argparse.Namespace) -> tuple[tuple[str, tuple[float, ...]], ...]:
    return tuple(parse_assignment(text, "--vary", many=True) for text in args.vary)


def _engine(args: argparse.Namespace) -> dict[str, object]:
    if args.workers is not None and args.workers < 0:
        raise ProblemError("command line", "--workers", args.workers, "must be 0 (no dask) or more")
    if args.scheduler is not None and args.workers is not None:
        raise ProblemError("command line", "--workers", args.workers, "the cluster at --scheduler has its own workers")
    if not args.time_limit > 0:
        raise ProblemError("command line", "--time-limit", args.time_limit, "must be a positive number of seconds")
    show = sys.stderr.isatty() and not args.quiet and not os.environ.get("CI")
    return {"workers": args.workers, "scheduler": args.scheduler, "show_progress": show,
            "time_limit_s": args.time_limit}


def _close(rows: list[dict[str, object]], out: Path, quiet: bool, printer) -> None:  # noqa: ANN001
    if quiet:
        return
    from .table import verdict_counts

    counts = verdict_counts(rows)
    resumed = sum(1 for r in rows if r.get("resumed"))
    times = sorted(float(r.get("planning_time_s") or 0.0) for r in rows if not r.get("resumed"))
    said = ", ".join(f"{n} {v}" for v, n in sorted(counts.items())) or "nothing"
    printer(f"{len(rows)} plans: {said}" + (f" ({resumed} already done, not re-run)" if resumed else ""))
    if times:
        printer(f"planning time per plan: median {times[len(times) // 2]:.2f} s, slowest {times[-1]:.2f} s")
    for r in rows:
        if r.get("verdict") not in ("ok", "infeasible") or (r.get("verdict") == "infeasible" and "axis" not in r):
            printer(f"  {r['name']}: {r.get('verdict')}: {r.get('reason')}")
    printer(f"table: {out / 'batch.csv'}, report: {out / 'report.html'}")


@contextmanager
def _interruptible(out: Path) -> Iterator[None]:
    """Ctrl-C (or a kill) during a study: the plans finished so far stay, and a re-run resumes."""
    try:
        yield
    except KeyboardInterrupt:
        print(f"htc-plan: interrupted; the plans finished so far are in {out}: the same command "
              "with the same --out plans only the rest", file=sys.stderr)
        raise SystemExit(130) from None


def cmd_batch(args: argparse.Namespace, printer) -> int:  # noqa: ANN001
    from .run import batch

    engine = _engine(args)
    vary = _vary(args)
    with _interruptible(args.out):
        rows, bad = batch(args.files, args.out, args.method, vary, **engine)
    for line in bad:
        print(f"htc-plan: {line}", file=sys.stderr)
    _close(rows, args.out, args.quiet, printer)
    if bad and not args.quiet:
        printer(f"{len(bad)} input{'s' if len(bad) > 1 else ''} not planned: bad input (named above; "
                "also in batch.json and report.html)")
    if bad:
        return EXIT_INPUT
    return EXIT_OK if rows and all(r.get("exit_code") == 0 for r in rows) else EXIT_LIMIT


def cmd_envelope(args: argparse.Namespace, printer) -> int:  # noqa: ANN001
    from dataclasses import replace

    from ..model.machine import default_machine, find_machine
    from .envelope import EnvelopeSpec, check_spec, parse_values, read_study
    from .run import envelope

    engine = _engine(args)
    spec, machine_name, vary = (EnvelopeSpec(), None, ())
    if args.study is not None:
        if not args.study.is_file():
            raise ProblemError(str(args.study), "--study", str(args.study), "names no file")
        spec, machine_name, vary = read_study(args.study)
    changes: dict[str, object] = {}
    if args.axis:
        changes["axes"] = tuple(args.axis)
    if args.levels:
        changes["levels_g"] = parse_values(args.levels, "--levels")
    if args.onsets:
        changes["onsets_g_per_s"] = parse_values(args.onsets, "--onsets", positive=True)
    for option, key in (("baseline", "baseline_g"), ("direction", "direction")):
        text = getattr(args, option)
        if text is not None:
            values = parse_values(text, f"--{option}")
            if len(values) != 3:
                raise ProblemError("command line", f"--{option}", text, "must be three numbers: x,y,z")
            changes[key] = values
    if args.hold is not None:
        changes["hold_s"] = args.hold
    if args.rate_hz is not None:
        changes["rate_hz"] = args.rate_hz
    if (args.hold is not None and not 0 <= args.hold <= 3600) or (args.rate_hz is not None and not 0 < args.rate_hz
                                                                  <= 1000):
        raise ProblemError("command line", "--hold/--rate-hz", f"{args.hold}/{args.rate_hz}",
                           "the hold must be 0 to 3600 s and the rate above 0 and at most 1000 Hz")
    spec = check_spec(replace(spec, **changes))
    where = args.study.parent if args.study is not None else None
    name = args.machine or machine_name
    machine = find_machine(name, where if not args.machine else None, str(args.study or "command line"),
                           "machine") if name else default_machine()
    vary = (*vary, *_vary(args))
    with _interruptible(args.out):
        rows = envelope(spec, args.out, machine, args.method, vary, **engine)
    _close(rows, args.out, args.quiet, printer)
    failed = [r for r in rows if r.get("violated") or r.get("verdict") in ("error", "timed out", "solver failed")]
    return EXIT_LIMIT if failed else EXIT_OK
