"""Figures of a Plan and its Verification, after the paper's Figs 4-7, drawn to be read at a
glance: the demand as a wide grey band under the achieved line, an error panel on a scale of at
least ±0.05 g, limits in view and in the legend (a plan that exceeds them a thousandfold is cut
at CLIP × the limit, its excursions marked at the edge), the stretches where `verify` finds a
limit broken shaded red, legends beside the panels. Each function returns a matplotlib Figure
(no pyplot state, never shown); the caller saves it."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ..checks.verify import Verification
from ..model.machine import AXES, Machine
from ..model.plan import Plan, achieved_g
from .plotstyle import (
    ACHIEVED,
    CLIP,
    DEMAND,
    ERROR_MIN_G,
    G_MIN_SPAN,
    LABELS,
    LIMIT,
    METHOD_COLORS,
    YRange,
    fmt,
    legend_outside,
    limit_lines,
    limit_text,
    mark_off_scale,
    shade,
    spans,
    view,
)

ERROR_FLOOR_G = 1e-3  # the compare figure's log error scale starts here
ERROR_COLORS = {"gx": "tab:purple", "gy": "tab:green", "gz": "tab:blue", "|g|": "0.2"}


def _violations(ax, plan: Plan, verification: Verification | None, names: tuple[str, ...]) -> None:  # noqa: ANN001
    """Shade where verify finds any of the named limits broken."""
    if verification is None:
        return
    broken = [c for c in verification.checks if c.name in names and c.windows]
    windows = tuple(w for c in broken for w in c.windows)
    if windows:
        shade(ax, windows, float(plan.t[0]), float(plan.t[-1]), "violated: " + ", ".join(c.name for c in broken))


def _panel(ax, plan: Plan, col: str, low: float | None, high: float | None, unit: str,  # noqa: ANN001
           verification: Verification | None, checks: tuple[str, ...], *, rate_limit: bool) -> None:
    """One joint column against its limits: rate limits always in view (cut at CLIP × the
    limit), range limits once the motion comes near them."""
    x = plan.column(col)
    v = view(x, low, high, keep_limits=rate_limit, clip=CLIP if rate_limit else None)
    ax.plot(plan.t, x, label=col_label(col), **ACHIEVED)
    ax.set_ylim(v.lo, v.hi)
    limit_lines(ax, low, high, unit, v)
    mark_off_scale(ax, plan.t, x, v, unit)
    _violations(ax, plan, verification, checks)
    ax.set_ylabel(LABELS[col])


def col_label(col: str) -> str:
    """'arm speed ψ̇' from 'arm speed ψ̇ (rad/s)'."""
    return LABELS[col].rsplit(" (", 1)[0]


def _finish(fig: Figure, axes, title: str) -> Figure:  # noqa: ANN001
    """Grid and legend (beside the panel) on every axis, time on the bottom one, the title."""
    for ax in axes:
        ax.grid(alpha=0.3)
        legend_outside(ax)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(title, fontsize=11)
    return fig


def arm_figure(plan: Plan, machine: Machine, verification: Verification | None = None) -> Figure:
    """Arm speed and acceleration with their limits (paper, Fig. 4)."""
    fig = Figure(figsize=(11, 5.5), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    v, a = machine.arm.max_speed, machine.arm.max_acceleration
    _panel(axes[0], plan, "psi_d", -v if v else None, v, "rad/s", verification, ("arm.speed",), rate_limit=True)
    _panel(axes[1], plan, "psi_dd", -a, a, "rad/s²", verification, ("arm.acceleration", "arm.jerk"),
           rate_limit=True)
    return _finish(fig, axes, f"Arm ({plan.method})")


def _error_panel(ax, plan: Plan) -> None:  # noqa: ANN001
    """Achieved minus demanded per axis and in |G|, on a symmetric scale of at least ±ERROR_MIN_G."""
    err = {a: plan.g[:, i] - plan.g_ref[:, i] for i, a in enumerate(AXES)}
    err["|g|"] = np.linalg.norm(plan.g, axis=1) - np.linalg.norm(plan.g_ref, axis=1)
    v = view(np.concatenate(list(err.values())), symmetric=True, min_span=2 * ERROR_MIN_G, clip=None)
    ax.axhspan(-ERROR_MIN_G, ERROR_MIN_G, color="0.92", zorder=0, label=f"±{ERROR_MIN_G:g} g (deviation threshold)")
    for a, e in err.items():
        i = int(np.argmax(np.abs(e)))
        ax.plot(plan.t, e, color=ERROR_COLORS[a], linewidth=1.0, linestyle="-" if a != "|g|" else ":",
                label=f"{LABELS[a].split(' ')[0]} (max {abs(e[i]):.3g} g at {plan.t[i]:.2f} s)", zorder=3)
    ax.set_ylim(v.lo, v.hi)
    ax.set_ylabel("error, achieved − demanded (g)")


def g_figure(plan: Plan, machine: Machine, verification: Verification | None = None) -> Figure:
    """G demanded against achieved on each cabin axis and |G| (paper, Fig. 5), and the error."""
    fig = Figure(figsize=(11, 10), layout="constrained")
    axes = fig.subplots(5, 1, sharex=True, height_ratios=(1, 1, 1.3, 1.3, 1.2))
    for i, (ax, limits) in enumerate(zip(axes[:3], machine.axes, strict=True)):
        x, ref = plan.g[:, i], plan.g_ref[:, i]
        v = view(np.concatenate([x, ref]), limits.min_g, limits.max_g, keep_limits=False, min_span=G_MIN_SPAN,
                 clip=None)
        ax.plot(plan.t, ref, label="demanded", **DEMAND)
        ax.plot(plan.t, x, label="achieved", **ACHIEVED)
        ax.set_ylim(v.lo, v.hi)
        limit_lines(ax, limits.min_g, limits.max_g, "g", v, "range")
        _violations(ax, plan, verification, (f"{AXES[i]}.range", f"{AXES[i]}.onset"))
        ax.set_ylabel(LABELS[AXES[i]])
    mag, mag_ref = np.linalg.norm(plan.g, axis=1), np.linalg.norm(plan.g_ref, axis=1)
    v = view(np.concatenate([mag, mag_ref]), 1.0, None, min_span=G_MIN_SPAN, clip=None)
    axes[3].plot(plan.t, mag_ref, label="demanded", **DEMAND)
    axes[3].plot(plan.t, mag, label="achieved", **ACHIEVED)
    axes[3].set_ylim(v.lo, v.hi)
    limit_lines(axes[3], 1.0, None, "g", v, "|G|")
    _violations(axes[3], plan, verification, ("g.magnitude",))
    axes[3].set_ylabel(LABELS["|g|"])
    _error_panel(axes[4], plan)
    return _finish(fig, axes, f"G in the cabin frame, demanded and achieved ({plan.method})")


def gimbal_figure(plan: Plan, machine: Machine, verification: Verification | None = None) -> Figure:
    """Roll and pitch: angle, rate, acceleration with the limits (paper, Figs 6 and 7)."""
    fig = Figure(figsize=(13, 7.5), layout="constrained")
    axes = fig.subplots(3, 2, sharex=True)
    for c, (joint, name) in enumerate(((machine.roll, "phi"), (machine.pitch, "theta"))):
        a = joint.max_acceleration
        _panel(axes[0, c], plan, name, joint.min_angle, joint.max_angle, "rad", verification,
               (f"{joint.name}.angle",), rate_limit=False)
        _panel(axes[1, c], plan, f"{name}_d", None, None, "rad/s", verification, (), rate_limit=False)
        _panel(axes[2, c], plan, f"{name}_dd", -a, a, "rad/s²", verification,
               (f"{joint.name}.acceleration", f"{joint.name}.jerk"), rate_limit=True)
        _finish(fig, axes[:, c], f"Roll ring and pitch cabin ({plan.method})")
    return fig


def compare_figure(plans: dict[str, Plan], machine: Machine) -> Figure:
    """Several plans over the demand: G per axis, |G| and the size of the G error (left); the
    arm's speed and acceleration, roll angle and acceleration, pitch acceleration (right)."""
    fig = Figure(figsize=(14, 10), layout="constrained")
    axes = fig.subplots(5, 2, sharex=True)
    first = next(iter(plans.values()))
    colors = {m: METHOD_COLORS.get(m, f"C{4 + k}") for k, m in enumerate(plans)}
    g_of = lambda p, i: p.g[:, i] if i < 3 else np.linalg.norm(p.g, axis=1)  # noqa: E731
    for i, ax in enumerate(axes[:4, 0]):
        ref = first.g_ref[:, i] if i < 3 else np.linalg.norm(first.g_ref, axis=1)
        v = view(np.concatenate([ref, *(g_of(p, i) for p in plans.values())]), 1.0 if i == 3 else None,
                 min_span=G_MIN_SPAN, clip=None)
        for m, p in plans.items():
            ax.plot(p.t, g_of(p, i), color=colors[m], linewidth=1.1, zorder=2)
        ax.plot(first.t, ref, color="black", linewidth=1.0, linestyle=(0, (4, 3)), zorder=5)  # on top: visible
        ax.set_ylim(v.lo, v.hi)
        ax.set_ylabel(LABELS[(*AXES, "|g|")[i]])
    errs = {m: np.linalg.norm(p.g - p.g_ref, axis=1) for m, p in plans.items()}
    top = max(ERROR_MIN_G, *(float(e.max()) for e in errs.values())) * 2
    for m, e in errs.items():  # log scale: 0.07 g beside 1.6 g; below ERROR_FLOOR_G drawn at the floor
        axes[4, 0].plot(plans[m].t, np.maximum(e, ERROR_FLOOR_G), color=colors[m], linewidth=1.0)
    axes[4, 0].axhline(ERROR_MIN_G, **LIMIT)
    axes[4, 0].set_yscale("log")
    axes[4, 0].set_ylim(ERROR_FLOOR_G, top)
    axes[4, 0].set_ylabel("|G − demanded| (g, log)")
    rows = (("psi_d", machine.arm.max_speed, "rad/s"), ("psi_dd", machine.arm.max_acceleration, "rad/s²"),
            ("phi", None, "rad"), ("phi_dd", machine.roll.max_acceleration, "rad/s²"),
            ("theta_dd", machine.pitch.max_acceleration, "rad/s²"))
    for ax, (col, lim, unit) in zip(axes[:, 1], rows, strict=True):
        xs = {m: p.column(col) for m, p in plans.items()}
        v = view(np.concatenate(list(xs.values())), -lim if lim else None, lim)
        for m, x in xs.items():
            ax.plot(plans[m].t, x, color=colors[m], linewidth=1.0)
            mark_off_scale(ax, plans[m].t, x, v, unit, color=colors[m], label=False)
        ax.set_ylim(v.lo, v.hi)
        if lim:
            for s in (-1, 1):
                ax.axhline(s * lim, **LIMIT)
            cut = f", view cut at ±{CLIP * lim:g}" if v.clipped else ""
            ax.text(1.0, 1.0, f"limit {limit_text(-lim, lim, unit)}{cut}", transform=ax.transAxes, ha="right",
                    va="bottom", fontsize=8)
        ax.set_ylabel(LABELS[col], fontsize=9)
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    handles = [Line2D([], [], color="black", linestyle=(0, (4, 3)), label="demanded"),
               *(Line2D([], [], color=c, label=m) for m, c in colors.items()),
               Line2D([], [], label=f"limit (error: {ERROR_MIN_G:g} g threshold)", **LIMIT),
               Line2D([], [], marker="^", color="0.3", linestyle="none", label="off scale (beyond the view)")]
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=9, frameon=False)
    fig.suptitle("Planners compared", fontsize=11)
    return fig


