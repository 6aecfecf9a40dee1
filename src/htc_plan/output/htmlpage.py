"""One self-contained HTML page (images and plotly.js embedded, no network) from a summary, PNG
figures and, optionally, interactive figures (on screen; the PNGs are what prints)."""

from __future__ import annotations

import base64
import html
import math

from ..checks.verify import BINDING_RTOL, bound_text
from .costs import verb
from .text import fmt_windows

STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; }
th { background: #f0f0f0; }
td.violated { background: #fdd; font-weight: bold; } td.binding { background: #ffe9c7; }
.verdict { font-size: 1.2em; padding: 0.5em 0.8em; display: inline-block; }
.ok { background: #dfd; } .bad { background: #fdd; }
img { max-width: 100%; border: 1px solid #ddd; margin: 0.5em 0; }
figure { margin: 1em 0; } figcaption { font-size: 0.9em; color: #444; }
.print-only { display: none; }
@media print { .interactive, .screen-note { display: none; } .print-only { display: block; }
  figure { break-inside: avoid; } }
"""
NOSCRIPT = "<noscript><style>.print-only { display: block; } .interactive { display: none; }</style></noscript>"
# The interactive figure that stands in for each PNG on screen (the PNG still prints).
TWIN = {"g": "g", "arm": "joints", "gimbal": "joints", "timeline": "timeline", "compare": "compare"}


def _num(x: object) -> str:
    if isinstance(x, float):
        return "-" if not math.isfinite(x) else f"{x:.4g}"
    return html.escape(str(x))


def _status(c: dict) -> str:
    return "violated" if c["violated"] else ("binding" if c["binding"] else "ok")


def limits_table(info: dict) -> str:
    rows = []
    for c in info["limits"]:
        st = _status(c)
        windows = fmt_windows(tuple(tuple(w) for w in c["windows"]))
        low, high = (math.inf * (1 if k == "high" else -1) if c[k] is None else c[k] for k in ("low", "high"))
        bound = html.escape(f"{bound_text(low, high)} {c['unit']}")  # summary.json holds an infinity as null
        rows.append(f"<tr><td>{html.escape(c['name'])}</td><td>{_num(c['peak'])}</td>"
                    f"<td>{_num(c['peak_time_s'])}</td><td>{bound}</td><td>{_num(c['margin'])}</td>"
                    f"<td>{_num(c.get('nearest_time_s', c['peak_time_s']))}</td>"
                    f"<td class='{st}'>{st}</td><td>{html.escape(windows)}</td></tr>")
    return ("<table id='limits'><tr><th>limit</th><th>peak</th><th>at s</th><th>limit</th><th>margin</th>"
            "<th>at s</th><th>status</th><th>violated during</th></tr>" + "".join(rows) + "</table>"
            f"<p>Peak: the value of largest magnitude reached; margin: the smallest distance to the limit. "
            f"A limit binds where the plan comes within {BINDING_RTOL:.0%} of it.</p>")


def tracking_table(info: dict) -> str:
    rows = "".join(f"<tr><td>{html.escape(axis)}</td><td>{_num(e['rms'])}</td><td>{_num(e['max'])}</td>"
                   f"<td>{_num(e['max_time_s'])}</td></tr>" for axis, e in info["tracking"].items())
    return ("<table id='tracking'><tr><th>error</th><th>rms g</th><th>max g</th><th>max at s</th></tr>"
            + rows + "</table>")


def compare_table(rows: list[dict]) -> str:
    axes = ("gx", "gy", "gz", "|g|")
    head = "".join(f"<th>{a} rms / max g</th>" for a in axes)
    body = "".join(
        f"<tr><td>{html.escape(r['method'])}</td>"
        + "".join(f"<td>{_num(r['tracking'][a]['rms'])} / {_num(r['tracking'][a]['max'])}</td>" for a in axes)
        + f"<td>{html.escape(', '.join(r['violated']) or 'none')}</td>"
        f"<td>{html.escape(', '.join(r['binding']) or 'none')}</td><td>{_num(r['run_time_s'])}</td></tr>"
        for r in rows)
    return (f"<table id='compare'><tr><th>method</th>{head}<th>violated</th><th>binding</th><th>time s</th></tr>"
            f"{body}</table>")


def vestibular_table(info: dict) -> str:
    """The cabin's angular rate and acceleration (head axes): peak, when, RMS, time above threshold."""
    v = info.get("vestibular") or {}
    names = {"|omega|": "angular rate", "|alpha|": "angular acceleration", "|coupled|": "cross-coupled acceleration"}
    deg = {"rad/s": "°/s", "rad/s²": "°/s²"}  # in the thresholds' units, as the vestibular literature gives them
    rows = "".join(f"<tr><td>{names[k]}</td><td>{_num(math.degrees(m['peak']))} {deg.get(m['unit'], m['unit'])}</td>"
                   f"<td>{_num(m['peak_time_s'])}</td><td>{_num(math.degrees(m['rms']))}</td>"
                   f"<td>{_num(m['time_above_s'])}</td></tr>"
                   for k, m in v.get("measures", {}).items() if k in names)
    th = v.get("thresholds", {})
    return ("<table id='vestibular'><tr><th>quantity</th><th>peak</th><th>at s</th><th>RMS</th>"
            f"<th>s above threshold</th></tr>{rows}</table><p>Thresholds: {_num(th.get('rate_deg_per_s', 0))} °/s, "
            f"{_num(th.get('acceleration_deg_per_s2', 0))} °/s² (typical canal perception thresholds).</p>")


def sensitivity_section(info: dict) -> str:
    """What each binding limit costs (summary.json's `sensitivity`, ranked): empty unless computed."""
    records = info.get("sensitivity")
    if records is None:
        return ""
    if not records:
        return "<h2>What each limit costs</h2><p>No limit binds.</p>"
    rows = []
    for r in records:
        p, s = r.get("predicted") or {}, r.get("resolved") or {}
        cells = [f"{html.escape(verb(r))} {html.escape(r['key'])}",
                 f"{_num(r['value'])} → {_num(r['changed_value'])} {html.escape(r['unit'])}",
                 f"{_num(r['now_max_error_g'])} ({html.escape(r['now_max_error_axis'])})",
                 _num(p.get("max_error_g", math.nan)), _num(s.get("max_error_g", math.nan)),
                 _num(r["now_objective"]), _num(p.get("objective", math.nan)), _num(s.get("objective", math.nan))]
        rows.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
    sources = html.escape(", ".join(sorted({r["multipliers"] for r in records})))
    return ("<h2>What each limit costs</h2><p>Each binding limit raised by 10 % (a G range's bottom "
            f"lowered), largest gain first. Predicted from the optimal plan's multipliers ({sources}): "
            "the objective by dJ/d(limit) integrated from the optimum over one sensitivity step, the "
            "largest error from the plan after that step; re-solved: the optimal planner run afresh on the "
            "changed machine. Objective in g²·s, errors in g.</p>"
            "<table id='sensitivity'><tr><th>change</th><th>limit</th><th>max error now</th>"
            "<th>predicted</th><th>re-solved</th><th>objective now</th><th>predicted</th>"
            "<th>re-solved</th></tr>" + "".join(rows) + "</table>")


def page(info: dict, figures: dict[str, bytes], compare_rows: list[dict] | None = None,
         interactive: dict[str, str] | None = None) -> str:
    """The report page: verdict, demand findings, deviations, limit and tracking tables, figures
    (interactive: HTML <div>s by name, shown on screen in place of their PNG twins, see TWIN)."""
    ok = info["success"]
    verdict = info.get("verdict") or (f"exit {info['exit_code']}: " + (
        "every limit holds and the demand is feasible" if ok
        else "the plan or the demand breaks a limit, or the solver failed"))
    findings = "".join(f"<li>{html.escape(f['kind'])} on {html.escape(f['axis'])}: "
                       f"{html.escape(f['advice'])} ({html.escape(fmt_windows(tuple(map(tuple, f['windows']))))})</li>"
                       for f in info["demand"]["findings"])
    devs = info.get("deviations", [])[:20]  # in time order
    dev_rows = "".join(f"<tr><td>{d['start_s']:.2f}-{d['end_s']:.2f}</td>"
                       f"<td>{_num(max(d['max_error'].values()))}</td>"
                       f"<td>{html.escape(d.get('cause') or ', '.join(d['limits']) or 'none')}</td></tr>"
                       for d in devs)
    solver = info.get("solver") or {}
    imgs = figures_html(info, figures, interactive or {}, compare_rows)
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>htc-plan report: {html.escape(info['name'])}</title><style>{STYLE}</style>{NOSCRIPT}</head><body>",
        f"<h1>{html.escape(info['name'])}</h1>",
        f"<p>Problem {html.escape(str(info['problem']))}, machine {html.escape(info['machine'])}, method "
        f"{html.escape(info['method'])}, {info['demand']['samples']} samples at {_num(info['rate_hz'])} Hz"
        + (f", seat reclined {_num(info['demand']['seat_back_deg'])}°" if info["demand"].get("seat_back_deg") else "")
        + ".</p>",
        f"<p class='verdict {'ok' if ok else 'bad'}' id='verdict'>{html.escape(verdict[:1].upper() + verdict[1:])}."
        "</p>",
        f"<p>Solver: {html.escape(str(solver.get('status', '')))}: {html.escape(str(solver.get('message', '')))}"
        + (f"; {solver.get('iterations', 0)} iterations" if info["method"] == "optimal" else "")
        + f"; run time {_num(info['run_time_s'])} s.</p>",
        "<h2>Demand</h2>",
        f"<ul>{findings}</ul>" if findings else "<p>No infeasibility found in the demand.</p>",
    ]
    if compare_rows:
        parts += ["<h2>Planners compared</h2>", compare_table(compare_rows)]
    parts += ["<h2>Limits</h2>", limits_table(info), sensitivity_section(info),
              "<h2>Tracking</h2>", tracking_table(info)]
    if dev_rows:
        parts += ["<h2>Where the plan departs from the demand</h2>",
                  "<table id='deviations'><tr><th>s</th><th>max error g</th><th>because</th></tr>"
                  f"{dev_rows}</table>"]
    parts += ["<h2>What the trainee feels</h2>", vestibular_table(info)]
    parts += ["<h2>Figures</h2>", imgs, "</body></html>"]
    return "\n".join(parts)


TITLES = {"g": "G demanded and achieved, and the error", "arm": "Arm", "gimbal": "Roll ring and pitch cabin",
          "joints": "Arm, roll ring and pitch cabin", "body": "What the trainee feels",
          "timeline": "When limits bind or break", "compare": "Planners compared"}


def _limit(info: dict, name: str) -> dict | None:
    return next((c for c in info["limits"] if c["name"] == name), None)


def _limit_words(info: dict, names: tuple[str, ...]) -> str:
    """'arm.acceleration ±2.82 rad/s² (binding, peak 2.8 at 22.10 s)', ..."""
    out = []
    for n in names:
        c = _limit(info, n)
        if c is None:
            continue
        bound = f"±{_num(c['high'])}" if c["low"] == -c["high"] else f"{_num(c['low'])} .. {_num(c['high'])}"
        out.append(f"{n} {bound} {c['unit']} ({_status(c)}, peak {_num(c['peak'])} at {_num(c['peak_time_s'])} s)")
    return "; ".join(out)


def figure_alt(name: str, info: dict, compare_rows: list[dict] | None = None) -> str:
    """What a figure shows, in words, with its numbers: the alt text of its image."""
    method = info["method"]
    if name == "g":
        axis, e = max(info["tracking"].items(), key=lambda kv: kv[1]["max"])
        return (f"G demanded (grey band) and achieved (blue) on Gx, Gy, Gz and |G| for the {method} plan, and "
                f"the error achieved minus demanded on a scale of at least ±0.05 g: the largest error is "
                f"{_num(e['max'])} g on {axis} at {_num(e['max_time_s'])} s.")
    if name == "arm":
        return (f"Arm speed and acceleration of the {method} plan against their limits: "
                + _limit_words(info, ("arm.speed", "arm.acceleration")) + ".")
    if name == "gimbal":
        return (f"Roll and pitch angle, rate and acceleration of the {method} plan against their limits: "
                + _limit_words(info, ("roll.acceleration", "pitch.acceleration")) + ".")
    if name == "body":
        m = (info.get("vestibular") or {}).get("measures", {}).get("|coupled|", {})
        peak = f"; the cross-coupled part peaks at {_num(m['peak'])} {m['unit']} at {_num(m['peak_time_s'])} s" \
            if m else ""
        return (f"G along the body at each cabin point and the cabin's angular rate, angular acceleration and "
                f"its cross-coupled part in head axes, {method} plan{peak}.")
    if name == "timeline":
        broken = [c["name"] for c in info["limits"] if c["violated"]]
        binding = [c["name"] for c in info["limits"] if c["binding"] and not c["violated"]]
        return (f"When each limit binds or breaks over the {method} plan: violated: {', '.join(broken) or 'none'}; "
                f"binding: {', '.join(binding) or 'none'}.")
    if name == "compare" and compare_rows:
        errs = ", ".join(f"{r['method']} {_num(r['tracking']['|g|']['max'])} g" for r in compare_rows)
        return (f"Every planner against the demand (dashed): G per axis, |G| and the size of the G error, and "
                f"the arm, roll and pitch motion against their limits; largest |G| error: {errs}.")
    return TITLES.get(name, name)


def figures_html(info: dict, figures: dict[str, bytes], interactive: dict[str, str],
                 compare_rows: list[dict] | None = None) -> str:
    """Each PNG under its title with an alt text that says what it shows; where it has an
    interactive twin, the twin on screen (once) and the PNG for print."""
    parts, placed = [], set()
    if interactive:
        parts.append("<p class='screen-note'>Drag to zoom into a stretch (double-click to zoom out), hover to "
                     "read the values. The printed page shows the same figures as images.</p>")
    for name, png in figures.items():
        twin = TWIN.get(name) if TWIN.get(name) in interactive else None
        if twin is not None and twin not in placed:
            placed.add(twin)
            parts.append(f"<figure class='interactive' id='interactive-{twin}'>{interactive[twin]}"
                         f"<figcaption>{html.escape(TITLES[twin])} (interactive)</figcaption></figure>")
        alt = figure_alt(name, info, compare_rows)
        parts.append(f"<figure class='png{' print-only' if twin else ''}' id='figure-{name}'>"
                     f"<figcaption><h3>{html.escape(TITLES.get(name, name))}</h3></figcaption>"
                     f"<img alt='{html.escape(alt, quote=True)}' "
                     f"src='data:image/png;base64,{base64.b64encode(png).decode()}'></figure>")
    return "".join(parts)
