"""The follow verb of the htc-plan command: a problem's demand replayed as a live command stream,
or a flight simulator's commands taken live over UDP (udp.py).

    htc-plan follow FILE --out DIR [--rate-hz 50] [--preview S] [--stop-at T] [--realtime]
    htc-plan follow --udp HOST:PORT --out DIR [--machine M] [--rate-hz 50] [--watchdog S]

Writes plan.csv (the motion commanded, at the problem's output rate; the columns of `plan`) and
summary.json (the keys of `plan`, and `follow`: replay.report), prints the text report of
`plan`; exit codes as plan's: 0 every limit kept, 1 a limit broken (or the demand infeasible), 2
bad input.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..model.errors import ProblemError
from ..model.problem import Problem
from ..model.settings import Setting

if TYPE_CHECKING:
    from .replay import Replay
    from .settings import FollowSettings

OPTIONS = (  # each checked as a problem file's settings are (model.settings.Setting)
    Setting("rate_hz", "number", "Hz", "control cycles per second", low=5.0, high=1000.0, flag="--rate-hz"),
    Setting("preview_s", "number", "s", "how far ahead the follower sees the demand", low=0.0, high=10.0,
            flag="--preview"),
    Setting("stop_at", "number", "s", "when to command a stop", low=0.0, high=1e6, optional=True, flag="--stop-at"),
    Setting("watchdog_s", "number", "s", "silence after which the follower stops", positive=True, high=60.0,
            flag="--watchdog"),
)


def cmd_follow(args: argparse.Namespace, print_: Callable[[str], None], check_out: Callable[[Path], None],
               write: Callable[..., str]) -> int:
    """Check the input and the output folder, follow (a replay of FILE, or a UDP session), judge
    and write (check_out and write: the command's own check of --out and writer of plan.csv and
    summary.json)."""
    from ..planning import judged
    from .replay import report
    from .settings import FollowSettings

    if (args.file is None) == (args.udp is None):
        raise ProblemError("command line", "FILE", args.file or "", "give a problem FILE to replay or --udp "
                           "HOST:PORT to follow a simulator, one of the two")
    problem = _problem(args)
    values = {o.key: o.check(getattr(args, o.key), problem.rate_hz, "command line", o.flag, text=True)
              for o in OPTIONS}
    stop_at = values.pop("stop_at")
    if args.udp is not None:
        from .udp import address

        address(args.udp)  # checked before anything is written
    check_out(args.out)
    settings = FollowSettings(**values)
    extra: dict[str, object] = {}
    if args.udp is None:
        from .replay import replay

        out = replay(problem, settings, stop_at, args.realtime)
    else:
        problem, out, extra = _udp(args, problem, settings, print_)
    result = judged(problem, out.plan, start=None, stops=tuple(out.follower.counts.stops))
    info = result.summary(machine_variant={}, follow={**report(out, problem), **extra})
    write(args.out, out.plan, info, result.code == 0 or args.force, problem.machine)
    if not args.quiet:
        from ..output.console import plan_text

        print_(plan_text(problem, result.plan, result.verification, result.findings, result.reading,
                         result.verdict))
        print_(follow_text(info["follow"]))  # type: ignore[arg-type]
    return result.code


def _problem(args: argparse.Namespace) -> Problem:
    """FILE's problem; for a UDP session, one of --machine (HTC-07 by default) without a demand yet."""
    from ..model.demand import Demand
    from ..model.machine import default_machine, find_machine
    from ..model.problem import load_problem

    if args.file is not None:
        return load_problem(args.file)
    machine = find_machine(args.machine, Path.cwd(), "command line", "--machine") if args.machine \
        else default_machine()
    return Problem("udp", machine, Demand(np.array([0.0, 1.0]), np.array([[0.0, 0.0, 1.0]] * 2)))


def _udp(args: argparse.Namespace, problem: Problem, settings: FollowSettings, print_: Callable[[str], None]
         ) -> tuple[Problem, Replay, dict[str, object]]:
    """A UDP session on --udp: the problem of the commands it took, its replay, its counts."""
    import sys
    import time
    from dataclasses import replace

    from ..model.demand import Demand
    from .replay import Replay, commanded
    from .udp import address, demand_of, serve

    host, port = address(args.udp)

    def listening(h: str, p: int) -> None:
        print(f"htc-plan follow: listening on {h}:{p} (UDP)", file=sys.stderr, flush=True)

    wall = time.perf_counter()
    session = serve(problem.machine, settings, host, port, listening)
    if not session.commands:
        raise ProblemError("command line", "--udp", args.udp, "no valid command came")
    t, g = demand_of(session)
    if len(t) == 1:
        t, g = np.append(t, t[0] + settings.dt), np.vstack([g, g])
    problem = replace(problem, demand=Demand(t, g), name=f"udp {host}:{port}")
    out = Replay(commanded(session.follower, problem), session.follower, time.perf_counter() - wall)
    return problem, out, {"udp": dict(session.counts)}


def follow_text(f: dict) -> str:
    """The follow block in words."""
    ms, b = f["compute_ms"], f["live_baseline"]
    stops = "; ".join(f"{s['why']} at {s['t_s']:.2f} s" for s in f["stops"]) or "none"
    rest = f"{f['time_to_rest_s']:.2f} s" if f["time_to_rest_s"] is not None else "not reached"
    return (f"follower: {f['cycles']} cycles at {f['rate_hz']:g} Hz, horizon {f['horizon_s']:g} s, "
            f"preview {f['preview_s']:g} s\n"
            f"  compute per cycle p50 {ms['p50']:.2f} ms, p99 {ms['p99']:.2f} ms, max {ms['max']:.2f} ms; "
            f"{f['deadline_misses']} deadline misses, {f['fallbacks']} fall-backs\n"
            f"  stops: {stops}; time to rest {rest}\n"
            f"  tracking over the demand: largest |G error| {f['tracking']['max_error_g']:.3f} g, "
            f"RMS {f['tracking']['rms_error_g']:.3f} g{_in_range(f['tracking'])}\n"
            f"  the live baseline (the paper's method on the commands as they come): largest "
            f"{b['max_error_g']:.3f} g, RMS {b['rms_error_g']:.3f} g{_in_range(b)}, "
            + (f"breaks {', '.join(b['violated'])}" if b["violated"] else "keeps every limit"))


def _in_range(e: dict) -> str:
    """The error against the demand within the machine's G ranges, where the demand leaves them."""
    if abs(e["max_error_in_range_g"] - e["max_error_g"]) <= 1e-9:
        return ""
    return f" (within the machine's G ranges: largest {e['max_error_in_range_g']:.3f} g)"
