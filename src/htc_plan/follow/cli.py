"""The follow verb of the htc-plan command: a problem's demand replayed as a live command stream.

    htc-plan follow FILE --out DIR [--rate-hz 50] [--preview S] [--stop-at T] [--realtime]

Writes plan.csv (the motion commanded, at the problem's output rate; the columns of `plan`) and
summary.json (the keys of `plan`, and `follow`: replay.report), prints the text report of
`plan`; exit codes as plan's: 0 every limit kept, 1 a limit broken (or the demand infeasible), 2
bad input.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from ..model.settings import Setting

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
    """Check the input and the output folder, replay, judge and write (check_out and write: the
    command's own check of --out and writer of plan.csv and summary.json)."""
    from ..model.problem import load_problem
    from ..planning import judged
    from .follower import FollowSettings
    from .replay import replay, report

    problem = load_problem(args.file)
    values = {o.key: o.check(getattr(args, o.key), problem.rate_hz, "command line", o.flag, text=True)
              for o in OPTIONS}
    stop_at = values.pop("stop_at")
    check_out(args.out)
    settings = FollowSettings(**values)
    out = replay(problem, settings, stop_at, args.realtime)
    result = judged(problem, out.plan, start=None)
    info = result.summary(machine_variant={}, follow=report(out, problem))
    write(args.out, out.plan, info, result.code == 0 or args.force, problem.machine)
    if not args.quiet:
        from ..output.console import plan_text

        print_(plan_text(problem, result.plan, result.verification, result.findings, result.reading,
                         result.verdict))
        print_(follow_text(info["follow"]))  # type: ignore[arg-type]
    return result.code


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
            f"RMS {f['tracking']['rms_error_g']:.3f} g\n"
            f"  the live baseline (the paper's method on the commands as they come): largest "
            f"{b['max_error_g']:.3f} g, RMS {b['rms_error_g']:.3f} g, "
            + (f"breaks {', '.join(b['violated'])}" if b["violated"] else "keeps every limit"))
