"""What the page and the HTTP API get of a Result: summary.json's keys, then samples for display
(G demanded and achieved, the joints, every limit's windows) and the machine's pose for the
3-D view, thinned to a size a browser draws at once."""

from __future__ import annotations

import numpy as np

from ..model.geometry import cabin_axes, gimbal_centre, ring_axes
from ..model.machine import Machine
from ..model.plan import JOINT_COLUMNS
from ..output.console import plan_text
from ..output.files import jsonable
from ..planning import Result

CHART_POINTS = 1000  # samples a chart draws at most (evenly spaced, with each axis's worst error kept)
POSE_FRAMES = 400  # poses of the 3-D view at most (evenly spaced)
DIGITS = 4  # decimals sent (1e-4 g, 1e-4 rad)
SHOWN = ("psi_d", "psi_dd", "phi", "phi_dd", "theta", "theta_dd")  # the joints chart's columns


def _even(n: int, most: int) -> np.ndarray:
    return np.unique(np.linspace(0, n - 1, min(n, most)).round().astype(int))


def _r(x: np.ndarray, digits: int = DIGITS) -> np.ndarray:
    """Rounded for sending (orjson writes the array as a list; a non-finite value as 0)."""
    return np.round(np.where(np.isfinite(x), x, 0.0), digits)


def samples(result: Result) -> dict[str, object]:
    """t (s), g and g_ref (g, per axis and |G|), the joints chart's columns, at most CHART_POINTS of them."""
    plan = result.plan
    err = np.abs(plan.g - plan.g_ref)
    keep = np.union1d(_even(len(plan.t), CHART_POINTS), np.argmax(err, axis=0))
    out: dict[str, object] = {"t": _r(plan.t[keep])}
    for i, axis in enumerate(("gx", "gy", "gz")):
        out[axis], out[f"{axis}_ref"] = _r(plan.g[keep, i]), _r(plan.g_ref[keep, i])
    out["g"] = _r(np.linalg.norm(plan.g[keep], axis=1))
    out["g_ref"] = _r(np.linalg.norm(plan.g_ref[keep], axis=1))
    out["error"] = _r(np.linalg.norm(plan.g[keep] - plan.g_ref[keep], axis=1))
    for name in SHOWN:
        out[name] = _r(plan.joints[keep, JOINT_COLUMNS.index(name)])
    return out


def pose(result: Result, machine: Machine) -> dict[str, object]:
    """The machine at most POSE_FRAMES times: the gimbal centre (m), the ring's and the cabin's
    axes (columns, Earth frame) and G at the head in the Earth frame (g)."""
    plan = result.plan
    keep = _even(len(plan.t), POSE_FRAMES)
    psi, phi, theta = (plan.column(c)[keep] for c in ("psi", "phi", "theta"))
    cabin = cabin_axes(psi, phi, theta)
    return {"t": _r(plan.t[keep]), "arm_length_m": machine.arm_length_m,
            "centre": _r(gimbal_centre(psi, machine.arm_length_m), 3),
            "ring": _r(ring_axes(psi, phi).transpose(0, 2, 1), 3),  # rows: the x, y, z axes
            "cabin": _r(cabin.transpose(0, 2, 1), 3),
            "g": _r(np.einsum("nij,nj->ni", cabin, plan.g[keep]), 3)}


def limits(machine: Machine) -> dict[str, object]:
    """Each joint's limits for the joints chart: angle range, rate and acceleration (rad, rad/s, rad/s²)."""
    out = {}
    for name, j in zip(("psi", "phi", "theta"), machine.joints, strict=True):
        out[name] = {"angle": [j.min_angle, j.max_angle], "rate": j.max_speed, "acceleration": j.max_acceleration}
    return out


def body(result: Result, plan_id: str, extra: dict[str, object] | None = None) -> dict[str, object]:
    """The JSON of /api/plan: summary.json's keys, then samples, pose, the joints' limits, the
    text report, and links to the plan's files."""
    m = result.problem.machine
    return {**result.summary(**(extra or {})), "samples": samples(result), "pose": pose(result, m),
            "joint_limits": dict(limits(m)),
            "text": plan_text(result.problem, result.plan, result.verification, result.findings, result.reading,
                              result.verdict),
            "links": {name: f"/api/plans/{plan_id}/{name}" for name in ("plan.csv", "summary.json", "report.html")}}


def encoded(result: Result, plan_id: str, extra: dict[str, object] | None = None) -> bytes:
    """body() as JSON bytes (orjson: the arrays as lists, a NaN or inf of the summary as null)."""
    import orjson

    return orjson.dumps(jsonable(body(result, plan_id, extra)), option=orjson.OPT_SERIALIZE_NUMPY)
