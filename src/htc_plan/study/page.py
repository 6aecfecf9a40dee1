"""A study's report.html: one self-contained page (figures inline) with the table of plans."""

from __future__ import annotations

import base64
import html
from collections.abc import Sequence

from .table import columns, verdict_counts

Row = dict[str, object]


def _cell(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return html.escape("" if value is None else str(value))


def study_page(title: str, meta: dict[str, object], rows: Sequence[Row], figures: dict[str, bytes]) -> str:
    """The page: what was run, the counts by verdict, the figures, and a row per plan (each name
    links to the plan's folder)."""
    counts = verdict_counts(list(rows))
    cols = [c for c in columns(list(rows)) if c not in ("source", "resumed")]
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = []
    for r in rows:
        cells = [f'<td><a href="{html.escape(str(r["name"]))}/summary.json">{_cell(r["name"])}</a></td>'
                 if c == "name" else f"<td>{_cell(r.get(c))}</td>" for c in cols]
        cls = "ok" if r.get("verdict") == "ok" else "bad"
        body.append(f'<tr class="{cls}">{"".join(cells)}</tr>')
    images = "".join(
        f'<figure><img alt="{html.escape(alt)}" src="data:image/png;base64,{base64.b64encode(png).decode()}">'
        f"<figcaption>{html.escape(alt)}</figcaption></figure>" for alt, png in figures.items())
    facts = "".join(f"<li><b>{html.escape(str(k))}</b>: {_cell(v)}</li>" for k, v in meta.items()
                    if k != "bad_inputs")
    bad = meta.get("bad_inputs") or []
    if bad:
        facts += (f"<li><b>not planned, bad input ({len(bad)})</b>:<ul>"
                  + "".join(f"<li>{html.escape(str(b))}</li>" for b in bad) + "</ul></li>")
    summary = ", ".join(f"{n} {html.escape(v)}" for v, n in sorted(counts.items()))
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 1.5em; color: #222; }}
table {{ border-collapse: collapse; font-size: 12px; }}
td, th {{ border: 1px solid #ccc; padding: 2px 6px; text-align: left; }}
tr.bad td {{ background: #fff4e5; }}
img {{ max-width: 100%; }}
</style></head><body>
<h1>{html.escape(title)}</h1>
<p>{len(rows)} plans: {summary}.</p>
<ul>{facts}</ul>
{images}
<table><thead><tr>{head}</tr></thead><tbody>
{"".join(body)}
</tbody></table>
</body></html>
"""
