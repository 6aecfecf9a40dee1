"""How a planner ended: one type for the marching planners, the banded method and the IPOPT and
fatrop adapters."""

from __future__ import annotations

from enum import StrEnum


class SolverStatus(StrEnum):
    """String-valued (IPOPT's spellings, as in summary.json)."""

    SUCCEEDED = "Solve_Succeeded"
    ACCEPTABLE = "Solved_To_Acceptable_Level"
    MAX_ITERATIONS = "Maximum_Iterations_Exceeded"
    TIME_LIMIT = "Maximum_WallTime_Exceeded"
    INVALID_NUMBER = "Invalid_Number_Detected"
    INFEASIBLE = "Infeasible_Problem_Detected"
    RESTORATION_FAILED = "Restoration_Failed"
    LINE_SEARCH_FAILED = "Line_Search_Failed"
    DIVERGING = "Diverging_Iterates"
    REGULARISATION_FAILED = "Regularisation_Failed"
    WARM_START_KEPT = "warm start kept"
    OTHER = "Error_In_Solver"
    DONE = "done"  # a marching planner (analytic, limited) went through every sample
    PLANNER_ERROR = "planner error"  # the planner raised: there is no plan (planners.base.failed)

    @property
    def converged(self) -> bool:
        return self in (SolverStatus.SUCCEEDED, SolverStatus.ACCEPTABLE, SolverStatus.WARM_START_KEPT)

    @staticmethod
    def of(stats: dict[str, object], max_iter: int | None = None) -> SolverStatus:
        """The status of a casadi nlpsol's stats: IPOPT's return_status string, or fatrop's integer
        (0 converged; 1 either its iteration limit, when iter_count reached max_iter, or a line
        search that failed, as fatrop has no restoration phase: FatropAlg::optimize)."""
        raw = stats.get("return_status")
        if isinstance(raw, str) and raw in KNOWN:
            return SolverStatus(raw)
        if stats.get("success"):
            return SolverStatus.SUCCEEDED
        if isinstance(raw, int) and not isinstance(raw, bool) and raw == 1:
            done = int(stats.get("iter_count", 0) or 0)  # type: ignore[call-overload]
            return (SolverStatus.MAX_ITERATIONS if max_iter is not None and done >= max_iter
                    else SolverStatus.LINE_SEARCH_FAILED)
        if raw == "Maximum_CpuTime_Exceeded":
            return SolverStatus.TIME_LIMIT
        return SolverStatus.OTHER

    def failure(self, time_limit_s: float | None, detail: str = "") -> str:
        """Why a solve that ended so did not converge, for the user (detail: the solver's own word)."""
        if self is SolverStatus.TIME_LIMIT:
            return f"the solver did not converge within the time limit of {time_limit_s or 0:g} s"
        return _FAILURES.get(self, "the solver did not converge") + (f" [{detail}]" if detail else "")


_FAILURES = {
    SolverStatus.MAX_ITERATIONS: "the solver did not converge within its iteration limit",
    SolverStatus.INVALID_NUMBER: "the solver did not converge: a NaN or inf came up in the problem's functions",
    SolverStatus.INFEASIBLE: "the solver did not converge: it found no point that keeps every limit",
    SolverStatus.RESTORATION_FAILED: "the solver did not converge: its feasibility restoration failed",
    SolverStatus.LINE_SEARCH_FAILED: "the solver did not converge: its line search found no acceptable step",
    SolverStatus.DIVERGING: "the solver did not converge: its iterates diverged",
    SolverStatus.REGULARISATION_FAILED:
        "the solver did not converge: its Newton matrix could not be made positive definite",
}


KNOWN = frozenset(str(s) for s in SolverStatus)  # the statuses' spellings (the solvers' own among them)
