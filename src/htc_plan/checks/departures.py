"""Where a plan departs from its demand, in time order, and why: a limit that binds or breaks
there, the demand itself (a finding of diagnose), or the machine's geometry near 1 g."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.machine import AXES, Machine
from ..model.plan import Plan
from .diagnose import Finding
from .verify import Verification, between_times, deviations

TANGENTIAL_SHARE = 0.5  # the arm's tangential load carries at least half of the horizontal load
LOW_G = 1.5  # "near 1 g": below it the horizontal load sqrt(|G|² − 1) is under 1.12 g and G's tilt
# atan(sqrt(|G|² − 1)) turns by more than 0.6 rad per g of |G| (1/(|G|·sqrt(|G|² − 1)))
GEOMETRY_PAD_S = 0.25  # the effect is looked for this close to a departure


@dataclass(frozen=True)
class Cause:
    """One reason for a departure: kind "limit", "demand", "geometry" or "stop"; name (a limit's
    name, a finding's kind and axis, the geometric effect, or "stop"); detail in words."""

    kind: str
    name: str
    detail: str

    def as_dict(self) -> dict[str, str]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class Departure:
    """A stretch where the plan departs from the demand by more than a threshold (g, s): its
    largest error per axis, the axis and time of the worst, the limits binding or broken there,
    and every cause found."""

    start_s: float
    end_s: float
    max_error: dict[str, float]
    worst_axis: str
    worst_time_s: float
    limits: tuple[str, ...]
    causes: tuple[Cause, ...]

    def as_dict(self) -> dict[str, object]:
        """The keys of summary.json's deviations (start_s, end_s, max_error, limits) and more."""
        return {"start_s": self.start_s, "end_s": self.end_s, "max_error": self.max_error,
                "limits": list(self.limits), "worst_axis": self.worst_axis, "worst_time_s": self.worst_time_s,
                "causes": [c.as_dict() for c in self.causes], "cause": self.cause_text()}

    def cause_text(self) -> str:
        """The causes in one line: a stop under way, the demand's findings, the limits broken or
        binding, geometry."""
        demand = [c.name for c in self.causes if c.kind == "demand"]
        broken = [c.name for c in self.causes if c.kind == "limit" and c.detail.startswith(f"{c.name} breaks")]
        binding = [c.name for c in self.causes if c.kind == "limit" and c.name not in broken]
        parts = [c.detail for c in self.causes if c.kind == "stop"] \
            + ([f"the demand is infeasible there ({', '.join(demand)})"] if demand else []) \
            + ([f"broken: {', '.join(broken)}"] if broken else []) \
            + ([f"binding: {', '.join(binding)}"] if binding else []) \
            + [c.detail for c in self.causes if c.kind == "geometry"]
        return "; ".join(parts) or "no limit binds there and no cause was found"


def low_g_tangential(plan: Plan, machine: Machine, sel: np.ndarray | slice, error_g: float,
                     inside: np.ndarray | None = None) -> Cause | None:
    """The geometric effect near 1 g: the horizontal load is sqrt(|G|² − 1) (g), the radial part
    d·ψ̇²/g grows only as the arm's speed squared, so from low speed the arm raises |G| mostly by
    accelerating, and its tangential load d·ψ̈/g tilts G in the arm frame by up to
    atan(sqrt(|G|² − 1)) within a small change of |G|, faster than the gimbals turn the cabin.
    Found where that tangential load carries at least TANGENTIAL_SHARE of the horizontal load
    and is at least half the departure's error (named at its largest, within inside where it is
    found there: the departure itself, sel (a mask or a slice of the samples) being the departure
    and a margin around it; inside is a mask of sel's samples)."""
    d, g = machine.arm_length_m, machine.gravity_m_per_s2
    tangential = np.abs(d * plan.column("psi_dd")[sel] / g)
    radial = d * plan.column("psi_d")[sel] ** 2 / g
    horizontal = np.hypot(tangential, radial)
    share = np.divide(tangential, horizontal, out=np.zeros_like(tangential), where=horizontal > 1e-9)
    low = np.hypot(horizontal, 1.0) <= LOW_G
    hit = low & (share >= TANGENTIAL_SHARE) & (tangential >= 0.5 * error_g)
    if not hit.any():
        return None
    if inside is not None and (hit & inside).any():
        hit &= inside
    i = int(np.flatnonzero(hit)[np.argmax(tangential[hit])])
    t, mag = plan.t[sel][i], float(np.hypot(horizontal[i], 1.0))
    return Cause("geometry", "low-g arm acceleration",
                 f"machine geometry: near 1 g the arm raises |G| mostly by accelerating, and its tangential "
                 f"load d·ψ̈/g ({tangential[i]:.2f} g at {t:.2f} s, |G| {mag:.2f} g) tilts G faster than the "
                 "gimbals turn the cabin")


def departures(plan: Plan, verification: Verification, machine: Machine, findings: tuple[Finding, ...] = (),
               threshold_g: float = 0.05, pad_s: float = 0.5, stops: tuple[tuple[float, str], ...] = ()
               ) -> tuple[Departure, ...]:
    """Every stretch where the plan departs from its demand by more than threshold_g, in time
    order, with its causes: a stop to rest under way in it (stops: when each began, s, and why;
    the live follower's), the limits binding or broken within pad_s, the demand's findings
    overlapping it (within pad_s), and the low-g geometric effect (low_g_tangential)."""
    out = []
    err = plan.g - plan.g_ref
    mag = np.linalg.norm(plan.g, axis=1) - np.linalg.norm(plan.g_ref, axis=1)
    for dev in deviations(plan, verification, threshold_g, pad_s):
        a, b = dev.start_s, dev.end_s
        sel = between_times(plan.t, a, b)
        worst_axis = max(dev.max_error, key=dev.max_error.get)  # type: ignore[arg-type]
        column = np.abs(mag[sel]) if worst_axis == "|g|" else np.abs(err[sel, AXES.index(worst_axis)])
        worst_t = float(plan.t[sel][int(np.argmax(column))])
        causes: list[Cause] = [Cause("stop", "stop", f"the motion is being brought to rest from {t:.2f} s ({why})")
                               for t, why in stops[:1] if t <= b]
        for f in findings:
            if any(w0 <= b + pad_s and w1 >= a - pad_s for w0, w1 in f.windows):
                causes.append(Cause("demand", f"{f.kind} on {f.axis}",
                                    f"the demand: {f.kind} on {f.axis} (worst {f.worst:.4g} {f.unit} against "
                                    f"{f.limit:.4g} {f.unit})"))
        for name in dev.limits:
            c = verification.check(name)
            state = "breaks" if c.violated else "binds"
            causes.append(Cause("limit", name, f"{name} {state} ({c.bound_text()} {c.unit})"))
        padded = between_times(plan.t, a - GEOMETRY_PAD_S, b + GEOMETRY_PAD_S)
        inside = np.zeros(padded.stop - padded.start, dtype=bool)
        inside[sel.start - padded.start: sel.stop - padded.start] = True
        geometry = low_g_tangential(plan, machine, padded, max(dev.max_error.values()), inside)
        if geometry is not None:
            causes.append(geometry)
        out.append(Departure(a, b, dev.max_error, worst_axis, worst_t, dev.limits, tuple(causes)))
    return tuple(out)

