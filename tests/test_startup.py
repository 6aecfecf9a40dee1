"""A command that answers at once: what each verb imports, and the fast plan CSV writer."""

import io
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from htc_plan.model.plan import csv_rows

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
HEAVY = ("matplotlib", "casadi", "scipy.special", "scipy.linalg", "numpy.ma")  # numpy.ma: np.unique imports it


def imported_after(code: str) -> set[str]:
    """The heavy modules present in sys.modules after running code in a fresh interpreter."""
    probe = f"{code}\nimport sys\nprint(' '.join(m for m in {HEAVY!r} if m in sys.modules))"
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return set(res.stdout.split())


def test_importing_the_command_imports_no_heavy_module():
    assert imported_after("import htc_plan.cli") == set()


def test_check_imports_no_heavy_module():
    code = ("import contextlib, io, htc_plan.cli as c\nwith contextlib.redirect_stdout(io.StringIO()):\n"
            f"    c.main(['check', {str(PROBLEMS / 'paper-verification.toml')!r}])")
    assert imported_after(code) == set()


def test_plan_without_figures_imports_neither_matplotlib_nor_scipy_special(tmp_path):
    """The analytic planner (its default arm mode) needs neither; the optimal one needs casadi, and
    LAPACK's banded Cholesky without the scipy.linalg package (optimal/bandsolve.py)."""
    problem = str(PROBLEMS / "paper-verification.toml")
    code = ("import contextlib, io, htc_plan.cli as c\nwith contextlib.redirect_stdout(io.StringIO()):\n"
            f"    c.main(['plan', {problem!r}, '--method', 'analytic', '--out', {str(tmp_path)!r}])")
    assert imported_after(code) == set()
    code = code.replace("'--method', 'analytic', ", "")
    assert imported_after(code) == {"casadi"}


@pytest.mark.parametrize("seed", [0, 1])
def test_csv_rows_read_back_exactly(seed):
    rng = np.random.default_rng(seed)
    table = rng.standard_normal((50, 7)) * 10.0 ** rng.integers(-300, 300, (50, 7))
    table[0] = [0.0, -0.0, 1.0, 5e-324, 1e300, 0.1, 123456789012345678.0]
    text = csv_rows(table).decode()
    assert text.endswith("\n") and text.count("\n") == 50
    back = np.array([[float(x) for x in line.split(",")] for line in text.splitlines()])
    assert np.array_equal(back, table) and np.array_equal(np.signbit(back), np.signbit(table))


def test_csv_rows_with_a_nan_falls_back_to_savetxt():
    table = np.array([[1.0, np.nan], [np.inf, 2.5]])
    buf = io.StringIO()
    np.savetxt(buf, table, delimiter=",", fmt="%.17g")
    assert csv_rows(table).decode() == buf.getvalue()


def test_arm_reversal_kept_result_is_the_same_and_not_shared():
    """diagnose and the analytic warm start march the same k: the second call is the kept result,
    equal to a fresh march, and a caller changing its arrays changes nothing kept."""
    from htc_plan.planners.analytic import _reversal, arm_reversal

    k = np.linspace(0.0, 4.0, 300) ** 2
    w1, a1 = arm_reversal(k, 0.005)
    w1[:] = -1.0
    w2, a2 = arm_reversal(k, 0.005)
    fresh = _reversal(k, 0.005)
    assert np.array_equal(w2, fresh[0]) and np.array_equal(a2, fresh[1]) and np.array_equal(a1, a2)
    w3, _ = arm_reversal(k, 0.01)  # another step: marched anew
    assert not np.array_equal(w3, w2)


def test_the_version_is_the_installed_packages():
    """htc_plan.__version__ is a constant (no metadata lookup at run time); pyproject.toml reads it."""
    from importlib.metadata import version

    import htc_plan

    assert htc_plan.__version__ == version("htc-plan")


def _long_plan():
    """A plan of PARALLEL_ROWS + 7 rows whose every column varies (its bytes differ row to row)."""
    from htc_plan.model.machine import default_machine
    from htc_plan.model.plan import make_plan
    from htc_plan.output.plancsv import PARALLEL_ROWS

    n = PARALLEL_ROWS + 7
    t = np.arange(n) / 200.0
    rng = np.random.default_rng(8)
    joints = np.cumsum(rng.normal(size=(n, 9)) * 1e-3, axis=0)
    joints[:, 1] += 2.0
    g_ref = np.column_stack([np.zeros(n), np.zeros(n), np.full(n, 3.0)])
    return make_plan(t, joints, g_ref, default_machine(), "test"), default_machine()


def test_a_large_plan_csv_on_two_processes_is_the_one_written_alone(tmp_path):
    """The helper's half and this process's half make the bytes of Plan.csv_parts over the whole
    plan, and leave no file of their own behind."""
    from htc_plan.model.plan import extra_columns
    from htc_plan.output.plancsv import PlanCsv

    plan, machine = _long_plan()
    pending = PlanCsv(plan, machine, tmp_path)
    assert pending.split < len(plan.t)  # the helper has the rows after the split
    assert b"".join(pending.parts()) == b"".join(plan.csv_parts(extra_columns(plan, machine)))
    assert list(tmp_path.iterdir()) == []


def test_a_helper_that_cannot_start_or_fails_leaves_the_rows_to_this_process(tmp_path, monkeypatch):
    from htc_plan.model.plan import extra_columns
    from htc_plan.output import plancsv

    plan, machine = _long_plan()
    whole = b"".join(plan.csv_parts(extra_columns(plan, machine)))
    failing = plancsv.subprocess.Popen([sys.executable, "-c", "raise SystemExit(3)"])
    monkeypatch.setattr(plancsv.subprocess, "Popen", lambda *a, **k: failing)
    assert b"".join(plancsv.PlanCsv(plan, machine, tmp_path).parts()) == whole

    def cannot(*a, **k):
        raise OSError("no such interpreter")

    monkeypatch.setattr(plancsv.subprocess, "Popen", cannot)
    pending = plancsv.PlanCsv(plan, machine, tmp_path)
    assert pending.split == len(plan.t) and b"".join(pending.parts()) == whole
    assert list(tmp_path.iterdir()) == []


def test_a_discarded_plan_csv_ends_its_helper_and_removes_its_files(tmp_path):
    from htc_plan.output.plancsv import PlanCsv

    plan, machine = _long_plan()
    pending = PlanCsv(plan, machine, tmp_path)
    proc = pending._helper[0]
    pending.discard()
    assert proc.poll() is not None and list(tmp_path.iterdir()) == []
