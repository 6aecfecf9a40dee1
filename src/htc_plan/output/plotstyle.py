"""How the figures read: human labels, views that keep the limits in sight, limit lines in the
legend, violated stretches shaded and off-scale excursions marked. Shared by the PNG figures
(matplotlib, here) and the interactive ones (their numbers: `view`, `excursions`, `LABELS`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LABELS = {
    "psi_d": "arm speed ψ̇ (rad/s)", "psi_dd": "arm acceleration ψ̈ (rad/s²)",
    "phi": "roll angle φ (rad)", "phi_d": "roll rate φ̇ (rad/s)", "phi_dd": "roll acceleration φ̈ (rad/s²)",
    "theta": "pitch angle θ (rad)", "theta_d": "pitch rate θ̇ (rad/s)",
    "theta_dd": "pitch acceleration θ̈ (rad/s²)",
    "gx": "Gx (g)", "gy": "Gy (g)", "gz": "Gz (g)", "|g|": "|G| (g)",
}
METHOD_COLORS = {"analytic": "tab:orange", "limited": "tab:green", "optimal": "tab:blue"}

ERROR_MIN_G = 0.05   # the error panel's scale is at least ±this (the report's deviation threshold)
G_MIN_SPAN = 1.0     # a G panel is at least this many g tall: 0.02 g of ripple stays small
CLIP = 3.0           # a panel with a rate limit shows at most this many times the limit
NEAR = 0.5           # a range limit (angles, G) is drawn in view once the motion reaches this fraction of it

DEMAND = {"color": "0.6", "linewidth": 4.0, "alpha": 0.55, "solid_capstyle": "butt", "zorder": 1}
ACHIEVED = {"color": "tab:blue", "linewidth": 1.1, "zorder": 3}
LIMIT = {"color": "0.2", "linestyle": "--", "linewidth": 0.9, "zorder": 2}
VIOLATED = {"color": "tab:red", "alpha": 0.3, "linewidth": 0, "zorder": 0}
OFF_SCALE = {"color": "tab:red", "markersize": 6, "linestyle": "none", "clip_on": False, "zorder": 4}


@dataclass(frozen=True)
class YRange:
    """A panel's vertical range (lo, hi) and whether values beyond it were cut off."""

    lo: float
    hi: float
    clipped: bool


def _finite(*values: float | None) -> list[float]:
    return [float(v) for v in values if v is not None and np.isfinite(v)]


