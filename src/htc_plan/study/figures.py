"""A study's figures (PNG): the batch's errors, the envelope's heatmaps, the what-if curves."""

from __future__ import annotations

import io
import math
from collections.abc import Sequence

import numpy as np

from .envelope import NATO_LEVEL_G, NATO_ONSET_G_PER_S

Row = dict[str, object]
ERROR = "max_error_g_magnitude_g"
VERDICT_COLOURS = {"ok": "#2a9d4b", "infeasible": "#e9a23b", "violated": "#d62728", "solver failed": "#9467bd",
                   "timed out": "#8c564b", "error": "#444444"}
# one colour per cause in every figure (no green: green is "flies"); task failures grey
CAUSES = {"gx.onset": "#e9a23b", "gy.onset": "#f4c27a", "gz.onset": "#b8641d", "gx.range": "#1f77b4",
          "gy.range": "#6fa8dc", "gz.range": "#0b3d6b", "|g|.arm-onset": "#d62728", "|g|.magnitude": "#9467bd",
          "|g|.hypogravity": "#e377c2", "gz.gz-reversal": "#8c564b"}
SPARE = ["#17becf", "#bcbd22", "#ff9896", "#c5b0d5", "#c49c94", "#9edae5"]
FAILED = {"error": "#555555", "timed out": "#999999", "solver failed": "#bbbbbb"}


def _worst(row: Row) -> float:
    """The largest G error of any axis (g); NaN when the task made no plan."""
    values = [row.get(k) for k in ("max_error_gx_g", "max_error_gy_g", "max_error_gz_g", ERROR)]
    values = [float(v) for v in values if isinstance(v, int | float)]
    return max(values) if values else math.nan


def _png(fig) -> bytes:  # noqa: ANN001
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def _pyplot():  # noqa: ANN202
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def batch_figure(rows: Sequence[Row]) -> bytes:
    """Largest G error (any axis) per plan, coloured by verdict; log scale; sorted."""
    plt = _pyplot()
    order = sorted(rows, key=lambda r: (np.nan_to_num(_worst(r), nan=np.inf)))
    errors = [max(_worst(r), 1e-6) if not math.isnan(_worst(r)) else np.nan for r in order]
    colours = [VERDICT_COLOURS.get(str(r.get("verdict")), "#444444") for r in order]
    fig, ax = plt.subplots(figsize=(9, max(2.5, min(0.22 * len(order) + 1, 12))))
    if len(order) <= 60:
        y = np.arange(len(order))
        ax.barh(y, np.nan_to_num(errors, nan=0.0), color=colours)
        ax.set_yticks(y, [str(r.get("name")) for r in order], fontsize=7)
        ax.set_xscale("log")
        ax.set_xlabel("largest G error of any axis (g, log scale)")
    else:
        ax.scatter([float(r.get("planning_time_s") or 0) for r in order], np.nan_to_num(errors, nan=1e-6),
                   c=colours, s=10)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("planning time (s)")
        ax.set_ylabel("largest G error of any axis (g)")
    for verdict, colour in VERDICT_COLOURS.items():
        n = sum(1 for r in rows if r.get("verdict") == verdict)
        if n:
            ax.plot([], [], "s", color=colour, label=f"{verdict} ({n})")
    ax.legend(loc="lower right", fontsize=8, framealpha=0.9)
    ax.set_title(f"{len(rows)} plans: largest G error, by verdict")
    ax.grid(True, which="both", axis="x", alpha=0.3)
    return _png(fig)


