"""The bad-input corpus: every malformed input ends with exit code 2 and one line naming the
file, the key or line, the value and the rule; no traceback, no output written."""

import math
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from htc_plan.cli import main
from htc_plan.model.errors import ProblemError
from htc_plan.model.problem import load_problem

CORPUS = Path(__file__).resolve().parent / "bad_inputs"


def cases():
    for line in (CORPUS / "expected.txt").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, texts, extra = (part.strip() for part in line.split("|"))
            yield name, [t.strip() for t in texts.split("&&")], extra


CASES = list(cases())


def test_corpus_is_large_and_complete():
    listed = {c[0] for c in CASES}
    on_disk = {p.name for p in CORPUS.iterdir() if p.name != "expected.txt" and ".machine." not in p.name}
    assert len(listed) >= 40 and listed == on_disk


@pytest.mark.parametrize("name, texts, extra", CASES, ids=[c[0] for c in CASES])
def test_bad_input(name, texts, extra, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(CORPUS)
    args = shlex.split(extra.replace("{case}", name)) if extra else []
    out = tmp_path / "out"
    code = main(["plan", name, *(args if "--out" in args else [*args, "--out", str(out)])])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("htc-plan: ") and "Traceback" not in err
    assert name in err or ".machine.toml" in err or "command line" in err  # the file that holds the value
    for text in texts:
        assert text in err
    assert not (out / "plan.csv").exists() and not (out / "summary.json").exists()


def test_the_console_script_shows_no_traceback(tmp_path):
    res = subprocess.run([sys.executable, "-m", "htc_plan.cli", "check", str(CORPUS / "nan-level.toml")],
                         capture_output=True, text=True)
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "Traceback" not in res.stderr


@pytest.mark.slow
def test_ten_million_rows(tmp_path):
    """A CSV of ten million rows is refused (1,000,000 at most) without reading it all."""
    path = tmp_path / "huge.csv"
    with path.open("w") as f:
        f.write("t,gx,gy,gz\n")
        block = "".join(f"{i * 0.001:.3f},0,0,1.5\n" for i in range(100_000))
        for _ in range(100):
            f.write(block)  # times repeat between blocks, but the row cap comes first
    with pytest.raises(ProblemError) as exc:
        load_problem(path)
    assert "more than 1000000 rows" in exc.value.rule and exc.value.key.startswith("line ")


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.text(max_size=300))
def test_toml_loader_fuzz(tmp_path, text):
    path = tmp_path / "fuzz.toml"
    path.write_text(text, encoding="utf-8")
    try:
        problem = load_problem(path)
    except ProblemError as exc:
        assert str(path) in exc.line() and "\n" not in exc.line()
    else:
        assert problem.demand.duration_s > 0 and math.isfinite(problem.demand.duration_s)


number = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**6, 10**6)).map(str)
cell = st.one_of(number, st.text(alphabet="0123456789.-eE,x ", max_size=6))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.lists(cell, min_size=0, max_size=5), max_size=8), st.booleans())
def test_csv_loader_fuzz(tmp_path, rows, header):
    path = tmp_path / "fuzz.csv"
    lines = (["t,gx,gy,gz"] if header else []) + [",".join(r) for r in rows]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    try:
        problem = load_problem(path)
    except ProblemError as exc:
        assert "\n" not in exc.line()
    else:
        assert problem.demand.t[0] == 0.0 and (problem.demand.t[1:] > problem.demand.t[:-1]).all()