def view(x: np.ndarray, low: float | None = None, high: float | None = None, *, keep_limits: bool = True,
         min_span: float = 0.0, symmetric: bool = False, clip: float | None = CLIP) -> YRange:
    """The view of values x with limits low/high: the data, padded; the finite limits kept in view
    (keep_limits; else only once the data reach NEAR of them); at least min_span tall (symmetric:
    about 0); never wider than clip × the larger limit, so that limits stay readable beside a plan
    that exceeds them a thousandfold."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    lo, hi = (float(x.min()), float(x.max())) if x.size else (0.0, 1.0)
    for lim in _finite(low, high):
        reach = hi if lim > 0 else -lo
        if keep_limits or reach >= NEAR * abs(lim):
            lo, hi = min(lo, lim), max(hi, lim)
    clipped = False
    limits = _finite(low, high)
    if clip is not None and limits:
        bound = clip * max(abs(v) for v in limits)
        clipped = lo < -bound or hi > bound
        lo, hi = max(lo, -bound), min(hi, bound)
    if symmetric:
        m = max(abs(lo), abs(hi), min_span / 2)
        lo, hi = -m, m
    elif hi - lo < min_span:
        mid = (hi + lo) / 2
        lo, hi = mid - min_span / 2, mid + min_span / 2
    pad = 0.06 * max(hi - lo, 1e-9)
    return YRange(lo - pad, hi + pad, clipped)


def excursions(t: np.ndarray, x: np.ndarray, v: YRange) -> list[tuple[float, float]]:
    """One (time, value) per stretch where x leaves the view: its extreme value."""
    out = []
    for mask in (x > v.hi, x < v.lo):
        if not mask.any():
            continue
        edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
        for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
            i = a + int(np.argmax(np.abs(x[a:b])))
            out.append((float(t[i]), float(x[i])))
    return sorted(out)


def limit_text(low: float | None, high: float | None, unit: str) -> str:
    """'±2.82 rad/s²', '-3 .. 16 g', '≥ 1 g'."""
    lo, hi = (v if v is not None and np.isfinite(v) else None for v in (low, high))
    if lo is not None and hi is not None:
        return f"±{fmt(hi)} {unit}" if lo == -hi else f"{fmt(lo)} .. {fmt(hi)} {unit}"
    return f"≥ {fmt(lo)} {unit}" if lo is not None else (f"≤ {fmt(hi)} {unit}" if hi is not None else "")


def spans(windows: tuple[tuple[float, float], ...], t0: float, t1: float, frac: float = 1 / 250
          ) -> list[tuple[float, float]]:
    """(start, width) of each window, at least frac of the time axis wide (a 5 ms violation in a
    60 s plan is still a few pixels), centred on the window, or moved just inside the axis at its ends."""
    least = frac * max(t1 - t0, 1e-9)
    out = []
    for a, b in windows:
        w = max(b - a, least)
        out.append((min(max(t0, (a + b) / 2 - w / 2), t1 - w), w))  # whole within the axis
    return out


def fmt(x: float) -> str:
    """3 significant digits, thousands in full: '2.82', '0.0757', '-5,510'."""
    return f"{x:.3g}" if abs(x) < 1e3 else f"{x:,.0f}"


# matplotlib helpers (they take an Axes; matplotlib is imported by plots.py, not here)

def limit_lines(ax, low: float | None, high: float | None, unit: str, v: YRange, what: str = "limit") -> None:  # noqa: ANN001
    """Dashed lines at the limits in view; the legend names the limit, and says so when it lies
    off scale."""
    text = limit_text(low, high, unit)
    if not text:
        return
    shown = [lim for lim in _finite(low, high) if v.lo <= lim <= v.hi]
    for i, lim in enumerate(shown):
        ax.axhline(lim, label=f"{what} {text}" if i == 0 else None, **LIMIT)
    if not shown:
        ax.plot([], [], label=f"{what} {text} (off scale)", **LIMIT)


def shade(ax, windows: tuple[tuple[float, float], ...], t0: float, t1: float, label: str) -> None:  # noqa: ANN001
    """Red bands over the stretches where a limit is broken (drawn at least a few pixels wide)."""
    for i, (a, w) in enumerate(spans(windows, t0, t1, 1 / 200)):
        ax.axvspan(a, a + w, label=label if i == 0 else None, **VIOLATED)


def mark_off_scale(ax, t: np.ndarray, x: np.ndarray, v: YRange, unit: str, color: str = "tab:red",  # noqa: ANN001
                   label: bool = True) -> None:
    """A triangle at the edge of the view where the motion leaves it, and the legend names the
    largest value reached."""
    ex = excursions(t, x, v)
    if not ex:
        return
    ts, xs = np.array(ex).T
    worst = int(np.argmax(np.abs(xs)))
    text = f"off scale: up to {fmt(xs[worst])} {unit} at {ts[worst]:.2f} s" if label else None
    style = {**OFF_SCALE, "color": color}
    up, down = xs > v.hi, xs < v.lo
    if up.any():
        ax.plot(ts[up], np.full(up.sum(), v.hi), marker="^", label=text, **style)
        text = None
    if down.any():
        ax.plot(ts[down], np.full(down.sum(), v.lo), marker="v", label=text, **style)


def legend_outside(ax, **kw) -> None:  # noqa: ANN001, ANN003
    """The legend to the right of the panel, where it covers no data."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8, frameon=False,
                  borderaxespad=0.0, **kw)
