"""Diagnosis of a demand before planning: what no motion of the machine can produce, and when."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.kinematics import steady_arm_speed
from ..model.machine import Machine
from ..model.problem import Problem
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
        out.extend(arm_onsets(problem, t, g))
        out.extend(reversals(m, t, g))
    return tuple(out)


def sustained_onset(m: Machine, g_mag: np.ndarray) -> np.ndarray:
    """The |G| onset rate (g/s) the arm can sustain at level g_mag from the steady state:
    d|G|/dt = (Gx0/|G|)·2·d·ψ̇·ψ̈/g with ψ̈ at its limit, Gx0 = sqrt(|G|² − 1) (eq 5.1).
    It is 0 at 1 g: near 1 g the radial term cannot grow fast."""
    d, gr = m.arm_length_m, m.gravity_m_per_s2
    mag = np.maximum(np.asarray(g_mag, dtype=float), 1.0)
    psi_d = steady_arm_speed(mag, d, gr)
    return np.sqrt(mag**2 - 1.0) / mag * 2.0 * d * psi_d * m.arm.max_acceleration / gr


def _baseline_advice(m: Machine, level: float, demanded: float, target: float) -> str:
    """', or start from a baseline of at least L g' with the lowest L above level (0.1 g steps, below
    the onset's target) from which the arm sustains the demanded onset, or nothing where none would."""
    candidates = np.arange(np.floor(level * 10 + 1) / 10, target, 0.1)
    enough = candidates[sustained_onset(m, candidates) >= demanded]
    return f", or start from a baseline of at least {enough[0]:.1f} g" if enough.size else ""


def arm_onsets(problem: Problem, t: np.ndarray, g: np.ndarray) -> list[Finding]:
    """Onsets the arm cannot deliver from its current speed: where the arm motion that tracks |G|
    exactly (6.2, marched as in the analytic planner) needs more than its acceleration limit."""
    m = problem.machine
    _, psi_dd = problem.exact_arm  # on the grid t, of the demand g
    limit = m.arm.max_acceleration
    bad = np.abs(psi_dd) > limit * (1 + 1e-9)
    out = []
    mag = np.linalg.norm(g, axis=1)
    for a, b in windows(t, bad):
        sel = (t >= a) & (t <= b)
        i0 = int(np.flatnonzero(sel)[0])
        level = float(mag[max(i0 - 1, 0)])
        rate = float(sustained_onset(m, np.array([level]))[0])
        demanded = float(np.abs(np.gradient(mag, t)[sel]).max()) if len(t) > 1 else 0.0
        advice = (f"from {level:.2f} g the arm can sustain at most {rate:.2f} g/s of |G| onset; lower the "
                  f"onset rate there" + _baseline_advice(m, level, demanded, float(mag[sel].max())))
        out.append(Finding("arm-onset", "|g|", ((a, b),), float(np.abs(psi_dd[sel]).max()), limit,
                           "rad/s²", advice))
    return out


def reversals(m: Machine, t: np.ndarray, g: np.ndarray, level_g: float = 0.5) -> list[Finding]:
    """Gz sign changes: the cabin must swing the load through Gx or Gy, turning by the angle
    between the demanded directions before and after, which takes at least 2·sqrt(angle/α) with
    α the faster gimbal's acceleration limit (rest to rest, bang-bang)."""
    alpha = max(m.roll.max_acceleration, m.pitch.max_acceleration)
    out: list[Finding] = []
    if alpha <= 0:
        return out
    gz = g[:, 2]
    idx = np.flatnonzero(np.abs(gz) >= level_g)
    if idx.size == 0:
        return out
    runs = np.split(idx, np.flatnonzero(np.diff(np.sign(gz[idx])) != 0) + 1)  # runs of one sign
    for run_a, run_b in zip(runs[:-1], runs[1:], strict=True):
        # from where the load leaves one plateau (90 % of its peak) to where it reaches the next
        i = run_a[np.flatnonzero(np.abs(gz[run_a]) >= 0.9 * np.abs(gz[run_a]).max())[-1]]
        j = run_b[np.flatnonzero(np.abs(gz[run_b]) >= 0.9 * np.abs(gz[run_b]).max())[0]]
        u, v = g[i] / np.linalg.norm(g[i]), g[j] / np.linalg.norm(g[j])
        angle = float(np.arccos(np.clip(u @ v, -1.0, 1.0)))
        need = 2.0 * np.sqrt(angle / alpha)
        took = float(t[j] - t[i])
        if took < need:
            sign = "+ to -" if gz[i] > 0 else "- to +"
            out.append(Finding("gz-reversal", "gz", ((float(t[i]), float(t[j])),), took, need, "s",
                               f"Gz from {sign} needs the cabin to turn by {np.degrees(angle):.0f} deg: at "
                               f"least {need:.2f} s under the {alpha:g} rad/s² gimbal limit; the demand "
                               f"takes {took:.2f} s, so spread the change over at least {need:.2f} s"))
    return out
