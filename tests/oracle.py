"""An independent judge of a plan, written from the equations of motion alone (model.md), sharing
no code with htc_plan: the limits come from the machine's TOML file (tomllib), the motion from the
plan's angle columns only (ψ, φ, θ against t), every derivative by differences, G by its own
rotation matrices from the specific force of the circling gimbal centre in the Earth frame.

Why differences can be trusted without a model of the planner: on any grid, a difference quotient
of a motion is a weighted mean of its derivative.
- Δx/h over one step is the mean of the rate over that step; the central difference
  (x[i+1] − x[i−1])/(h0 + h1) the mean over both steps. Neither can exceed the largest |rate|.
- The second difference 2·(Δx1/h1 − Δx0/h0)/(h0 + h1) is the mean of the acceleration under a
  triangular kernel on [t[i−1], t[i+1]]: never larger than the largest |acceleration|.
So the speed and acceleration limits are judged with round-off slack only (ROUND_OFF relative to
the limit, plus the cancellation in the difference: 16·eps·max|x|/h²). A plan whose angles jump
where its acceleration column says the limit holds fails here.

G is judged at the interior samples, with ψ̇ and ψ̈ by central differences. The rotation keeps
length, so G's error is that of the arm-frame load, (d/g)·(2·|ψ̇|·δψ̇ + δψ̈), with
δψ̇ <= J·h²/6 and δψ̈ <= J·h/3 for an arm jerk bounded by J (the machine's arm jerk limit; without
one, a step of the acceleration within a sample, δψ̇ <= A·h/2, δψ̈ <= 2·A). At HTC-07's 20 rad/s³
and h = 5 ms: 0.028 g. The onset rates are ΔG/Δt of these samples; the weighted means of the arm
terms are again exact, and what is not is the cabin's turning between the kernels' centres:
tolerance Ω·(3·h·Ġ0 + δG), Ω = |φ̇| + |θ̇| on the step (its central differences + A·h),
Ġ0 = (d/g)·hypot(2·ψ̇max·A_arm, J) the largest rate of the arm-frame load. |G| >= 1 holds for any
motion (model.md); it is checked as a check of this module's own rotations.
"""

from __future__ import annotations

import csv
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

MACHINE_FILE = Path(__file__).resolve().parents[1] / "src" / "htc_plan" / "machines" / "htc-07.toml"
ROUND_OFF = 1e-9  # relative slack on every limit
EPS = float(np.finfo(float).eps)


@dataclass(frozen=True)
class Joint:
    """One joint's limits: rad/s², rad/s (arm), rad (roll, pitch), rad/s³; None = none."""

    max_acc: float
    max_speed: float | None = None
    angle: tuple[float, float] | None = None
    max_jerk: float | None = None


@dataclass(frozen=True)
class Axis:
    """One cabin axis's limits: G range (g), onset rate (g/s)."""

    low: float
    high: float
    max_onset: float


@dataclass(frozen=True)
class Limits:
    d: float
    g: float
    arm: Joint
    roll: Joint
    pitch: Joint
    gx: Axis
    gy: Axis
    gz: Axis


def read_limits(path: Path = MACHINE_FILE) -> Limits:
    """A machine's limits from its TOML file (the layout of htc-07.toml)."""
    with open(path, "rb") as f:
        raw = tomllib.load(f)

    def joint(name: str) -> Joint:
        j = raw[name]
        lo, hi = j.get("min_angle_rad"), j.get("max_angle_rad")
        return Joint(float(j["max_acceleration_rad_per_s2"]), j.get("max_speed_rad_per_s"),
                     (float(lo), float(hi)) if lo is not None and hi is not None else None,
                     j.get("max_jerk_rad_per_s3"))

    def axis(name: str) -> Axis:
        a = raw[name]
        return Axis(float(a["min_g"]), float(a["max_g"]), float(a["max_onset_g_per_s"]))

    return Limits(float(raw["arm_length_m"]), float(raw["gravity_m_per_s2"]), joint("arm"), joint("roll"),
                  joint("pitch"), axis("gx"), axis("gy"), axis("gz"))


