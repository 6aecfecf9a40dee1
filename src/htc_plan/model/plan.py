"""A plan: time, joint states, achieved and demanded G, method and solver report; CSV round trip."""

from __future__ import annotations

import io
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from .errors import ProblemError
from .kinematics import body_g, cabin_angular_acceleration, cabin_g, cabin_rate, cross_coupled, point_g
from .machine import Machine
from .settings import Method
from .status import SolverStatus

JOINT_COLUMNS = ("psi", "psi_d", "psi_dd", "phi", "phi_d", "phi_dd", "theta", "theta_d", "theta_dd")
STATE_COLUMNS = ("psi_d", "psi_dd", "phi", "phi_d", "phi_dd", "theta", "theta_d", "theta_dd")  # of body_g
G_COLUMNS = ("gx", "gy", "gz")
REF_COLUMNS = ("gx_ref", "gy_ref", "gz_ref")
CSV_COLUMNS = ("t", *JOINT_COLUMNS, *G_COLUMNS, *REF_COLUMNS)


@dataclass(frozen=True)
class Handover:
    """The banded method stopped (reason) and IPOPT went on from its point."""

    reason: SolverStatus
    ipopt_status: SolverStatus
    ipopt_iterations: int

    def as_dict(self) -> dict[str, object]:
        return {"reason": str(self.reason), "ipopt_status": str(self.ipopt_status),
                "ipopt_iterations": self.ipopt_iterations}


@dataclass(frozen=True)
class Attempt:
    """One solve of the optimal planner: what it was ("analytic guess", "tightening 1"), its
    solver, iterations and status, and the hand-over to IPOPT where there was one."""

    label: str
    solver: str
    iterations: int
    status: SolverStatus
    handover: Handover | None = None

    def as_dict(self) -> dict[str, object]:
        out: dict[str, object] = {"attempt": self.label, "solver": self.solver, "iterations": self.iterations,
                                  "status": str(self.status)}
        if self.handover is not None:
            out |= {"ipopt_iterations": self.handover.ipopt_iterations,
                    "ipopt_status": str(self.handover.ipopt_status)}
        return out


@dataclass(frozen=True)
class SolverReport:
    """What a planner said: like scipy's OptimizeResult, a failure is a result with a reason.
    attempts: the optimal planner's solves in order (empty for the marching planners)."""

    success: bool
    status: SolverStatus
    message: str = ""
    iterations: int = 0
    objective: float = float("nan")
    constraint_violation: float = float("nan")
    setup_s: float = 0.0
    solve_s: float = 0.0
    extra: dict[str, object] = field(default_factory=dict)
    attempts: tuple[Attempt, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "status", SolverStatus(self.status))

    @property
    def handovers(self) -> tuple[Handover, ...]:
        return tuple(a.handover for a in self.attempts if a.handover is not None)

    def as_dict(self) -> dict[str, object]:
        """summary.json's solver (a public format): the attempts and hand-overs in extra."""
        out = {k: v for k, v in self.__dict__.items() if k != "attempts"}
        out["status"] = str(self.status)
        if self.attempts:
            out["extra"] = {**self.extra, "fallbacks_to_ipopt": [str(h.reason) for h in self.handovers],
                            "handovers": [h.as_dict() for h in self.handovers],
                            "attempts": [a.as_dict() for a in self.attempts]}
        return out