def timeline_figure(plan: Plan, verification: Verification) -> Figure:
    """Which limits bind (within 1 %) or break, and when; every stretch at least a few pixels wide."""
    checks = verification.checks
    fig = Figure(figsize=(11, 0.32 * len(checks) + 1.4), layout="constrained")
    ax = fig.subplots()
    t0, t1 = float(plan.t[0]), float(plan.t[-1])
    for row, c in enumerate(checks):
        for windows, color in ((c.binding_windows, "tab:orange"), (c.windows, "tab:red")):
            if windows:
                ax.broken_barh(spans(windows, t0, t1), (row - 0.38, 0.76), facecolors=color)
        broken = sum(b - a for a, b in c.windows)
        dur = f"{broken:.2f} s" if broken >= 0.01 else "< 0.01 s"
        note = (f"violated {len(c.windows)}×, {dur}" if c.windows
                else f"binding {len(c.binding_windows)}×" if c.binding_windows else "")
        ax.text(1.005, row, note, transform=ax.get_yaxis_transform(), va="center", fontsize=8,
                color="tab:red" if c.windows else "0.3")
    ax.set_yticks(range(len(checks)), [c.name for c in checks], fontsize=8)
    for label, c in zip(ax.get_yticklabels(), checks, strict=True):
        label.set_color("tab:red" if c.windows else ("0.1" if c.binding_windows else "0.55"))
    ax.set_xlim(t0, t1)
    ax.set_ylim(len(checks) - 0.5, -0.5)
    ax.set_xlabel("t (s)")
    ax.grid(axis="x", alpha=0.3)
    fig.legend(handles=[Patch(color="tab:orange", label="binding (within 1 % of the limit)"),
                        Patch(color="tab:red", label="violated (a short one drawn 1/250 of the axis wide)")],
               loc="outside lower center", ncol=2, fontsize=8, frameon=False)
    fig.suptitle(f"When limits bind or break ({plan.method})", fontsize=11)
    return fig


