"""What each limit costs, as text: the ranked list of summary.json's `sensitivity` records."""

from __future__ import annotations

import math


def _pct(new: float, old: float) -> str:
    if not old or not math.isfinite(new):
        return "-"
    x = 100 * (new - old) / old
    return f"{x:+.1f} %" if abs(x) >= 0.1 else f"{x:+.2g} %"


NOT_PRICED = {"g.magnitude": "|G| >= 1 g is the arm's physics, not a machine setting",
              "roll.angle": "no machine key for a gimbal's angle range",
              "pitch.angle": "no machine key for a gimbal's angle range"}


def verb(record: dict) -> str:
    """'raise', or 'lower' for the bottom of a G range."""
    return "lower" if record["key"].endswith(".min_g") else "raise"


def sensitivity_line(r: dict) -> str:
    """'raise pitch.acceleration 8 → 8.8 rad/s²: max gz error 0.0757 → 0.0712 g (predicted
    0.0712); objective -8.5 % (predicted -9.0 %)'; re-solved values first where there are any."""
    head = f"{verb(r)} {r['key']} {r['value']:g} → {r['changed_value']:.4g} {r['unit']}"
    p, s = r.get("predicted"), r.get("resolved")
    j0, e0, axis = r["now_objective"], r["now_max_error_g"], r["now_max_error_axis"]
    if s is None and p is None:
        return f"{head}: no prediction ({r['multipliers']})"
    main = s or p
    error = f"max {main['max_error_axis']} error {e0:.3f} → {main['max_error_g']:.3f} g"
    if axis != main["max_error_axis"]:
        error = f"max error {e0:.3f} g on {axis} → {main['max_error_g']:.3f} g on {main['max_error_axis']}"
    objective = f"objective {_pct(main['objective'], j0)}"
    if s is not None and p is not None:
        error += f" (predicted {p['max_error_g']:.3f})"
        objective += f" (predicted {_pct(p['objective'], j0)})"
    note = ""
    if s is not None and not s["success"]:
        note = f" [the re-solve breaks a limit or did not converge: {s['status']}]"
    return f"{head}: {error}; {objective}{note}"


def sensitivity_text(records: list[dict], share: float = 0.1, binding: tuple[str, ...] = ()) -> str:
    """The ranked list (largest gain of the objective first), with a line saying where the
    numbers come from, and the binding limits (names in `binding`) that have no price, and why."""
    priced = {r["limit"] for r in records}
    rest = [f"{n} ({NOT_PRICED.get(n, 'no machine key')})" for n in binding if n not in priced]
    tail = f"\n  not priced: {'; '.join(rest)}" if rest else ""
    if not records:
        return "what each limit costs: no machine limit binds (a little more of one would not change the plan)" + tail
    sources = ", ".join(sorted({r["multipliers"] for r in records}))
    if any(r.get("resolved") for r in records):
        how = f"re-solved; in brackets predicted from the multipliers ({sources})"
    else:
        how = f"predicted from the multipliers ({sources}), not re-solved"
    lines = [f"what each limit costs: {100 * share:g} % more of each, ranked by the objective (the weighted",
             f"squared G error over time; {how}):"]
    lines += [f"  {sensitivity_line(r)}" for r in records]
    return "\n".join(lines) + tail