@dataclass(frozen=True)
class Plan:
    """Joint motion on the output grid. Arrays have time along axis 0.

    joints columns: ψ, ψ̇, ψ̈, φ, φ̇, φ̈, θ, θ̇, θ̈ (rad, rad/s, rad/s²); g and g_ref: (x, y, z) in g,
    at the cabin point point_m (m from the gimbal centre, cabin axes) the demand is for.
    """

    t: np.ndarray
    joints: np.ndarray
    g: np.ndarray
    g_ref: np.ndarray
    method: Method
    solver: SolverReport | None = None
    settings: dict[str, object] = field(default_factory=dict)
    point_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # per joint column, the step of its values as written in the file it was read from (10^-d for
    # d decimals); 0 for a plan computed here, at full precision
    rounding: tuple[float, ...] = (0.0,) * 9

    def __post_init__(self) -> None:
        object.__setattr__(self, "method", Method(self.method))

    def column(self, name: str) -> np.ndarray:
        return self.joints[:, JOINT_COLUMNS.index(name)]

    @cached_property
    def motion(self) -> dict[str, np.ndarray]:
        """cabin_motion(joints), computed once for this plan and shared by its readers (the
        checks, the vestibular reading, plan.csv's columns, the figures): read-only arrays."""
        motion = cabin_motion(self.joints)
        for values in motion.values():
            values.flags.writeable = False
        return motion

    def table(self, *extra: np.ndarray) -> np.ndarray:
        """t, the joints, G and G_ref as columns, then any extra columns (one copy)."""
        return np.column_stack([self.t, self.joints, self.g, self.g_ref, *extra])

    def to_csv_text(self, extra: dict[str, np.ndarray] | None = None) -> str:
        """The public columns, then any extra ones (name -> values on the plan's grid)."""
        return self.to_csv_bytes(extra).decode("ascii")

    def to_csv_bytes(self, extra: dict[str, np.ndarray] | None = None) -> bytes:
        """As to_csv_text, encoded (ASCII): what plan.csv holds."""
        return b"".join(self.csv_parts(extra))

    def csv_parts(self, extra: dict[str, np.ndarray] | None = None) -> Iterator[bytes]:
        """The header line, then the rows of to_csv_bytes in pieces (csv_chunks): a large plan is
        written piece by piece, never as one copy of the whole file."""
        extra = extra or {}
        table = self.table(*extra.values())
        yield (",".join([*CSV_COLUMNS, *extra]) + "\n").encode("ascii")
        yield from csv_chunks(table)


CSV_CHUNK_ROWS = 1024  # rows formatted at a time: 0.24 against 0.37 s for 122,014 × 31 values at once


def csv_chunks(table: np.ndarray, rows: int = CSV_CHUNK_ROWS) -> Iterator[bytes]:
    """The rows of a 2-D float table as CSV lines, each value in its shortest form that reads back
    as the same float (orjson's float formatting, in C: about five times as fast as numpy.savetxt
    for a large plan), `rows` lines at a time (each piece small enough to stay in cache, where the
    whole table's text at once costs its pages twice); a table with a NaN or an infinity anywhere
    is written by numpy.savetxt instead, whole."""
    table = np.ascontiguousarray(table, dtype=np.float64)
    if table.size == 0:
        return
    if not np.isfinite(table).all():
        buf = io.StringIO()
        np.savetxt(buf, table, delimiter=",", fmt="%.17g")
        yield buf.getvalue().encode("ascii")
        return
    import orjson

    width = table.shape[1]
    for start in range(0, len(table), rows):
        # the piece's values as one list, b"[a,b,c,d]", its every width-th comma made a line's end
        # (a float's text has no comma): half the time of a nested list's b"],[" replaced
        text = bytearray(orjson.dumps(table[start: start + rows].reshape(-1), option=orjson.OPT_SERIALIZE_NUMPY))
        chars = np.frombuffer(text, dtype=np.uint8)
        chars[np.flatnonzero(chars == ord(","))[width - 1:: width]] = ord("\n")
        text[-1] = ord("\n")  # the closing bracket
        yield bytes(memoryview(text)[1:])


def csv_rows(table: np.ndarray) -> bytes:
    """All of csv_chunks(table), joined."""
    return b"".join(csv_chunks(table))


