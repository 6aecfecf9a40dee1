"""A plan: time, joint states, achieved and demanded G, method and solver report; CSV round trip."""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import ProblemError
from .kinematics import cabin_g
from .machine import Machine

JOINT_COLUMNS = ("psi", "psi_d", "psi_dd", "phi", "phi_d", "phi_dd", "theta", "theta_d", "theta_dd")
G_COLUMNS = ("gx", "gy", "gz")
REF_COLUMNS = ("gx_ref", "gy_ref", "gz_ref")
CSV_COLUMNS = ("t", *JOINT_COLUMNS, *G_COLUMNS, *REF_COLUMNS)


@dataclass(frozen=True)
class SolverReport:
    """What a solver said: like scipy's OptimizeResult, a failure is a result with a reason."""

    success: bool
    status: str
    message: str = ""
    iterations: int = 0
    objective: float = float("nan")
    constraint_violation: float = float("nan")
    setup_s: float = 0.0
    solve_s: float = 0.0
    extra: dict[str, object] = field(default_factory=dict)

    def as_dict(self) -> dict[str, object]:
        return {k: v for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class Plan:
    """Joint motion on the output grid. Arrays have time along axis 0.

    joints columns: ψ, ψ̇, ψ̈, φ, φ̇, φ̈, θ, θ̇, θ̈ (rad, rad/s, rad/s²); g and g_ref: (x, y, z) in g.
    """

    t: np.ndarray
    joints: np.ndarray
    g: np.ndarray
    g_ref: np.ndarray
    method: str
    solver: SolverReport | None = None
    settings: dict[str, object] = field(default_factory=dict)

    def column(self, name: str) -> np.ndarray:
        return self.joints[:, JOINT_COLUMNS.index(name)]

    def table(self) -> np.ndarray:
        return np.column_stack([self.t, self.joints, self.g, self.g_ref])

    def to_csv_text(self) -> str:
        buf = io.StringIO()
        np.savetxt(buf, self.table(), delimiter=",", fmt="%.17g", header=",".join(CSV_COLUMNS), comments="")
        return buf.getvalue()


def make_plan(
    t: np.ndarray,
    joints: np.ndarray,
    g_ref: np.ndarray,
    machine: Machine,
    method: str,
    solver: SolverReport | None = None,
    settings: dict[str, object] | None = None,
) -> Plan:
    """A Plan whose achieved G is the forward kinematics of its joints."""
    g = achieved_g(joints, machine)
    return Plan(t, joints, g, g_ref, method, solver, dict(settings or {}))


def achieved_g(joints: np.ndarray, machine: Machine) -> np.ndarray:
    """Eq 5.3 on every row of a joints array (n×3, g)."""
    c = {n: joints[:, i] for i, n in enumerate(JOINT_COLUMNS)}
    gx, gy, gz = cabin_g(c["psi_d"], c["psi_dd"], c["phi"], c["theta"],
                         machine.arm_length_m, machine.gravity_m_per_s2)
    return np.column_stack([gx, gy, gz])


def read_plan_csv(path: Path, method: str = "file") -> Plan:
    """Read a plan CSV written by htc-plan (extra columns after the public ones are ignored)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ProblemError(str(path), "", "", f"cannot be read ({exc.strerror})") from None
    header = text.split("\n", 1)[0].strip().split(",")
    if tuple(header[: len(CSV_COLUMNS)]) != CSV_COLUMNS:
        rule = f"the header must start {','.join(CSV_COLUMNS)}"
        raise ProblemError(str(path), "line 1", ",".join(header), rule)
    data = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1, ndmin=2)
    n = len(JOINT_COLUMNS)
    return Plan(data[:, 0], data[:, 1 : 1 + n], data[:, 1 + n : 4 + n], data[:, 4 + n : 7 + n], method)
