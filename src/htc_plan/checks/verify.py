"""verify(plan, machine): recompute G by the forward kinematics on the plan's own grid and check
every named limit of the machine, plus the tracking error against the demand."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.machine import AXES, Machine
from ..model.plan import JOINT_COLUMNS, Plan, achieved_g

# A limit binds where the plan comes within 1 % of its bound (at least 0.01 of the limit's unit):
# one rule for every limit. Not tighter: where the optimal planner re-solves with a limit
# tightened (by 0.5 % a round) the plan rides the tightened limit, just inside the machine's.
BINDING_RTOL = 0.01


@dataclass(frozen=True)
class LimitCheck:
    """One named limit on the plan's grid. Values in the limit's unit; times in s.

    peak: the value of largest magnitude reached (signed), at peak_time_s; margin: the smallest
    distance to the nearer bound (negative where broken), reached with the value nearest at
    nearest_time_s; binding where the margin is within binding_tolerance (one rule for every
    limit: BINDING_RTOL of the bound, at least BINDING_RTOL of the unit)."""

    name: str
    unit: str
    low: float
    high: float
    peak: float
    peak_time_s: float
    margin: float
    binding: bool
    violated: bool
    windows: tuple[tuple[float, float], ...]
    binding_windows: tuple[tuple[float, float], ...] = ()
    nearest: float = float("nan")
    nearest_time_s: float = float("nan")
    binding_tolerance: float = float("nan")

    def bound_text(self) -> str:
        """The limit in words: '±8', '>= 1', '-3 .. 16' (in the unit)."""
        return bound_text(self.low, self.high)

    def as_dict(self) -> dict[str, object]:
        d = dict(self.__dict__)
        d["windows"] = [list(w) for w in self.windows]
        d["binding_windows"] = [list(w) for w in self.binding_windows]
        return d


@dataclass(frozen=True)
class TrackingError:
    """Achieved minus demanded G on one axis (or |G|): RMS, largest magnitude and when (g, s)."""

    axis: str
    rms: float
    max: float
    max_time_s: float

    def as_dict(self) -> dict[str, object]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class Verification:
    """Every limit check and the tracking errors of one plan."""

    checks: tuple[LimitCheck, ...]
    tracking: tuple[TrackingError, ...]

    @property
    def ok(self) -> bool:
        return not any(c.violated for c in self.checks)

    @property
    def violated(self) -> tuple[LimitCheck, ...]:
        return tuple(c for c in self.checks if c.violated)

    @property
    def binding(self) -> tuple[LimitCheck, ...]:
        return tuple(c for c in self.checks if c.binding)

    def check(self, name: str) -> LimitCheck:
        return next(c for c in self.checks if c.name == name)

    def error(self, axis: str) -> TrackingError:
        return next(e for e in self.tracking if e.axis == axis)


def bound_text(low: float, high: float) -> str:
    """A limit's range in words: '±8', '>= 1', '<= 0', '-3 .. 16'."""
    if np.isinf(high) and not np.isinf(low):
        return f">= {low:g}"
    if np.isinf(low) and not np.isinf(high):
        return f"<= {high:g}"
    return f"±{high:g}" if low == -high else f"{low:g} .. {high:g}"


def windows(t: np.ndarray, mask: np.ndarray) -> tuple[tuple[float, float], ...]:
    """Time windows (start, end) of the runs where mask is true."""
    if not mask.any():
        return ()
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return tuple((float(t[a]), float(t[b])) for a, b in zip(starts, ends, strict=True))


def between_times(t: np.ndarray, a: float, b: float) -> slice:
    """The samples with a <= t <= b, as a slice of increasing times t (a plan's): the mask
    (t >= a) & (t <= b) without a pass over every sample."""
    return slice(int(np.searchsorted(t, a, "left")), int(np.searchsorted(t, b, "right")))


def check_range(
    name: str, unit: str, t: np.ndarray, x: np.ndarray, low: float, high: float, can_bind: bool = True,
    costs: np.ndarray | None = None,
) -> LimitCheck:
    """Check low <= x <= high on every sample. Broken beyond round-off (1e-9 of the bound);
    binding where the margin to the nearer bound is at most BINDING_RTOL·max(|bound|, 1), and,
    where costs is given, only on the samples it marks: those where the bound holds the plan away
    from what was asked (a limit the plan merely rests against costs nothing)."""
    upper = high - x <= x - low
    margins = np.where(upper, high - x, x - low)
    bound = np.where(upper, high, low)
    fallback = max([abs(b) for b in (low, high) if np.isfinite(b)] + [1.0])
    finite = np.isfinite(bound) & (bound != 0)
    scale = np.maximum(np.where(finite, np.abs(np.where(finite, bound, 1.0)), fallback), 1.0)
    broken = margins < -1e-9 * scale
    near = ~broken & (margins <= BINDING_RTOL * scale) if can_bind else np.zeros_like(broken)
    if costs is not None:
        near &= costs
    i, j = int(np.argmin(margins)), int(np.argmax(np.abs(x)))
    binds = bool(near[i]) if costs is None else bool(near.any())
    return LimitCheck(name, unit, float(low), float(high), float(x[j]), float(t[j]), float(margins[i]),
                      binds, bool(broken.any()), windows(t, broken), windows(t, near),
                      float(x[i]), float(t[i]), float(BINDING_RTOL * scale[i]) if can_bind else float("nan"))


