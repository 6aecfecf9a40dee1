"""Interactive figures for report.html (plotly): zoom into an onset, hover to read the values. The
same panels, views and marks as the PNGs (plotstyle); each trace is thinned to the samples that
matter on screen (`thin`), so that an hour-long plan still makes a page of a few MB."""

from __future__ import annotations

import heapq

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from ..checks.verify import Verification
from ..model.machine import AXES, Machine
from ..model.plan import Plan
from .plotstyle import CLIP, ERROR_MIN_G, G_MIN_SPAN, LABELS, YRange, excursions, limit_text, spans, view

ERROR_FLOOR_G = 1e-3  # the compare figure's log error scale starts here
THIN_TOL = 2e-3     # a thinned trace departs from the plan by at most this fraction of its panel's height
MAX_POINTS = 2500   # and keeps at most this many points (the worst departures first)
BACKBONE = 1000     # evenly spaced samples every panel keeps besides (a hover on a long hold finds one)
COLORS = {"analytic": "#ff7f0e", "limited": "#2ca02c", "optimal": "#1f77b4", "demanded": "#999999",
          "limit": "#333333", "violated": "rgba(214,39,40,0.28)", "off": "#d62728"}
CONFIG = {"displaylogo": False, "responsive": True, "scrollZoom": False,
          "modeBarButtonsToRemove": ["select2d", "lasso2d"]}


def thin(t: np.ndarray, x: np.ndarray, tol: float) -> np.ndarray:
    """Indices of the samples to keep so that straight lines between them stay within tol of
    every sample (Douglas-Peucker in the vertical distance, worst segment first: holds collapse
    to their ends, onsets keep their samples), at most MAX_POINTS of them."""
    n = len(x)
    if n <= 2:
        return np.arange(n)
    y = np.where(np.isfinite(x), x, 0.0)

    def worst(a: int, b: int) -> tuple[float, int, int, int]:
        line = y[a] + (y[b] - y[a]) * (t[a:b + 1] - t[a]) / (t[b] - t[a])
        dev = np.abs(y[a:b + 1] - line)
        i = int(np.argmax(dev))
        return (-float(dev[i]), a, b, a + i)

    keep = [0, n - 1]
    heap = [worst(0, n - 1)]
    while heap and len(keep) < MAX_POINTS:
        dev, a, b, i = heapq.heappop(heap)
        if -dev <= tol:
            break
        keep.append(i)
        for lo, hi in ((a, i), (i, b)):
            if hi - lo >= 2:
                heapq.heappush(heap, worst(lo, hi))
    return np.unique(keep)


def shared_samples(t: np.ndarray, shapes: list[np.ndarray], v: YRange) -> np.ndarray:
    """The samples a panel keeps: the union of each of its traces' thinned samples and BACKBONE
    evenly spaced ones, the same for every trace of the panel, so that hovering at any time reads
    every trace at one true sample (none interpolated) and a long hold still answers a hover."""
    tol = THIN_TOL * (v.hi - v.lo)
    every = np.linspace(0, len(t) - 1, min(len(t), BACKBONE)).round().astype(int)
    return np.unique(np.concatenate([every, *(thin(t, x, tol) for x in shapes)]))


def _line(t: np.ndarray, x: np.ndarray, idx: np.ndarray, name: str, color: str, *, width: float = 1.4,
          dash: str | None = None, group: str | None = None, legend: bool = True) -> go.Scatter:
    """A line of x over t at the samples idx (float32: half the bytes, 7 digits)."""
    return go.Scatter(x=t[idx].astype(np.float32), y=x[idx].astype(np.float32), mode="lines", name=name,
                      line={"color": color, "width": width, "dash": dash}, legendgroup=group or name,
                      showlegend=legend, hovertemplate="%{y:.4g}")


