"""Plain-text helpers shared by the reports: the width, time windows, tables and wrapping."""

from __future__ import annotations

import re
import textwrap

WIDTH = 100  # columns of the text tables that can grow with their contents


def fmt_windows(ws: tuple[tuple[float, float], ...], most: int = 3) -> str:
    """'12.30-12.85 s, 40.00-40.10 s (+2 more)'."""
    if not ws:
        return ""
    text = ", ".join(f"{a:.2f}-{b:.2f} s" for a, b in ws[:most])
    return text + (f" (+{len(ws) - most} more)" if len(ws) > most else "")


def table(header: list[str], rows: list[list[str]]) -> str:
    """Columns left-aligned to their widest cell, under a header and a rule."""
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    line = lambda r: "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()  # noqa: E731
    return "\n".join([line(header), line(["-" * w for w in widths]), *map(line, rows)])


def wrapped(text: str) -> str:
    """A long line (a verdict) wrapped to WIDTH columns, continued with an indent; a number stays
    on the line of its unit ("2.40 s", "±10 g")."""
    kept = re.sub(r"(\d) (?=(s|g|g/s|rad/s²|rad/s³|rad/s|rad)\b)", "\\1\u00a0", text)
    return textwrap.fill(kept, WIDTH, subsequent_indent="  ", break_on_hyphens=False).replace("\u00a0", " ")
