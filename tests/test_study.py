"""Studies of many plans on dask: batch, envelope, machine what-ifs (public verbs and tables)."""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from htc_plan.model.machine import default_machine
from htc_plan.study.envelope import EnvelopeSpec, demand, parse_values
from htc_plan.study.run import batch, envelope

SHORT = """name = "{name}"
[demand]
start_g = [0.0, 0.0, 1.4]
[[demand.gz]]
level_g = 1.4
hold_s = 1.0
[[demand.gz]]
level_g = {level}
onset_g_per_s = 1.0
hold_s = 1.0
"""


def _files(folder: Path, levels: dict[str, float]) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for name, level in levels.items():
        (folder / f"{name}.toml").write_text(SHORT.format(name=name, level=level))
    return folder


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "htc_plan.cli", *args], capture_output=True, text=True,
                          timeout=600)


def test_envelope_demand_ramps_at_the_onset_rate_and_returns():
    """Each cell: baseline held, a ramp of slope = the onset rate to the level, the hold, the same
    ramp back; the other axes at their baseline values."""
    spec = EnvelopeSpec(baseline_g=(0.0, 0.0, 1.4), hold_s=15.0, lead_s=2.0)
    d = demand(spec, "gz", 9.0, 3.0)
    slopes = np.diff(d.g[:, 2]) / np.where(np.diff(d.t) > 0, np.diff(d.t), np.inf)
    assert np.allclose(np.abs(slopes[[1, 3]]), 3.0) and np.allclose(slopes[[0, 2, 4]], 0.0)
    assert d.g[:, 2].max() == 9.0 and d.g[0, 2] == d.g[-1, 2] == 1.4
    assert np.allclose(d.g[:, :2], 0.0)
    assert d.duration_s == pytest.approx(2 + 7.6 / 3 + 15 + 7.6 / 3 + 2)
    mag = demand(spec, "g", 6.0, 2.0, )
    assert np.linalg.norm(mag.g[2]) == pytest.approx(6.0)


def test_value_ranges_from_the_command_line():
    assert parse_values("2:16:1", "--levels") == tuple(float(v) for v in range(2, 17))
    assert parse_values("0.5,3,15", "--onsets") == (0.5, 3.0, 15.0)
    assert len(parse_values("0.5:15:0.5", "--onsets")) == 30


@pytest.mark.slow
def test_batch_plans_every_good_file_names_every_bad_one_and_resumes(tmp_path):
    """Bad files are named (exit 2) while the others are planned; a re-run re-plans nothing."""
    folder = _files(tmp_path / "in", {"low": 2.0, "high": 4.0})
    (folder / "broken.toml").write_text("name = 3\n")
    out = tmp_path / "out"
    res = cli("batch", str(folder), str(tmp_path / "none-*.toml"), "--out", str(out), "--workers", "0",
              "--method", "optimal")
    assert res.returncode == 2, res.stderr
    assert "broken.toml" in res.stderr and "none-*.toml" in res.stderr and "Traceback" not in res.stderr
    rows = list(csv.DictReader((out / "batch.csv").open()))
    assert sorted(r["name"] for r in rows) == ["high", "low"]
    assert all(r["verdict"] == "ok" and r["exit_code"] == "0" for r in rows)
    assert all((out / r["name"] / "plan.csv").is_file() and (out / r["name"] / "summary.json").is_file() for r in rows)
    doc = json.loads((out / "batch.json").read_text())
    assert doc["counts"] == {"ok": 2} and {"name", "verdict", "max_error_gz_g", "worker"} <= set(doc["rows"][0])
    assert "<img" in (out / "report.html").read_text()
    stamp = (out / "low" / "plan.csv").stat().st_mtime_ns
    again = batch([folder / "low.toml", folder / "high.toml"], out, "optimal", workers=0)[0]
    assert all(r["resumed"] for r in again)
    assert (out / "low" / "plan.csv").stat().st_mtime_ns == stamp
    (folder / "high.toml").write_text(SHORT.format(name="high", level=4.5))  # an edited problem: planned again
    edited = {r["name"]: r for r in batch([folder / "low.toml", folder / "high.toml"], out, "optimal", workers=0)[0]}
    assert edited["low"]["resumed"] and not edited["high"]["resumed"]
    assert json.loads((out / "batch.json").read_text())["study"]["bad_inputs"] == []


def test_a_failing_task_is_a_row_not_the_end_of_the_study(tmp_path, monkeypatch):
    from htc_plan import planning

    def broken(problem, method=None, hooks=None):  # noqa: ANN001, ANN202
        if problem.name == "bad":
            raise FloatingPointError("overflow in the stage functions")
        return real(problem, method, hooks)

    real = planning.solve
    monkeypatch.setattr(planning, "solve", broken)
    folder = _files(tmp_path / "in", {"bad": 2.0, "good": 3.0})
    rows, bad = batch([folder], tmp_path / "out", "optimal", workers=0)
    by = {r["name"]: r for r in rows}
    assert not bad and by["good"]["verdict"] == "ok"
    assert by["bad"]["verdict"] == "error" and "FloatingPointError: overflow" in by["bad"]["reason"]