def rot_x(a: np.ndarray) -> np.ndarray:
    """Right-handed rotation matrices about x by angles a (n×3×3)."""
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def rot_y(a: np.ndarray) -> np.ndarray:
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def rot_z(a: np.ndarray) -> np.ndarray:
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def g_cabin(psi: np.ndarray, psi_d: np.ndarray, psi_dd: np.ndarray, phi: np.ndarray, theta: np.ndarray,
            d: float, g: float) -> np.ndarray:
    """G (n×3, g) in cabin axes from first principles (model.md, "a full 3-D check"): the gimbal
    centre at d·(cos ψ, sin ψ, 0) in the Earth frame (z up, ψ counter-clockwise from above); its
    specific force (acceleration minus gravity, over g); rotated into the cabin, whose axes in the
    Earth frame are the columns of A(ψ)·Rx(−φ)·Ry(−θ), A's columns being the direction of travel,
    the direction to the hub and up (roll and pitch turn left-handed about x and y: ω_x has −φ̇,
    ω_y has −θ̇)."""
    c, s = np.cos(psi), np.sin(psi)
    acc = d * np.column_stack([-psi_d**2 * c - psi_dd * s, -psi_d**2 * s + psi_dd * c, np.zeros_like(psi)])
    force = (acc + np.array([0.0, 0.0, g])) / g
    arm = rot_z(psi) @ np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # travel, hub, up
    cabin = arm @ rot_x(-phi) @ rot_y(-theta)
    return np.einsum("nji,nj->ni", cabin, force)


@dataclass(frozen=True)
class Finding:
    """A limit the angles break: its name, the worst value and when, the limit and the tolerance."""

    name: str
    value: float
    time_s: float
    limit: float
    tolerance: float

    def __str__(self) -> str:
        return (f"{self.name}: {self.value:.6g} at {self.time_s:.3f} s "
                f"(limit {self.limit:g}, tolerance {self.tolerance:.3g})")