def make_plan(
    t: np.ndarray,
    joints: np.ndarray,
    g_ref: np.ndarray,
    machine: Machine,
    method: Method | str,
    solver: SolverReport | None = None,
    settings: dict[str, object] | None = None,
    point_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> Plan:
    """A Plan whose achieved G is the forward kinematics of its joints, at the cabin point point_m."""
    g = achieved_g(joints, machine, point_m)
    return Plan(t, joints, g, g_ref, method, solver, dict(settings or {}), tuple(point_m))  # type: ignore[arg-type]


def _columns(joints: np.ndarray) -> dict[str, np.ndarray]:
    return {n: joints[:, i] for i, n in enumerate(JOINT_COLUMNS)}


def achieved_g(joints: np.ndarray, machine: Machine, point_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
               ) -> np.ndarray:
    """G (n×3, g) on every row of a joints array: eq 5.3 at the gimbal centre, or at a cabin point
    point_m (m, cabin axes) with the rigid-body terms of its offset."""
    c = _columns(joints)
    d, g = machine.arm_length_m, machine.gravity_m_per_s2
    if not any(point_m):
        return np.column_stack(cabin_g(c["psi_d"], c["psi_dd"], c["phi"], c["theta"], d, g))
    return np.column_stack(body_g(*(c[n] for n in STATE_COLUMNS), tuple(point_m), d, g))


def cabin_motion(joints: np.ndarray) -> dict[str, np.ndarray]:
    """The cabin's absolute angular velocity (rad/s) and acceleration (rad/s²) in cabin axes, and
    the cross-coupled part of the acceleration, by axis: omega_x, ..., alpha_x, ..., coupled_x, ..."""
    c = _columns(joints)
    rates = (c["psi_d"], c["phi"], c["phi_d"], c["theta"], c["theta_d"])
    omega = cabin_rate(*rates)
    alpha = cabin_angular_acceleration(*(c[n] for n in STATE_COLUMNS))
    coupled = cross_coupled(*rates)
    out = {}
    for name, v in (("omega", omega), ("alpha", alpha), ("coupled", coupled)):
        out.update({f"{name}_{a}": np.asarray(x) * np.ones(len(joints)) for a, x in zip("xyz", v, strict=True)})
    return out


def extra_columns(plan: Plan, machine: Machine) -> dict[str, np.ndarray]:
    """The plan CSV's columns after the public ones: G at each named cabin point of the machine
    (gx_head, gy_head, gz_head, gx_heart, ...), then the cabin's ω and α (omega_x, ..., alpha_z)."""
    c = _columns(plan.joints)
    d, g = machine.arm_length_m, machine.gravity_m_per_s2
    motion = plan.motion
    centre = cabin_g(c["psi_d"], c["psi_dd"], c["phi"], c["theta"], d, g)
    omega, alpha = ([motion[f"{key}_{a}"] for a in "xyz"] for key in ("omega", "alpha"))
    out: dict[str, np.ndarray] = {}
    for name, r in machine.points:  # body_g's terms at each point, from one ω, α and centre G
        at = point_g(centre, omega, alpha, r, g) if any(r) else centre
        out.update({f"{axis}_{name}": np.asarray(at[i]) * np.ones(len(plan.t)) for i, axis in enumerate(G_COLUMNS)})
    out.update({k: v for k, v in motion.items() if not k.startswith("coupled")})
    return out


def read_plan_csv(path: Path, method: Method = Method.FILE) -> Plan:
    """Read a plan CSV (htc-plan's, or another program's with the same public columns first;
    extra columns after them are ignored). Raises ProblemError naming the line and the rule for a
    file that cannot be read, a wrong header, a value that is not a finite number, fewer than two
    rows or times that do not increase."""
    file = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ProblemError(file, "", "", f"cannot be read ({getattr(exc, 'strerror', None) or exc})") from None
    lines = [ln for ln in text.splitlines() if ln.strip()]
    header = lines[0].strip().split(",") if lines else []
    if tuple(h.strip() for h in header[: len(CSV_COLUMNS)]) != CSV_COLUMNS:
        rule = f"the header must start {','.join(CSV_COLUMNS)}"
        raise ProblemError(file, "line 1", ",".join(header), rule)
    rows = []
    for number, line in enumerate(lines[1:], start=2):
        cells = line.split(",")
        try:
            values = [float(c) for c in cells[: len(CSV_COLUMNS)]]
        except ValueError:
            raise ProblemError(file, f"line {number}", line, "every value must be a number") from None
        if len(values) < len(CSV_COLUMNS) or not all(np.isfinite(values)):
            raise ProblemError(file, f"line {number}", line,
                               f"must hold {len(CSV_COLUMNS)} finite numbers (the public columns)")
        rows.append(values)
    if len(rows) < 2:
        raise ProblemError(file, "", len(rows), "a plan needs at least two rows")
    data = np.array(rows)
    bad = np.flatnonzero(np.diff(data[:, 0]) <= 0)
    if bad.size:
        raise ProblemError(file, f"line {bad[0] + 3}", float(data[bad[0] + 1, 0]), "times must increase")
    n = len(JOINT_COLUMNS)
    return Plan(data[:, 0], data[:, 1 : 1 + n], data[:, 1 + n : 4 + n], data[:, 4 + n : 7 + n], method,
                rounding=_rounding(lines[1:], n))


def _rounding(lines: list[str], n: int) -> tuple[float, ...]:
    """Each joint column's value step as written: 10^-d for its most decimals d (0 for a column
    written in exponent form or with 15 or more decimals: full precision)."""
    most = [0] * n
    exponent = [False] * n
    for line in lines:
        for j, cell in enumerate(line.split(",")[1 : 1 + n]):
            cell = cell.strip()
            if "e" in cell or "E" in cell:
                exponent[j] = True
            elif "." in cell:
                most[j] = max(most[j], len(cell) - cell.index(".") - 1)
    return tuple(0.0 if exponent[j] or most[j] >= 15 else 10.0 ** -most[j] for j in range(n))
