"""Diagnosis of a demand before planning: what no motion of the machine can produce, and when."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .machine import Machine
from .problem import Problem
from .verify import onset_rates, windows


@dataclass(frozen=True)
class Finding:
    """One infeasibility of the demand: what, on which axis, when (s), how far, what to change."""

    kind: str
    axis: str
    windows: tuple[tuple[float, float], ...]
    worst: float
    limit: float
    unit: str
    advice: str

    def as_dict(self) -> dict[str, object]:
        d = dict(self.__dict__)
        d["windows"] = [list(w) for w in self.windows]
        return d


def diagnose(problem: Problem) -> tuple[Finding, ...]:
    """Findings on the demand sampled at the output rate; empty when none is found."""
    m: Machine = problem.machine
    t = problem.demand.grid(problem.rate_hz)
    g = problem.demand.sample(t)
    out: list[Finding] = []
    mag = np.linalg.norm(g, axis=1)
    low = mag < 1.0 - 1e-9
    if low.any():
        out.append(Finding("hypogravity", "|g|", windows(t, low), float(mag.min()), 1.0, "g",
                           "|G| below 1 g cannot be produced by any motion: the arm alone sets |G| "
                           "and it is at least 1 g at rest; raise the demand to |G| >= 1 g there"))
    top = m.max_g_magnitude
    high = mag > top + 1e-9
    if high.any():
        out.append(Finding("magnitude", "|g|", windows(t, high), float(mag.max()), top, "g",
                           f"|G| above {top:.2f} g needs an arm speed above "
                           f"{m.arm.max_speed:g} rad/s; lower the peak"))
    for i, axis in enumerate(m.axes):
        x = g[:, i]
        for bad, worst, limit, side in ((x > axis.max_g + 1e-9, x.max(), axis.max_g, "above"),
                                        (x < axis.min_g - 1e-9, x.min(), axis.min_g, "below")):
            if bad.any():
                out.append(Finding("range", axis.name, windows(t, bad), float(worst), limit, "g",
                                   f"{axis.name} {side} the machine's range; keep it within "
                                   f"{axis.min_g:g} .. {axis.max_g:g} g"))
    if len(t) > 1:
        tr, rates = onset_rates(t, g)
        for i, axis in enumerate(m.axes):
            r = np.abs(rates[:, i])
            bad = r > axis.max_onset * (1 + 1e-9)
            if bad.any():
                out.append(Finding("onset", axis.name, windows(tr, bad), float(r.max()), axis.max_onset,
                                   "g/s", f"{axis.name} onset rate at most {axis.max_onset:g} g/s"))
    return tuple(out)
