"""The htc-plan command: it parses, dispatches and prints. `check` runs here; the planning
verbs are in `commands` (imported only when one runs), the studies in `study.cli`, the server in
`serve` and the follower in `follow.cli`.

Exit codes: 0 the plan keeps every limit; 1 the plan or the demand breaks a limit, or the solver
failed; 2 bad input or usage.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys

from .arguments import parser
from .checks.diagnose import diagnose
from .checks.outcome import EXIT_INPUT, EXIT_LIMIT, EXIT_OK
from .model.errors import ProblemError
from .model.problem import load_problem
from .output.report import demand_text, findings_text
from .output.text import wrapped
from .output.verdict import demand_verdict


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
        if args.verb == "check":
            return cmd_check(args)
        if args.verb == "serve":
            from .serve.server import serve

            return serve(args.folder, args.host, args.port, args.open, _print)
        if args.verb in ("batch", "envelope"):
            from .study import cli as study_cli

            return getattr(study_cli, f"cmd_{args.verb}")(args, _print)
        from . import commands

        if args.verb == "follow":
            from .follow.cli import cmd_follow

            return cmd_follow(args, _print, commands.check_writable, commands.write_plan_outputs)
        verbs = {"plan": commands.cmd_plan, "compare": commands.cmd_compare, "report": commands.cmd_report,
                 "verify": commands.cmd_verify}
        return verbs[args.verb](args, _print)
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
