"""The htc-plan command's arguments: every verb's options, the planner's from the settings table."""

from __future__ import annotations

import argparse
from pathlib import Path

from .model.problem import PLANNERS
from .model.settings import SETTINGS
from .study import cli as study_cli
from .version import __version__


def methods() -> list[str]:
    return [str(m) for m in PLANNERS]


def _add_planner_options(p: argparse.ArgumentParser) -> None:
    """The optimal planner's options, from the settings table (checked there, like a file's)."""
    for s in SETTINGS.values():
        if s.flag and s.key != "method":
            unit = f" ({s.unit})" if s.unit else ""
            p.add_argument(s.flag, dest=s.key, choices=list(s.choices) or None,
                           metavar=None if s.choices else ("S" if s.unit == "s" else "N"), help=f"{s.help}{unit}")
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
        parser.exit(message=f"htc-plan {__version__}\n")


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="htc-plan", description="Plan and check human-centrifuge G profiles.")
    p.add_argument("--version", action=_Version)
    sub = p.add_subparsers(dest="verb", required=True)
    c = sub.add_parser("check", help="validate a problem and list what in its demand is infeasible")
    c.add_argument("file", help="problem .toml or demand .csv")
    pl = sub.add_parser("plan", help="plan a problem and verify every machine limit")
    pl.add_argument("file", help="problem .toml or demand .csv")
    pl.add_argument("--method", choices=methods(),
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
    rp.add_argument("--method", choices=methods(), help="planner (default: the problem's)")
    rp.add_argument("--compare", action="store_true", help="run every planner and compare them")
    rp.add_argument("--force", action="store_true", help="replace earlier outputs even by a failed plan")
    _add_planner_options(rp)
    study_cli.add_parsers(sub, methods())
    _follow_parser(sub)
    sv = sub.add_parser("serve", help="the live profile designer in the browser (and its HTTP API)")
    sv.add_argument("folder", nargs="?", type=Path,
                    help="where problems are opened and saved (default: ./problems if there is one, else .)")
    sv.add_argument("--host", default="127.0.0.1", help="address to serve on (default 127.0.0.1; any other "
                    "needs the token printed at start)")
    sv.add_argument("--port", type=int, default=8765, help="port (default 8765)")
    sv.add_argument("--open", action="store_true", help="open the page in the browser")
    _add_sensitivity_option(rp)
    return p


def _follow_parser(sub: argparse._SubParsersAction) -> None:
    f = sub.add_parser("follow", help="the live follower: a problem's demand replayed as a live command stream, "
                       "or a flight simulator's commands over UDP")
    f.add_argument("file", nargs="?", help="problem .toml or demand .csv to replay")
    f.add_argument("--udp", metavar="HOST:PORT", help="follow commands from UDP datagrams on HOST:PORT (README: "
                   "the format), e.g. 127.0.0.1:7010")
    f.add_argument("--machine", help="machine of a --udp session: 'HTC-07' (default) or a machine .toml")
    f.add_argument("--out", type=Path, required=True, help="folder for plan.csv and summary.json")
    f.add_argument("--rate-hz", dest="rate_hz", default="50", metavar="HZ", help="control cycles per second (50)")
    f.add_argument("--preview", dest="preview_s", default="0", metavar="S",
                   help="how far ahead the follower sees the demand (s; default 0: the command held)")
    f.add_argument("--stop-at", dest="stop_at", default=None, metavar="T", help="command a stop at T s")
    f.add_argument("--watchdog", dest="watchdog_s", default="0.5", metavar="S",
                   help="stop after this long without a command (s; default 0.5)")
    f.add_argument("--realtime", action="store_true", help="pace the cycles on the wall clock")
    f.add_argument("--force", action="store_true", help="replace an earlier successful plan in --out")
    f.add_argument("--quiet", action="store_true", help="print nothing but errors")