def onset_rates(t: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rates of change (per s: g/s for G, rad/s³ for accelerations) between consecutive samples,
    stamped at each interval's end."""
    return t[1:], np.diff(g, axis=0) / np.diff(t)[:, None]


CHAINS = {"arm": ("psi", "psi_d", "psi_dd"), "roll": ("phi", "phi_d", "phi_dd"),
          "pitch": ("theta", "theta_d", "theta_dd")}
CONSISTENCY_RTOL = 1e-7  # round-off allowed, relative to the values compared


def second_difference(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The second difference of x on a possibly uneven grid, at each interior sample (ends: 0)."""
    out = np.zeros_like(x)
    if len(t) > 2:
        h0, h1 = t[1:-1] - t[:-2], t[2:] - t[1:-1]
        out[1:-1] = 2 * ((x[2:] - x[1:-1]) / h1 - (x[1:-1] - x[:-2]) / h0) / (h0 + h1)
    return out


def _larger(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.where(np.abs(b) > np.abs(a), b, a)


def from_angle(t: np.ndarray, angle: np.ndarray, acc: np.ndarray, q: float) -> np.ndarray:
    """The acceleration the angle column itself shows (its second difference), less the noise the
    file's rounding q of the angle can make of it (4·q/dt²): the column's value where the two agree
    within that."""
    dt = float(np.min(np.diff(t))) if len(t) > 1 else 1.0
    noise = 4 * q / dt**2
    seen = second_difference(t, angle)
    beyond = np.maximum(np.abs(seen - acc) - noise, 0.0)
    out = acc + np.sign(seen - acc) * beyond
    out[[0, -1]] = acc[[0, -1]]  # no second difference at the ends
    return out


def consistency(name: str, t: np.ndarray, angle: np.ndarray, rate: np.ndarray, acc: np.ndarray,
                max_jerk: float | None, rounding: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> LimitCheck:
    """Whether a joint's angle, rate and acceleration columns describe one motion, step by step:
    the angle's mean rate over a step, Δangle/dt, lies within dt/2·max|acceleration| (+ J·dt²/8
    for a kink of a jerk-limited acceleration inside the step) of the mean of the two rates, and
    the rate's mean acceleration, Δrate/dt, within |Δacceleration|/2 (+ J·dt/4) of the mean of the
    two accelerations. These hold for exact integration and for Euler's backward differences
    alike; a jump of a state that its derivative does not explain breaks them. Each tolerance also
    allows the columns' value steps as a plan file wrote them (rounding). The check's value is
    the largest excess over those tolerances (0 where the columns agree)."""
    dt = np.diff(t)
    jerk = max_jerk if max_jerk is not None else 0.0
    mean_rate, mean_acc = (rate[1:] + rate[:-1]) / 2, (acc[1:] + acc[:-1]) / 2
    step_rate, step_acc = np.diff(angle) / dt, np.diff(rate) / dt
    tol_rate = dt / 2 * np.maximum(np.abs(acc[1:]), np.abs(acc[:-1])) + jerk * dt**2 / 8
    tol_acc = np.abs(np.diff(acc)) / 2 + jerk * dt / 4
    q_angle, q_rate, q_acc = rounding  # the columns' steps as written in a plan file
    slack_rate = CONSISTENCY_RTOL * (np.abs(step_rate) + np.abs(mean_rate) + 1e-3 / dt) + 2 * q_angle / dt + q_rate
    slack_acc = CONSISTENCY_RTOL * (np.abs(step_acc) + np.abs(mean_acc) + 1e-3 / dt) + 2 * q_rate / dt + q_acc
    excess = np.maximum(np.abs(step_rate - mean_rate) - tol_rate - slack_rate,
                        (np.abs(step_acc - mean_acc) - tol_acc - slack_acc) * dt)  # both in rad/s
    return check_range(f"{name}.consistency", "rad/s", t[1:], np.maximum(excess, 0.0), -np.inf, 0.0,
                       can_bind=False)


def verify(plan: Plan, machine: Machine) -> Verification:
    """All limit checks and tracking errors of a plan, G recomputed from its joints: the machine's
    limits at the gimbal centre, the tracking at the plan's cabin point."""
    t = plan.t
    g = achieved_g(plan.joints, machine)
    checks = []
    for joint in machine.joints:
        angle, rate, acc = (plan.column(c) for c in CHAINS[joint.name])
        steps = tuple(plan.rounding[JOINT_COLUMNS.index(c)] for c in CHAINS[joint.name])
        a = joint.max_acceleration
        felt = _larger(acc, from_angle(t, angle, acc, steps[0]))  # what the angles do, not only the column
        checks.append(check_range(f"{joint.name}.acceleration", "rad/s²", t, felt, -a, a))
        if len(t) > 1:
            checks.append(consistency(joint.name, t, angle, rate, acc, joint.max_jerk, steps))
        if joint.max_jerk is not None and len(t) > 1:  # from the acceleration column, between samples
            tj, jerk = onset_rates(t, acc[:, None])
            checks.append(check_range(f"{joint.name}.jerk", "rad/s³", tj, jerk[:, 0], -joint.max_jerk,
                                      joint.max_jerk))
    v = machine.arm.max_speed if machine.arm.max_speed is not None else np.inf
    checks.append(check_range("arm.speed", "rad/s", t, plan.column("psi_d"), -v, v))
    for joint, col in ((machine.roll, "phi"), (machine.pitch, "theta")):
        if joint.min_angle is not None and joint.max_angle is not None:
            checks.append(check_range(f"{joint.name}.angle", "rad", t, plan.column(col),
                                      joint.min_angle, joint.max_angle))
    # G also from what the angles do: the arm's acceleration as the second difference of its angle
    # (the tangential load), so that a speed column stepping faster than its acceleration column
    # says cannot hide an onset; each check takes the larger of the two, sample by sample
    moved = plan.joints.copy()
    moved[:, 2] = from_angle(t, plan.column("psi"), plan.column("psi_dd"), plan.rounding[0])
    g_angles = achieved_g(moved, machine) if len(t) > 2 else g
    felt_g = _larger(g, g_angles)
    for i, axis in enumerate(machine.axes):
        checks.append(check_range(f"{axis.name}.range", "g", t, felt_g[:, i], axis.min_g, axis.max_g))
    if len(t) > 1:
        tr, rates = onset_rates(t, g)
        rates = _larger(rates, onset_rates(t, g_angles)[1])
        for i, axis in enumerate(machine.axes):
            r = axis.max_onset
            checks.append(check_range(f"{axis.name}.onset", "g/s", tr, rates[:, i], -r, r))
    mag = np.linalg.norm(g, axis=1)
    asked = np.linalg.norm(plan.g_ref, axis=1)  # |G| >= 1 binds where the demand asks for less (hypogravity)
    checks.append(check_range("g.magnitude", "g", t, mag, 1.0, np.inf, costs=asked < 1.0 - BINDING_RTOL))
    cab = machine.cabin
    if cab.max_rate is not None or cab.max_coupled is not None:
        motion = plan.motion
        for name, key, unit, limit in (("cabin.rate", "omega", "rad/s", cab.max_rate),
                                       ("cabin.coupled", "coupled", "rad/s²", cab.max_coupled)):
            if limit is not None:
                size = np.sqrt(sum(motion[f"{key}_{a}"] ** 2 for a in "xyz"))
                checks.append(check_range(name, unit, t, size, -limit, limit))
    at_point = achieved_g(plan.joints, machine, plan.point_m) if any(plan.point_m) else g
    return Verification(tuple(checks), tracking_errors(t, at_point, plan.g_ref))


def tracking_errors(t: np.ndarray, g: np.ndarray, g_ref: np.ndarray) -> tuple[TrackingError, ...]:
    """Per-axis and |G| errors of achieved against demanded G."""
    errs = [g[:, i] - g_ref[:, i] for i in range(3)]
    errs.append(np.linalg.norm(g, axis=1) - np.linalg.norm(g_ref, axis=1))
    out = []
    for name, e in zip((*AXES, "|g|"), errs, strict=True):
        i = int(np.argmax(np.abs(e)))
        out.append(TrackingError(name, float(np.sqrt(np.mean(e**2))), float(abs(e[i])), float(t[i])))
    return tuple(out)


@dataclass(frozen=True)
class Deviation:
    """A stretch where the plan departs from the demand by more than a threshold (g, s)."""

    start_s: float
    end_s: float
    max_error: dict[str, float]
    limits: tuple[str, ...]

    def as_dict(self) -> dict[str, object]:
        return dict(self.__dict__, limits=list(self.limits))


def deviations(plan: Plan, verification: Verification, threshold_g: float = 0.05,
               pad_s: float = 0.5) -> tuple[Deviation, ...]:
    """Where and by how much the plan departs from the demand, and which limits bind or break
    within pad_s of each stretch (the reasons it cannot follow)."""
    err = plan.g - plan.g_ref
    mag = np.linalg.norm(plan.g, axis=1) - np.linalg.norm(plan.g_ref, axis=1)
    worst = np.maximum(np.abs(err).max(axis=1), np.abs(mag))
    out = []
    for a, b in windows(plan.t, worst > threshold_g):
        sel = between_times(plan.t, a, b)
        max_error = {ax: float(np.abs(err[sel, i]).max()) for i, ax in enumerate(AXES)}
        max_error["|g|"] = float(np.abs(mag[sel]).max())
        near = tuple(c.name for c in verification.checks
                     if any(w0 <= b + pad_s and w1 >= a - pad_s for w0, w1 in c.binding_windows + c.windows))
        out.append(Deviation(a, b, max_error, near))
    return tuple(out)
