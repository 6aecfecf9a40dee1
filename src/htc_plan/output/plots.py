"""Figures of a Plan and its Verification, after the paper's Figs 4-7. Each function returns a
matplotlib Figure (no pyplot state, never shown); the caller saves it."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from ..checks.verify import Verification
from ..model.machine import AXES, Machine
from ..model.plan import Plan, achieved_g, cabin_motion

LIMIT = {"color": "0.35", "linestyle": "--", "linewidth": 0.9}
BROKEN = {"color": "tab:red", "marker": "x", "linestyle": "none", "markersize": 5}


def _limits(ax, low: float | None, high: float | None, label: str = "limit") -> None:  # noqa: ANN001
    """Draw the limits that fall within the current view (call after the view is set)."""
    lo, hi = ax.get_ylim()
    shown = [v for v in (low, high) if v is not None and np.isfinite(v) and lo <= v <= hi]
    for i, v in enumerate(shown):
        ax.axhline(v, label=label if i == 0 else None, **LIMIT)


def _broken(ax, t: np.ndarray, x: np.ndarray, low: float, high: float) -> None:  # noqa: ANN001
    """Mark the samples beyond a limit."""
    bad = (x > high * (1 + 1e-9)) | (x < low * (1 + 1e-9) if low < 0 else x < low)
    if bad.any():
        step = max(1, int(bad.sum() // 400))  # at most a few hundred markers
        ax.plot(t[bad][::step], x[bad][::step], label="violated", **BROKEN)


def _fit(ax, x: np.ndarray, low: float, high: float) -> None:  # noqa: ANN001
    """Keep the view on the motion; show a limit only when the motion comes near it."""
    lo, hi = float(np.min(x)), float(np.max(x))
    pad = 0.1 * max(hi - lo, 1e-3)
    lo, hi = lo - pad, hi + pad
    if np.isfinite(low) and low > lo - 0.5 * (hi - lo):
        lo = min(lo, low - pad)
    if np.isfinite(high) and high < hi + 0.5 * (hi - lo):
        hi = max(hi, high + pad)
    ax.set_ylim(lo, hi)


def _series(ax, t: np.ndarray, x: np.ndarray, low: float | None, high: float | None,  # noqa: ANN001
            label: str = "limit", view: np.ndarray | None = None) -> None:
    """Fit the view to x (or view), then draw the limits in view and mark the samples beyond."""
    if low is None or high is None:
        return
    _fit(ax, x if view is None else view, low, high)
    _limits(ax, low, high, label)
    _broken(ax, t, x, low, high)


def _finish(fig: Figure, axes, title: str, legend: bool = True) -> Figure:  # noqa: ANN001
    """Grid (and legend) on every axis, time on the bottom one, the title."""
    for ax in axes:
        ax.grid(alpha=0.3)
        if legend:
            ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(title, fontsize=11)
    return fig


def arm_figure(plan: Plan, machine: Machine) -> Figure:
    """Arm speed and acceleration with their limits (paper, Fig. 4)."""
    fig = Figure(figsize=(9, 5.5), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    v, a = machine.arm.max_speed or np.inf, machine.arm.max_acceleration
    for ax, col, lim, label in ((axes[0], "psi_d", v, "arm speed (rad/s)"),
                                (axes[1], "psi_dd", a, "arm acceleration (rad/s²)")):
        x = plan.column(col)
        ax.plot(plan.t, x, color="tab:blue", linewidth=1.2, label=col.replace("_", " "))
        _series(ax, plan.t, x, -lim, lim)
        ax.set_ylabel(label)
    return _finish(fig, axes, f"Arm ({plan.method})")


def g_figure(plan: Plan, machine: Machine) -> Figure:
    """G demanded against achieved on each cabin axis, and |G| (paper, Fig. 5)."""
    fig = Figure(figsize=(9, 8), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    for i, (ax, limits) in enumerate(zip(axes[:3], machine.axes, strict=True)):
        ax.plot(plan.t, plan.g_ref[:, i], color="0.2", linewidth=1.0, linestyle=":", label="demanded")
        ax.plot(plan.t, plan.g[:, i], color="tab:blue", linewidth=1.2, label="achieved")
        _series(ax, plan.t, plan.g[:, i], limits.min_g, limits.max_g, "range",
                view=np.concatenate([plan.g[:, i], plan.g_ref[:, i]]))
        ax.set_ylabel(f"{AXES[i]} (g)")
    mag, mag_ref = np.linalg.norm(plan.g, axis=1), np.linalg.norm(plan.g_ref, axis=1)
    axes[3].plot(plan.t, mag_ref, color="0.2", linewidth=1.0, linestyle=":", label="demanded")
    axes[3].plot(plan.t, mag, color="tab:blue", linewidth=1.2, label="achieved")
    axes[3].axhline(1.0, label="1 g (|G| >= 1 always)", **LIMIT)
    axes[3].set_ylabel("|G| (g)")
    return _finish(fig, axes, f"G in the cabin frame ({plan.method})")


def gimbal_figure(plan: Plan, machine: Machine) -> Figure:
    """Roll and pitch: angle, rate, acceleration with the limits (paper, Figs 6 and 7)."""
    fig = Figure(figsize=(11, 7), layout="constrained")
    axes = fig.subplots(3, 2, sharex=True)
    for c, (joint, name) in enumerate(((machine.roll, "phi"), (machine.pitch, "theta"))):
        rows = ((name, "angle (rad)", joint.min_angle, joint.max_angle),
                (f"{name}_d", "rate (rad/s)", None, None),
                (f"{name}_dd", "acceleration (rad/s²)", -joint.max_acceleration, joint.max_acceleration))
        for r, (col, unit, lo, hi) in enumerate(rows):
            ax = axes[r, c]
            x = plan.column(col)
            ax.plot(plan.t, x, color="tab:blue", linewidth=1.1)
            _series(ax, plan.t, x, lo, hi)
            ax.set_ylabel(f"{joint.name} {unit}")
        _finish(fig, axes[:, c], f"Roll ring and pitch cabin ({plan.method})", legend=False)
    return fig


def compare_figure(plans: dict[str, Plan]) -> Figure:
    """Several plans' G per axis and |G| over the demand."""
    fig = Figure(figsize=(9, 8), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    first = next(iter(plans.values()))
    ref = np.column_stack([first.g_ref, np.linalg.norm(first.g_ref, axis=1)])
    for i, ax in enumerate(axes):
        ax.plot(first.t, ref[:, i], color="0.2", linestyle=":", linewidth=1.0, label="demanded")
        for name, plan in plans.items():
            y = plan.g[:, i] if i < 3 else np.linalg.norm(plan.g, axis=1)
            ax.plot(plan.t, y, linewidth=1.1, label=name)
        ax.set_ylabel(f"{(*AXES, '|G|')[i]} (g)")
    return _finish(fig, axes, "Planners compared")


def timeline_figure(plan: Plan, verification: Verification) -> Figure:
    """Which limits bind (within 1 %) or break, and when."""
    checks = verification.checks
    fig = Figure(figsize=(9, 0.35 * len(checks) + 1.2), layout="constrained")
    ax = fig.subplots()
    span = (float(plan.t[0]), float(plan.t[-1]))
    width = max(span[1] - span[0], 1e-9)
    for row, c in enumerate(checks):
        for windows, color in ((c.binding_windows, "tab:orange"), (c.windows, "tab:red")):
            bars = [(a, max(b - a, width / 800)) for a, b in windows]
            if bars:
                ax.broken_barh(bars, (row - 0.35, 0.7), facecolors=color)
    ax.set_yticks(range(len(checks)), [c.name for c in checks], fontsize=8)
    ax.set_xlim(*span)
    ax.invert_yaxis()
    ax.set_xlabel("t (s)")
    ax.grid(axis="x", alpha=0.3)
    ax.legend(handles=[Patch(color="tab:orange", label="binding (within 1 %)"),
                       Patch(color="tab:red", label="violated")], loc="upper right", fontsize=8)
    fig.suptitle(f"When limits bind or break ({plan.method})", fontsize=11)
    return fig


def body_figure(plan: Plan, machine: Machine) -> Figure:
    """What the trainee feels: G along the body (Gz) at each named cabin point, and the cabin's
    angular rate, angular acceleration and its cross-coupled part, in head axes."""
    motion = cabin_motion(plan.joints)
    fig = Figure(figsize=(9, 8), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    for name, r in machine.points:
        axes[0].plot(plan.t, achieved_g(plan.joints, machine, r)[:, 2], lw=1, label=f"{name} {list(r)} m")
    axes[0].set_ylabel("Gz at body points (g)")
    for ax, key, label in ((axes[1], "omega", "angular rate (rad/s)"), (axes[2], "alpha", "angular accel. (rad/s²)"),
                           (axes[3], "coupled", "cross-coupled accel. (rad/s²)")):
        for a in "xyz":
            ax.plot(plan.t, motion[f"{key}_{a}"], lw=1, label=f"{a} (head axes)")
        ax.set_ylabel(label)
    return _finish(fig, axes, f"What the trainee feels ({plan.method})")


def plan_figures(plan: Plan, verification: Verification, machine: Machine) -> dict[str, Figure]:
    """The figures of one plan, by file stem."""
    return {"g": g_figure(plan, machine), "arm": arm_figure(plan, machine),
            "gimbal": gimbal_figure(plan, machine), "body": body_figure(plan, machine),
            "timeline": timeline_figure(plan, verification)}
