"""report's files: the plan's PNG figures and the self-contained report.html around them."""

from __future__ import annotations

from ..checks.verify import Verification
from ..model.machine import Machine
from ..model.plan import Plan


def report_files(info: dict[str, object], plan: Plan, verification: Verification, machine: Machine,
                 plans: dict[str, Plan] | None = None,
                 rows: list[dict[str, object]] | None = None) -> tuple[dict[str, bytes], str]:
    """The PNGs by file stem and report.html's text, for a plan (info: its summary.json) and,
    with plans and rows, every planner's plan and compare row beside it."""
    from .htmlpage import page
    from .interactive import compare_figure as interactive_compare
    from .interactive import divs
    from .interactive import plan_figures as interactive_figures
    from .plots import compare_figure, plan_pngs, png

    pngs = plan_pngs(plan, verification, machine)
    figs = interactive_figures(plan, verification, machine)
    if plans is not None:
        pngs["compare"] = png(compare_figure(plans, machine))
        figs["compare"] = interactive_compare(plans, machine)
    return pngs, page(info, pngs, rows, divs(figs))