class _Figure:
    """A stack of panels sharing time, with legend entries shown once per group."""

    def __init__(self, rows: int, titles: list[str], height: int, cols: int = 1) -> None:
        self.fig = make_subplots(rows=rows, cols=cols, shared_xaxes=True, vertical_spacing=0.045,
                                 horizontal_spacing=0.08, subplot_titles=titles)
        self.fig.update_layout(height=height, template="plotly_white", hovermode="x unified", hoverdistance=50,
                               margin={"l": 70, "r": 40, "t": 50, "b": 40}, font={"size": 12},
                               legend={"orientation": "h", "y": -0.06 * 900 / height, "x": 0})
        self.fig.update_annotations(font_size=12)
        self.rows = rows
        self.seen: set[str] = set()
        self.t0 = self.t1 = 0.0

    def add(self, trace: go.Scatter, row: int, col: int = 1) -> None:
        group = trace.legendgroup
        trace.showlegend = trace.showlegend is not False and group not in self.seen
        self.seen.add(group)
        self.fig.add_trace(trace, row=row, col=col)

    def panel(self, t: np.ndarray, v: YRange, label: str, row: int, col: int = 1,
              limits: tuple[float | None, float | None, str] | None = None,
              windows: tuple[tuple[float, float], ...] = ()) -> None:
        """The panel's range, its limit lines and its violated stretches."""
        self.t0, self.t1 = float(t[0]), float(t[-1])
        self.fig.update_yaxes(range=[v.lo, v.hi], title_text=label, row=row, col=col)
        if limits is not None:
            low, high, unit = limits
            for lim in (low, high):
                if lim is not None and np.isfinite(lim) and v.lo <= lim <= v.hi:
                    self.add(go.Scatter(x=[self.t0, self.t1], y=[lim, lim], mode="lines", name="limit",
                                        line={"color": COLORS["limit"], "dash": "dash", "width": 1},
                                        legendgroup="limit", hovertemplate=f"limit {limit_text(low, high, unit)}"),
                             row, col)
        if windows:  # one filled trace of rectangles: thousands of layout shapes would take minutes
            xs, ys = [], []
            for a, w in spans(windows, self.t0, self.t1, 1 / 400):
                xs += [a, a, a + w, a + w, a, None]
                ys += [v.lo, v.hi, v.hi, v.lo, v.lo, None]
            self.add(go.Scatter(x=xs, y=ys, mode="lines", fill="toself", fillcolor=COLORS["violated"],
                                line={"width": 0}, name="violated", legendgroup="violated", hoverinfo="skip"),
                     row, col)

    def off_scale(self, t: np.ndarray, x: np.ndarray, v: YRange, unit: str, row: int, col: int = 1,
                  color: str = COLORS["off"]) -> None:
        ex = excursions(t, x, v)
        if ex:
            ts, xs = np.array(ex).T
            self.add(go.Scatter(x=ts, y=np.clip(xs, v.lo, v.hi), mode="markers", name="off scale (value in hover)",
                                marker={"symbol": np.where(xs > v.hi, "triangle-up", "triangle-down"),
                                        "color": color, "size": 9}, customdata=xs, legendgroup="off",
                                hovertemplate=f"off scale: %{{customdata:.4g}} {unit}"), row, col)

    def done(self, title: str) -> go.Figure:
        self.fig.update_xaxes(showspikes=True, spikemode="across", spikethickness=1, spikedash="dot")
        self.fig.update_xaxes(title_text="t (s)", row=self.rows, col=1)
        self.fig.update_layout(title={"text": title, "x": 0.01, "font": {"size": 14}})
        return self.fig


def _broken(verification: Verification | None, names: tuple[str, ...]) -> tuple[tuple[float, float], ...]:
    if verification is None:
        return ()
    return tuple(w for c in verification.checks if c.name in names for w in c.windows)


def g_figure(plan: Plan, machine: Machine, verification: Verification | None = None) -> go.Figure:
    """G demanded and achieved per axis and |G|, and the error achieved minus demanded."""
    f = _Figure(5, [*(LABELS[a] for a in AXES), LABELS["|g|"],
                    f"error, achieved − demanded (g); grey: ±{ERROR_MIN_G:g} g"], 1100)
    t = plan.t
    mag, mag_ref = np.linalg.norm(plan.g, axis=1), np.linalg.norm(plan.g_ref, axis=1)
    series = [(plan.g[:, i], plan.g_ref[:, i], lim.min_g, lim.max_g, (f"{a}.range", f"{a}.onset"))
              for i, (a, lim) in enumerate(zip(AXES, machine.axes, strict=True))]
    series.append((mag, mag_ref, 1.0, None, ("g.magnitude",)))
    for row, (x, ref, low, high, names) in enumerate(series, start=1):
        v = view(np.concatenate([x, ref]), low, high, keep_limits=row == 4, min_span=G_MIN_SPAN, clip=None)
        idx = shared_samples(t, [ref, x], v)
        f.add(_line(t, ref, idx, "demanded", COLORS["demanded"], width=5), row)
        f.add(_line(t, x, idx, "achieved", COLORS["optimal"]), row)
        f.panel(t, v, "g", row, limits=(low, high, "g"), windows=_broken(verification, names))
    errs = {a: plan.g[:, i] - plan.g_ref[:, i] for i, a in enumerate(AXES)} | {"|g|": mag - mag_ref}
    v = view(np.concatenate(list(errs.values())), symmetric=True, min_span=2 * ERROR_MIN_G, clip=None)
    f.fig.add_hrect(y0=-ERROR_MIN_G, y1=ERROR_MIN_G, fillcolor="rgba(0,0,0,0.07)", line_width=0, layer="below",
                    row=5, col=1)
    idx = shared_samples(t, list(errs.values()), v)
    for (a, e), color in zip(errs.items(), ("#9467bd", "#2ca02c", "#1f77b4", "#333333"), strict=True):
        f.add(_line(t, e, idx, f"error {LABELS[a].split(' ')[0]}", color, width=1.2,
                    dash="dot" if a == "|g|" else None), 5)
    f.panel(t, v, "g", 5)
    return f.done(f"G in the cabin frame ({plan.method})")