@pytest.mark.slow
def test_batch_on_a_local_dask_cluster_with_a_what_if(tmp_path):
    """Two worker processes; pitch acceleration varied: a row per problem and variant, the variant
    in its columns, its machine in each plan's summary."""
    folder = _files(tmp_path / "in", {"a": 2.0, "b": 3.0})
    out = tmp_path / "out"
    res = cli("batch", str(folder), "--out", str(out), "--workers", "2", "--method", "optimal",
              "--vary", "pitch.acceleration=4,8")
    assert res.returncode == 0, res.stderr
    rows = list(csv.DictReader((out / "batch.csv").open()))
    assert sorted(r["name"] for r in rows) == ["a@pitch.acceleration=4", "a@pitch.acceleration=8",
                                              "b@pitch.acceleration=4", "b@pitch.acceleration=8"]
    assert {float(r["pitch.acceleration"]) for r in rows} == {4.0, 8.0}
    assert all(r["worker"].startswith("tcp://") for r in rows)
    summary = json.loads((out / "a@pitch.acceleration=4" / "summary.json").read_text())
    assert "pitch.acceleration=4" in summary["machine"]


def test_envelope_marks_what_stops_each_cell(tmp_path):
    """HTC-07's Gz range ends at 16 g and its onset limit is 14.5 g/s (the paper's Table 1):
    beyond either the cell is infeasible and names that limit; inside, the plan flies."""
    rows = envelope(EnvelopeSpec(levels_g=(4.0, 17.0), onsets_g_per_s=(2.0, 20.0), hold_s=1.0), tmp_path,
                    default_machine(), "optimal", workers=0)
    by = {(r["level_g"], r["onset_g_per_s"]): r for r in rows}
    assert by[(4.0, 2.0)]["verdict"] == "ok"
    assert by[(4.0, 20.0)]["stopped_by"] == "gz.onset"
    assert by[(17.0, 2.0)]["stopped_by"] in ("gz.range", "|g|.magnitude")
    page = (tmp_path / "report.html").read_text()
    assert page.count("<img") == 2 and "gz envelope" in page


def test_bad_study_options_are_one_line_and_exit_2(tmp_path):
    (tmp_path / "file").write_text("")
    for args in (["--vary", "pitch.accel=3"], ["--levels", "5:2:1"], ["--axis", "gw"], ["--onsets", "0,1"],
                 ["--scheduler", "notanaddress", "--levels", "3", "--onsets", "1"]):
        res = cli("envelope", "--out", str(tmp_path / "o"), *args)
        assert res.returncode == 2 and res.stderr.count("\n") == 1 and "Traceback" not in res.stderr, args
    res = cli("envelope", "--out", str(tmp_path / "file"), "--levels", "3", "--onsets", "1")
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "--out" in res.stderr


@pytest.mark.slow
def test_the_compiled_cache_survives_processes_building_it_at_once(tmp_path):
    """Four processes, released together by a start file, compile the same stage function into
    an empty cache: all load a working library and agree (no corrupted or half-written file)."""
    go = tmp_path / "go"
    script = ("import casadi as ca, pathlib, sys, time\n"
              "from htc_plan.optimal.compiled import compiled\n"
              "x = ca.SX.sym('x', 3)\n"
              "fn = ca.Function('race', [x], [ca.sin(x) * ca.exp(x[0]) + ca.sumsqr(x)])\n"
              f"while not pathlib.Path({str(go)!r}).exists(): time.sleep(0.005)\n"
              "f = compiled(fn)\n"
              "print(float(f([0.1, 0.2, 0.3])[1]), f.is_a('External'))\n")
    env = {**os.environ, "HTC_PLAN_CACHE": str(tmp_path / "cache")}
    procs = [subprocess.Popen([sys.executable, "-c", script], env=env, stdout=subprocess.PIPE, text=True)
             for _ in range(4)]
    time.sleep(2.0)  # all imported and waiting
    go.write_text("")
    outs = [p.communicate(timeout=300)[0].split() for p in procs]
    assert all(p.returncode == 0 for p in procs)
    assert len({o[0] for o in outs}) == 1
    libs = list((tmp_path / "cache").glob("race-*.so"))
    if shutil.which("cc") or shutil.which("gcc"):  # a C compiler: every process loaded the one library
        assert {o[1] for o in outs} == {"True"}
        assert len(libs) == 1 and not [p for p in (tmp_path / "cache").iterdir() if p.is_dir()]


