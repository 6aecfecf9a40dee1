"""A command that answers at once: what each verb imports, and the fast plan CSV writer."""

import io
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from htc_plan.model.plan import csv_chunks, csv_rows
from htc_plan.output.files import write_atomic

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
HEAVY = ("matplotlib", "casadi", "scipy.special", "scipy.linalg", "numpy.ma", "ruckig")  # numpy.ma: np.unique imports


def imported_after(code: str, names: tuple[str, ...] = HEAVY) -> set[str]:
    """Those of names (the heavy modules) in sys.modules after running code in a fresh interpreter."""
    probe = f"{code}\nimport sys\nprint(' '.join(m for m in {names!r} if m in sys.modules))"
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return set(res.stdout.split())


def test_importing_the_command_imports_no_heavy_module():
    assert imported_after("import htc_plan.cli") == set()


def test_check_imports_no_heavy_module(tmp_path):
    code = ("import contextlib, io, htc_plan.cli as c\nwith contextlib.redirect_stdout(io.StringIO()):\n"
            f"    c.main(['check', {str(PROBLEMS / 'paper-verification.toml')!r}])")
    assert imported_after(code) == set()
    # nor the planning verbs, the planners or the output files: check only reads and diagnoses
    planning = ("htc_plan.commands", "htc_plan.planning", "htc_plan.planners.base", "htc_plan.output.files")
    assert imported_after(code, planning) == set()
    assert imported_after(code.replace("'check'", f"'plan', '--method', 'analytic', '--out', {str(tmp_path)!r}"),
                          planning[:3]) == set(planning[:3])


def test_plan_without_figures_imports_neither_matplotlib_nor_scipy_special(tmp_path):
    """The analytic planner (its default arm mode) needs neither; the optimal one needs casadi, and
    LAPACK's banded Cholesky without the scipy.linalg package (optimal/bandsolve.py); neither needs
    ruckig (the limited planner's, and its warm start's, only)."""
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


@pytest.mark.parametrize("rows", [1, 3, 7, 49, 50, 51])
def test_csv_pieces_join_to_the_whole_table(rows):
    """A table formatted `rows` lines at a time, across every kind of last piece (one row, a part,
    exactly full), is the same text as formatted at once."""
    table = np.random.default_rng(2).standard_normal((50, 4))
    pieces = list(csv_chunks(table, rows))
    assert len(pieces) == -(-50 // rows) and all(p.endswith(b"\n") for p in pieces)
    assert b"".join(pieces) == csv_rows(table) == b"".join(csv_chunks(table, 1000))
    assert csv_rows(table).count(b"\n") == 50


@pytest.mark.parametrize("width", [1, 2, 31])
def test_csv_lines_are_orjsons_rows(width):
    """Each line is orjson's text of that row's values joined by commas, for any number of columns
    (the lines are cut at every width-th comma of the piece's values)."""
    import orjson

    table = np.random.default_rng(width).standard_normal((40, width)) * 10.0 ** np.arange(width)
    table[3] = -0.0
    lines = csv_rows(table).decode().splitlines()
    assert lines == [orjson.dumps(row.tolist()).decode()[1:-1] for row in table]


def test_a_nan_in_a_later_piece_sends_the_whole_table_to_savetxt():
    """The NaN fallback is decided on the whole table, not piece by piece: one format for every row."""
    table = np.random.default_rng(3).standard_normal((3000, 3))
    table[2500, 1] = np.nan
    buf = io.StringIO()
    np.savetxt(buf, table, delimiter=",", fmt="%.17g")
    pieces = list(csv_chunks(table, 1000))
    assert len(pieces) == 1 and pieces[0].decode() == buf.getvalue()


def test_a_write_interrupted_between_pieces_leaves_the_earlier_file(tmp_path):
    """plan.csv is written piece by piece: a piece that fails (or an interrupt) leaves the file
    before it as it was, and no temporary file beside it."""
    target = tmp_path / "plan.csv"
    target.write_bytes(b"earlier\n")

    def pieces():
        yield b"t,psi\n"
        yield b"0,1\n"
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_atomic(target, pieces())
    assert target.read_bytes() == b"earlier\n" and [f.name for f in tmp_path.iterdir()] == ["plan.csv"]


def test_csv_rows_with_a_nan_falls_back_to_savetxt():
    table = np.array([[1.0, np.nan], [np.inf, 2.5]])
    buf = io.StringIO()
    np.savetxt(buf, table, delimiter=",", fmt="%.17g")
    assert csv_rows(table).decode() == buf.getvalue()


def test_the_version_is_the_installed_packages():
    """htc_plan.__version__ is a constant (no metadata lookup at run time); pyproject.toml reads it."""
    from importlib.metadata import version

    import htc_plan

    assert htc_plan.__version__ == version("htc-plan")