def _around(every: np.ndarray) -> YRange:
    """A view of the values that last (0.5 % to 99.5 % of the samples, with half that span, at least
    G_MIN_SPAN, of margin): a point far off the gimbal centre on a plan that breaks the gimbals'
    limits may feel thousands of g for a sample, which then lies off scale."""
    a, b = (float(q) for q in np.percentile(every, [0.5, 99.5]))
    m = 0.5 * max(G_MIN_SPAN, b - a)
    lo, hi = max(float(every.min()), a - m), min(float(every.max()), b + m)
    v = view(np.array([lo, hi]), min_span=G_MIN_SPAN, clip=None)
    return YRange(v.lo, v.hi, lo > every.min() or hi < every.max())


def body_figure(plan: Plan, machine: Machine) -> Figure:
    """What the trainee feels: G along the body (Gz) at each named cabin point, and the cabin's
    angular rate, angular acceleration and its cross-coupled part, in head axes."""
    motion = plan.motion
    fig = Figure(figsize=(11, 8.5), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    gz = {name: achieved_g(plan.joints, machine, r)[:, 2] for name, r in machine.points}
    for (name, r), x in zip(machine.points, gz.values(), strict=True):
        axes[0].plot(plan.t, x, linewidth=1.0, label=f"{name} {[round(c, 2) for c in r]} m")
    v = _around(np.concatenate(list(gz.values())))
    axes[0].set_ylim(v.lo, v.hi)
    for x in gz.values():
        mark_off_scale(axes[0], plan.t, x, v, "g", label=x is max(gz.values(), key=lambda y: np.abs(y).max()))
    axes[0].set_ylabel("Gz (g)")
    axes[0].set_title("G along the body at each cabin point", fontsize=9, loc="left")
    scale = max(machine.roll.max_acceleration, machine.pitch.max_acceleration)  # what the gimbals may give
    rows = ((axes[1], "omega", "ω", "ω (rad/s)", "the cabin's angular rate", machine.cabin.max_rate, None),
            (axes[2], "alpha", "α", "α (rad/s²)", "its angular acceleration", None, scale),
            (axes[3], "coupled", "coupled α", "coupled α (rad/s²)", "the cross-coupled part of α",
             machine.cabin.max_coupled, scale))
    for ax, key, sym, label, title, limit, cut in rows:
        unit = label.rsplit("(", 1)[1].rstrip(")")
        data = [motion[f"{key}_{a}"] for a in "xyz"]
        ref = limit if limit is not None else cut
        v = view(np.concatenate(data), -ref if ref else None, ref, keep_limits=limit is not None,
                 clip=CLIP if ref else None)
        for a, x in zip("xyz", data, strict=True):
            ax.plot(plan.t, x, linewidth=1.0, label=f"{sym}{a}")
        ax.set_ylim(v.lo, v.hi)
        if limit is not None:
            limit_lines(ax, -limit, limit, unit, v, "limit on the magnitude")
        off = [x for x in data if (x > v.hi).any() or (x < v.lo).any()]
        for x in off:
            mark_off_scale(ax, plan.t, x, v, unit, label=x is max(off, key=lambda y: np.abs(y).max()))
        if v.clipped and limit is None:
            ax.plot([], [], " ", label=f"(cut at {CLIP:g} × the gimbals' {fmt(scale)} rad/s²)")
        ax.set_ylabel(label)
        ax.set_title(f"{title} (head axes)", fontsize=9, loc="left")
    return _finish(fig, axes, f"What the trainee feels ({plan.method})")


def plan_figures(plan: Plan, verification: Verification, machine: Machine) -> dict[str, Figure]:
    """The figures of one plan, by file stem."""
    return {"g": g_figure(plan, machine, verification), "arm": arm_figure(plan, machine, verification),
            "gimbal": gimbal_figure(plan, machine, verification), "body": body_figure(plan, machine),
            "timeline": timeline_figure(plan, verification)}


def png(fig: Figure) -> bytes:
    """The figure as PNG bytes (100 dpi)."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    return buf.getvalue()


def plan_pngs(plan: Plan, verification: Verification, machine: Machine) -> dict[str, bytes]:
    """The plan's figures as PNG bytes, by file stem."""
    return {name: png(fig) for name, fig in plan_figures(plan, verification, machine).items()}