def central(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """(x[i+1] − x[i−1]) / (t[i+1] − t[i−1]) at the interior samples."""
    return (x[2:] - x[:-2]) / (t[2:] - t[:-2])


def second(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The second difference at the interior samples (uneven grids too)."""
    h0, h1 = t[1:-1] - t[:-2], t[2:] - t[1:-1]
    return 2 * ((x[2:] - x[1:-1]) / h1 - (x[1:-1] - x[:-2]) / h0) / (h0 + h1)


def _over(name: str, t: np.ndarray, value: np.ndarray, limit: float, tol: np.ndarray | float) -> list[Finding]:
    """A finding where |value| > limit + tol (worst excess), else none."""
    excess = np.abs(value) - limit - tol
    if value.size == 0 or not (excess > 0).any():
        return []
    i = int(np.argmax(excess))
    return [Finding(name, float(value[i]), float(t[i]), limit, float(np.broadcast_to(tol, value.shape)[i]))]


def _outside(name: str, t: np.ndarray, x: np.ndarray, low: float, high: float, tol: float) -> list[Finding]:
    excess = np.maximum(low - x, x - high) - tol
    if x.size == 0 or not (excess > 0).any():
        return []
    i = int(np.argmax(excess))
    return [Finding(name, float(x[i]), float(t[i]), low if x[i] < low else high, tol)]


def judge(t: np.ndarray, psi: np.ndarray, phi: np.ndarray, theta: np.ndarray, lim: Limits) -> list[Finding]:
    """Every limit of lim that the motion (t, ψ, φ, θ) breaks, with the tolerances of the module
    docstring; an empty list for a motion within them."""
    t, psi, phi, theta = (np.asarray(a, dtype=float) for a in (t, psi, phi, theta))
    if len(t) < 3:
        return []
    h = float(np.diff(t).max())
    hmin = float(np.diff(t).min())
    out: list[Finding] = []
    mid = t[1:-1]
    acc = {}
    for name, x, j in (("arm", psi, lim.arm), ("roll", phi, lim.roll), ("pitch", theta, lim.pitch)):
        acc[name] = second(t, x)
        slack = ROUND_OFF * max(j.max_acc, 1.0) + 16 * EPS * float(np.abs(x).max()) / hmin**2
        out += _over(f"{name}.acceleration", mid, acc[name], j.max_acc, slack)
        if j.angle is not None:
            out += _outside(f"{name}.angle", t, x, *j.angle, ROUND_OFF * max(map(abs, j.angle)))
    if lim.arm.max_speed is not None:
        step_speed = np.diff(psi) / np.diff(t)
        slack = ROUND_OFF * lim.arm.max_speed + 4 * EPS * float(np.abs(psi).max()) / hmin
        out += _over("arm.speed", t[1:], step_speed, lim.arm.max_speed, slack)
    psi_d, psi_dd = central(t, psi), acc["arm"]
    a_arm, j_arm = lim.arm.max_acc, lim.arm.max_jerk
    speed_max = float(np.abs(psi_d).max())
    if j_arm is not None:
        d_rate, d_acc = j_arm * h**2 / 6, j_arm * h / 3
    else:
        d_rate, d_acc = a_arm * h / 2, 2 * a_arm
    d_g = lim.d / lim.g * (2 * speed_max * d_rate + d_acc) + ROUND_OFF
    gs = g_cabin(psi[1:-1], psi_d, psi_dd, phi[1:-1], theta[1:-1], lim.d, lim.g)
    mag = np.linalg.norm(gs, axis=1)
    if (mag < 1.0 - 1e-9).any():
        i = int(np.argmin(mag))
        out.append(Finding("g.magnitude", float(mag[i]), float(mid[i]), 1.0, 1e-9))
    for k, (name, axis) in enumerate((("gx", lim.gx), ("gy", lim.gy), ("gz", lim.gz))):
        out += _outside(f"{name}.range", mid, gs[:, k], axis.low, axis.high, d_g)
    if len(t) > 3:
        jerk = j_arm if j_arm is not None else a_arm / hmin
        g0_rate = lim.d / lim.g * math.hypot(2 * speed_max * a_arm, jerk)
        turn = np.abs(central(t, phi)) + np.abs(central(t, theta))
        omega = np.maximum(turn[1:], turn[:-1]) + max(lim.roll.max_acc, lim.pitch.max_acc) * h
        tol = omega * (3 * h * g0_rate + d_g) + 1e-6
        rates = np.diff(gs, axis=0) / np.diff(mid)[:, None]
        for k, (name, axis) in enumerate((("gx", lim.gx), ("gy", lim.gy), ("gz", lim.gz))):
            out += _over(f"{name}.onset", mid[1:], rates[:, k], axis.max_onset, tol)
    return out


def judge_plan(plan, lim: Limits | None = None) -> list[Finding]:  # noqa: ANN001
    """judge() on an htc_plan Plan's t and angle columns (read by index from its CSV text)."""
    rows = list(csv.reader(plan.to_csv_text().splitlines()))
    header, data = rows[0], np.array(rows[1:], dtype=float)
    col = {name: data[:, i] for i, name in enumerate(header)}
    return judge(col["t"], col["psi"], col["phi"], col["theta"], lim or read_limits())


def judge_csv(path: Path, lim: Limits | None = None) -> list[Finding]:
    """judge() on a plan CSV file (columns t, psi, phi, theta by name)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, data = [h.strip() for h in rows[0]], np.array(rows[1:], dtype=float)
    col = {name: data[:, i] for i, name in enumerate(header)}
    return judge(col["t"], col["psi"], col["phi"], col["theta"], lim or read_limits())