@pytest.mark.slow
def test_batch_through_a_real_two_process_cluster(tmp_path):
    """A scheduler and a worker started as separate processes with dask's own commands, as a user
    would; htc-plan batch --scheduler plans on that worker."""
    dask = Path(sys.executable).with_name("dask")
    if not dask.exists():
        pytest.skip("the dask command is not installed beside this Python")
    file = tmp_path / "scheduler.json"
    scheduler = subprocess.Popen([str(dask), "scheduler", "--scheduler-file", str(file), "--port", "0",
                                  "--dashboard-address", ":0", "--no-show"], stderr=subprocess.DEVNULL)
    worker = None
    try:
        for _ in range(300):
            if file.exists() and file.read_text().strip():
                break
            time.sleep(0.1)
        address = json.loads(file.read_text())["address"]
        worker = subprocess.Popen([str(dask), "worker", address, "--nworkers", "1", "--nthreads", "1",
                                   "--name", "separate-worker"], stderr=subprocess.DEVNULL)
        folder = _files(tmp_path / "in", {"one": 2.5})
        res = cli("batch", str(folder), "--out", str(tmp_path / "out"), "--scheduler", address, "--method",
                  "optimal")
        assert res.returncode == 0, res.stderr
        row = json.loads((tmp_path / "out" / "batch.json").read_text())["rows"][0]
        assert row["verdict"] == "ok" and row["worker"].startswith("tcp://")
    finally:
        for p in (worker, scheduler):
            if p is not None:
                p.terminate()
                p.wait(timeout=30)


def test_the_python_api_returns_rows(tmp_path):
    import htc_plan

    folder = _files(tmp_path / "in", {"api": 2.0})
    rows = htc_plan.batch([folder], tmp_path / "out", "optimal", workers=0)
    assert [r["name"] for r in rows] == ["api"] and rows[0]["verdict"] == "ok"
    cells = htc_plan.envelope(htc_plan.EnvelopeSpec(levels_g=(3.0,), onsets_g_per_s=(1.0,), hold_s=0.5),
                              tmp_path / "env", workers=0)
    assert cells[0]["axis"] == "gz" and cells[0]["level_g"] == 3.0


def test_a_plan_out_of_time_is_a_timed_out_row_planned_again_on_a_re_run(tmp_path):
    folder = _files(tmp_path / "in", {"slow": 3.0})
    rows, _ = batch([folder], tmp_path / "out", "optimal", time_limit_s=1e-3, workers=0)
    assert rows[0]["verdict"] == "timed out" and rows[0]["exit_code"] == 1 and "WallTime" in rows[0]["reason"]
    again, _ = batch([folder], tmp_path / "out", "optimal", workers=0)
    assert again[0]["verdict"] == "ok" and not again[0]["resumed"]


@pytest.mark.slow
def test_envelope_exit_codes(tmp_path):
    """0 when every cell was planned and kept the machine's limits, even where the demand is beyond
    them; 1 when a cell timed out."""
    common = ["envelope", "--levels", "3,17", "--onsets", "2", "--hold", "0.5", "--workers", "0"]
    assert cli(*common, "--out", str(tmp_path / "a")).returncode == 0
    slow = cli(*common, "--out", str(tmp_path / "b"), "--time-limit", "0.001")
    assert slow.returncode == 1 and "timed out" in slow.stdout


def test_a_study_file_gives_the_grid_and_the_what_ifs(tmp_path):
    from htc_plan.model.errors import ProblemError
    from htc_plan.study.envelope import read_study

    shipped, machine, vary = read_study(Path(__file__).parents[1] / "problems" / "studies" / "htc-07-envelope.toml")
    assert shipped.axes == ("gz", "gx") and shipped.levels_g[0] == 2.0 and shipped.levels_g[-1] == 16.0
    assert shipped.cells == 2 * 15 * 15 and machine == "HTC-07" and vary == ()
    f = tmp_path / "s.toml"
    f.write_text('[envelope]\naxes = ["g"]\ndirection = [1, 0, 1]\nlevels_g = [3, 5]\n'
                 '[vary]\n"roll.acceleration" = [4, 6]\n')
    spec, _, vary = read_study(f)
    assert spec.axes == ("g",) and spec.levels_g == (3.0, 5.0) and vary == (("roll.acceleration", (4.0, 6.0)),)
    f.write_text('[envelope]\nlevels_g = {from = 5, to = 2, step = 1}\n')
    with pytest.raises(ProblemError, match="envelope.levels_g"):
        read_study(f)
    f.write_text('[vary]\n"pitch.accel" = [1]\n')
    with pytest.raises(ProblemError, match="vary.pitch.accel.*unknown key"):
        read_study(f)


def test_variant_folders_are_distinct_for_distinct_values():
    from htc_plan.study.inputs import variant_label

    assert variant_label((("pitch.acceleration", 8.0),)) == "pitch.acceleration=8"
    assert variant_label((("pitch.acceleration", 8.0000001),)) != variant_label((("pitch.acceleration", 8.0000002),))