JOINT_ROWS = (("psi_d", "arm", "speed"), ("psi_dd", "arm", "acceleration"), ("phi", "roll", "angle"),
              ("phi_dd", "roll", "acceleration"), ("theta", "pitch", "angle"), ("theta_dd", "pitch", "acceleration"))


PLAN_JOINT_ROWS = (*JOINT_ROWS[:3], ("phi_d", "roll", "rate"), *JOINT_ROWS[3:5], ("theta_d", "pitch", "rate"),
                   JOINT_ROWS[5])  # a plan's joints figure: the gimbals' rates too (as gimbal.png)


def _joint_limits(machine: Machine, joint: str, what: str) -> tuple[float | None, float | None, str]:
    j = getattr(machine, joint)
    if what == "speed":
        return (-j.max_speed if j.max_speed else None, j.max_speed, "rad/s")
    if what == "angle":
        return (j.min_angle, j.max_angle, "rad")
    if what == "rate":
        return (None, None, "rad/s")
    return (-j.max_acceleration, j.max_acceleration, "rad/s²")


def joints_figure(plan: Plan, machine: Machine, verification: Verification | None = None) -> go.Figure:
    """Arm speed and acceleration, roll and pitch angle, rate and acceleration, against their limits
    (rate limits always in view, the view cut at CLIP × the limit; the hover gives the value)."""
    f = _Figure(len(PLAN_JOINT_ROWS), [LABELS[c] for c, _, _ in PLAN_JOINT_ROWS], 1500)
    for row, (col, joint, what) in enumerate(PLAN_JOINT_ROWS, start=1):
        x = plan.column(col)
        low, high, unit = _joint_limits(machine, joint, what)
        rate = what in ("speed", "acceleration")  # a limited rate of change
        v = view(x, low, high, keep_limits=rate, clip=CLIP if rate else None)
        f.add(_line(plan.t, x, shared_samples(plan.t, [x], v), LABELS[col].rsplit(" (", 1)[0], COLORS["optimal"],
                    legend=False), row)
        names = (f"{joint}.{what}", f"{joint}.jerk") if what == "acceleration" else (f"{joint}.{what}",)
        f.panel(plan.t, v, unit, row, limits=(low, high, unit), windows=_broken(verification, names))
        f.off_scale(plan.t, x, v, unit, row)
    return f.done(f"Arm, roll ring and pitch cabin ({plan.method})")


def timeline_figure(plan: Plan, verification: Verification) -> go.Figure:
    """When each limit binds or breaks; every stretch drawn at least a few pixels wide."""
    checks = verification.checks
    fig = go.Figure()
    t0, t1 = float(plan.t[0]), float(plan.t[-1])
    for kind, color, attr in (("binding", "#ff7f0e", "binding_windows"), ("violated", "#d62728", "windows")):
        xs, ys, text = [], [], []
        for c in checks:
            for (a, b), (s, w) in zip(getattr(c, attr), spans(getattr(c, attr), t0, t1, 1 / 400), strict=True):
                xs += [s, s + w, None]
                ys += [c.name, c.name, None]
                text += [f"{c.name} {kind} {a:.3f}-{b:.3f} s"] * 2 + [None]
        fig.add_trace(go.Scatter(x=xs, y=ys, mode="lines+markers", name=kind, text=text, hoverinfo="text",
                                 line={"color": color, "width": 14}, marker={"symbol": "line-ns", "size": 14,
                                                                             "line": {"width": 3, "color": color}}))
    fig.update_yaxes(categoryorder="array", categoryarray=[c.name for c in checks][::-1], type="category",
                     range=[-0.5, len(checks) - 0.5])
    fig.update_xaxes(range=[t0, t1], title_text="t (s)")
    fig.update_layout(height=28 * len(checks) + 140, template="plotly_white", hovermode="closest", showlegend=True,
                      margin={"l": 140, "r": 20, "t": 50, "b": 40},
                      legend={"orientation": "h", "y": 1.02, "x": 1, "xanchor": "right", "yanchor": "bottom"},
                      title={"text": f"When limits bind (within 1 %) or break ({plan.method})", "x": 0.01})
    return fig