def envelope_figure(rows: Sequence[Row], axis: str) -> bytes:
    """Two heatmaps over level x onset rate: what stops the demand (or "tracked") and the largest
    G error; the NATO point (9 g sustained at 3 g/s) marked on the Gz and |G| panels."""
    plt = _pyplot()
    cells = [r for r in rows if r.get("axis") == axis]
    levels = sorted({float(r["level_g"]) for r in cells})
    onsets = sorted({float(r["onset_g_per_s"]) for r in cells})
    err = np.full((len(levels), len(onsets)), np.nan)
    cause = np.full((len(levels), len(onsets)), -1)
    names: list[str] = []
    for r in cells:
        i, j = levels.index(float(r["level_g"])), onsets.index(float(r["onset_g_per_s"]))
        verdict = str(r.get("verdict"))
        label = "tracked" if verdict == "ok" else verdict if verdict in FAILED else \
            str(r.get("stopped_by") or verdict)
        if verdict not in FAILED:  # a task that failed has no error to show
            err[i, j] = _worst(r)
        if label not in names:
            names.append(label)
        cause[i, j] = names.index(label)
    fig, (left, right) = plt.subplots(1, 2, figsize=(13, 0.32 * len(levels) + 2.5))
    spare = iter(SPARE * (1 + len(names)))
    colours = [VERDICT_COLOURS["ok"] if n == "tracked" else CAUSES.get(n) or FAILED.get(n) or next(spare)
               for n in names]
    from matplotlib.colors import ListedColormap, LogNorm

    shown = np.ma.masked_less(cause, 0)
    left.imshow(shown, cmap=ListedColormap(colours), vmin=-0.5, vmax=len(names) - 0.5, origin="lower",
                aspect="auto")
    for k, n in enumerate(names):
        text = "flies (every limit kept)" if n == "tracked" else f"task {n} (no result)" if n in FAILED else n
        left.plot([], [], "s", color=colours[k], label=text)
    left.set_title(f"{axis}: does the machine fly it, or what stops it")
    positive = err[np.isfinite(err) & (err > 0)]
    norm = LogNorm(vmin=max(positive.min(), 1e-4), vmax=max(positive.max(), 1e-3)) if positive.size else None
    image = right.imshow(np.where(err > 0, err, np.nan), norm=norm, cmap="viridis", origin="lower", aspect="auto")
    fig.colorbar(image, ax=right, label="largest G error (g, log scale)")
    if err.size <= 400:  # small grids: the numbers too
        for (i, j), value in np.ndenumerate(err):
            if np.isfinite(value):
                right.text(j, i, f"{value:.2g}", ha="center", va="center", fontsize=6,
                           color="white" if norm is None or norm(value) < 0.6 else "black")
    right.set_title(f"{axis}: largest G error of the plan")
    for ax in (left, right):
        ax.set_xticks(range(len(onsets)), [f"{v:g}" for v in onsets], fontsize=7)
        ax.set_yticks(range(len(levels)), [f"{v:g}" for v in levels], fontsize=7)
        ax.set_xlabel("onset rate (g/s)")
        ax.set_ylabel(f"{'|G|' if axis == 'g' else axis.capitalize()} level (g)")
        if axis in ("gz", "g") and NATO_LEVEL_G in levels and NATO_ONSET_G_PER_S in onsets:
            ax.plot(onsets.index(NATO_ONSET_G_PER_S), levels.index(NATO_LEVEL_G), marker="o", markerfacecolor="none",
                    markeredgecolor="white", markeredgewidth=2, markersize=22, linestyle="none",
                    label="NATO: 9 g at 3 g/s")  # a ring: the cell's number stays readable
    left.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, title="what stops it")
    fig.tight_layout()
    return _png(fig)


def whatif_figure(rows: Sequence[Row], keys: Sequence[str], base: dict[str, float] | None = None) -> bytes:
    """Largest G error against each varied machine value, one line per problem (o: the plan
    succeeded, x: not); the unvaried machine's value as a dashed line where given."""
    from ..model.variants import machine_keys

    plt = _pyplot()
    units = machine_keys()
    fig, axes = plt.subplots(len(keys), 1, figsize=(10, 4.6 * len(keys)), squeeze=False)
    axes = axes.T
    base_names = sorted({str(r["name"]).split("@")[0] for r in rows})
    palette = plt.get_cmap("tab20")
    styles = ["-", "--", ":", "-."]
    for ax, key in zip(axes[0], keys, strict=True):
        others = [k for k in keys if k != key]
        line_no = 0
        for name in base_names:
            groups: dict[tuple, list[Row]] = {}
            for r in rows:
                if str(r["name"]).split("@")[0] == name:
                    groups.setdefault(tuple(r.get(k) for k in others), []).append(r)
            for fixed, group in groups.items():
                group.sort(key=lambda r: float(r[key]))
                x = [float(r[key]) for r in group]
                colour, style = palette(line_no % 20), styles[(line_no // 20) % len(styles)]
                line_no += 1
                pairs = ", ".join(f"{k}={v:g}" for k, v in zip(others, fixed, strict=True))
                label = name + (f" ({pairs})" if others else "")
                ax.plot(x, [_worst(r) for r in group], style, color=colour, alpha=0.85, label=label)
                for r, xv in zip(group, x, strict=True):
                    ax.plot(xv, _worst(r), "o" if r.get("verdict") == "ok" else "x", color=colour, markersize=5)
        if base and key in base:
            ax.axvline(base[key], color="black", linestyle="--", linewidth=1, label=f"the machine's own {key}")
        ax.set_yscale("log")
        ax.set_xlabel(f"{key} ({units.get(key, '')})")
        ax.set_ylabel("largest G error of any axis (g, log scale)")
        ax.set_title(f"what if: {key}\n(o: the plan succeeds, x: it does not)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7)  # each panel its own lines
    fig.tight_layout()
    return _png(fig)
