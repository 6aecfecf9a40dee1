"""What the trainee's vestibular system is given: the cabin's absolute angular velocity ω and
acceleration α in head (cabin) axes, and the cross-coupled part of α (the products of the arm's
rate with the roll and pitch rates: the Coriolis stimulus of turning the gimbals inside the
spinning arm, the main cause of disorientation and sickness in centrifuge training).

Per axis and in magnitude: peak, when, RMS, and the time above a detection threshold. Defaults:
2 °/s for angular velocity and 0.5 °/s² for angular acceleration, typical perception thresholds
of the semicircular canals quoted in aviation-medicine texts (for instance Benson's chapters on
spatial orientation in Ernsting's Aviation Medicine); both can be set per problem
(`[vestibular]` in the problem file). No model of the canals' dynamics is applied: the numbers are
the stimulus, not the percept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.plan import Plan
from ..model.problem import VestibularThresholds

Thresholds = VestibularThresholds


@dataclass(frozen=True)
class Measure:
    """One quantity over the plan: peak magnitude and when, RMS, time above the threshold."""

    name: str
    unit: str
    peak: float
    peak_time_s: float
    rms: float
    threshold: float
    time_above_s: float

    def as_dict(self) -> dict[str, object]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class Vestibular:
    measures: tuple[Measure, ...]
    thresholds: Thresholds

    def measure(self, name: str) -> Measure:
        return next(m for m in self.measures if m.name == name)

    def as_dict(self) -> dict[str, object]:
        return {"thresholds": dict(self.thresholds.__dict__), "frame": "cabin (head) axes",
                "measures": {m.name: m.as_dict() for m in self.measures}}


def _measure(name: str, unit: str, t: np.ndarray, v: np.ndarray, threshold: float) -> Measure:
    a = np.abs(v)
    i = int(np.argmax(a))
    dt = np.diff(t, append=t[-1]) if len(t) > 1 else np.zeros(1)
    return Measure(name, unit, float(a[i]), float(t[i]), float(np.sqrt(np.mean(v**2))), threshold,
                   float(dt[a > threshold].sum()))


def vestibular(plan: Plan, thresholds: Thresholds | None = None) -> Vestibular:
    """The vestibular load of a plan, from its joint columns."""
    th = thresholds or Thresholds()
    rate, acc = math.radians(th.rate_deg_per_s), math.radians(th.acceleration_deg_per_s2)
    motion = plan.motion
    out = []
    for key, unit, limit in (("omega", "rad/s", rate), ("alpha", "rad/s²", acc), ("coupled", "rad/s²", acc)):
        parts = [motion[f"{key}_{a}"] for a in "xyz"]
        for a, v in zip("xyz", parts, strict=True):
            out.append(_measure(f"{key}_{a}", unit, plan.t, v, limit))
        out.append(_measure(f"|{key}|", unit, plan.t, np.sqrt(sum(p * p for p in parts)), limit))
    return Vestibular(tuple(out), th)