def compare_figure(plans: dict[str, Plan], machine: Machine) -> go.Figure:
    """Every plan over the demand (dashed, on top): G, |G| and |G − demanded|; the joints against
    their limits."""
    rows = 4 + len(JOINT_ROWS)
    titles = [*(LABELS[a] for a in (*AXES, "|g|")), *(LABELS[c] for c, _, _ in JOINT_ROWS)]
    f = _Figure(rows + 1, [*titles[:4], "|G − demanded| (g)", *titles[4:]], 1900)
    first = next(iter(plans.values()))
    if any(len(p.t) != len(first.t) for p in plans.values()):
        raise ValueError("the plans compared must share one output grid")
    colors = {m: COLORS.get(m, f"hsl({60 * k + 30},60%,45%)") for k, m in enumerate(plans)}
    t = first.t
    for i in range(4):
        get = (lambda p, i=i: p.g[:, i]) if i < 3 else (lambda p: np.linalg.norm(p.g, axis=1))  # noqa: E731
        ref = first.g_ref[:, i] if i < 3 else np.linalg.norm(first.g_ref, axis=1)
        v = view(np.concatenate([ref, *(get(p) for p in plans.values())]), min_span=G_MIN_SPAN, clip=None)
        idx = shared_samples(t, [ref, *(get(p) for p in plans.values())], v)
        for m, p in plans.items():
            f.add(_line(t, get(p), idx, m, colors[m]), i + 1)
        f.add(_line(t, ref, idx, "demanded", "#000000", width=1.5, dash="dash"), i + 1)
        f.panel(t, v, "g", i + 1)
    errs = {m: np.linalg.norm(p.g - p.g_ref, axis=1) for m, p in plans.items()}
    top = np.log10(2 * max(ERROR_MIN_G, *(float(e.max()) for e in errs.values())))
    v = YRange(np.log10(ERROR_FLOOR_G), top, False)  # log scale: 0.07 g beside 1.6 g
    shown = {m: np.maximum(e, ERROR_FLOOR_G) for m, e in errs.items()}
    idx = shared_samples(t, [np.log10(y) for y in shown.values()], v)  # thinned as drawn
    for m, y in shown.items():
        f.add(_line(t, y, idx, m, colors[m]), 5)
    f.fig.update_yaxes(type="log", range=[v.lo, v.hi], title_text="g (log)", row=5, col=1)
    for row, (col, joint, what) in enumerate(JOINT_ROWS, start=6):
        low, high, unit = _joint_limits(machine, joint, what)
        xs = {m: p.column(col) for m, p in plans.items()}
        rate = what != "angle"
        v = view(np.concatenate(list(xs.values())), low, high, keep_limits=rate, clip=CLIP if rate else None)
        idx = shared_samples(t, list(xs.values()), v)
        for m, x in xs.items():
            f.add(_line(t, x, idx, m, colors[m]), row)
            f.off_scale(t, x, v, unit, row, color=colors[m])
        f.panel(t, v, unit, row, limits=(low, high, unit))
    return f.done("Planners compared")


def plan_figures(plan: Plan, verification: Verification, machine: Machine) -> dict[str, go.Figure]:
    """The interactive figures of one plan, by the PNG figure they stand beside."""
    return {"g": g_figure(plan, machine, verification), "joints": joints_figure(plan, machine, verification),
            "timeline": timeline_figure(plan, verification)}


def divs(figures: dict[str, go.Figure]) -> dict[str, str]:
    """Each figure as an HTML <div>; plotly.js inlined once, in the first (no network: the page
    works offline)."""
    out = {}
    for k, (name, fig) in enumerate(figures.items()):
        out[name] = fig.to_html(full_html=False, include_plotlyjs=k == 0, config=CONFIG,
                                div_id=f"plot-{name}", default_width="100%")
    return out
