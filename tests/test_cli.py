"""The htc-plan command: verbs, outputs, exit codes (public contracts)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from htc_plan.cli import main
from htc_plan.model.plan import CSV_COLUMNS, read_plan_csv

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"

VERIFICATION = str(PROBLEMS / "paper-verification.toml")


def run(*args):
    """The console entry point in a subprocess, as a user runs it."""
    return subprocess.run([sys.executable, "-m", "htc_plan.cli", *args], capture_output=True, text=True)


def test_the_command_prints_everything_before_it_ends(tmp_path, capsys):
    """The console entry ends with main's code and every line printed. Its printing here does not
    flush line by line, and stdout is a pipe with Python's own buffering (no PYTHONUNBUFFERED): a
    run() that skipped the interpreter's own flush at exit would lose them."""
    code = main(["check", VERIFICATION])
    lines = capsys.readouterr().out.splitlines()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    script = ("import sys\nfrom htc_plan import cli\ncli._print = lambda text='': print(text)\n"
              f"sys.argv = ['htc-plan', 'check', {VERIFICATION!r}]\ncli.run()")
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env)
    assert res.returncode == code == 0
    assert res.stdout.splitlines() == lines


def test_check_verification_profile(capsys):
    assert main(["check", VERIFICATION]) == 0
    out = capsys.readouterr().out
    assert "No infeasibility" in out and "60.11 s" in out


def test_analytic_plan_breaks_limits_and_says_so(tmp_path, capsys):
    code = main(["plan", VERIFICATION, "--method", "analytic", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 1
    assert "pitch.acceleration" in out and "VIOLATED" in out
    info = json.loads((tmp_path / "summary.json").read_text())
    assert info["method"] == "analytic" and info["exit_code"] == 1 and info["success"] is False
    assert "pitch.acceleration" in info["violated"] and "roll.acceleration" in info["violated"]
    assert {"rms", "max", "max_time_s"} <= set(info["tracking"]["gz"])
    assert info["run_time_s"] > 0
    header = (tmp_path / "plan.csv").read_text().split("\n", 1)[0]
    assert header.startswith(",".join(CSV_COLUMNS) + ",")  # the public columns first, then extra ones
    plan = read_plan_csv(tmp_path / "plan.csv")
    assert len(plan.t) == info["demand"]["samples"] == 12023
    assert np.allclose(np.diff(plan.t), 0.005)


def test_feasible_csv_demand_exits_0(tmp_path):
    demand = tmp_path / "steady.csv"
    demand.write_text("t,gx,gy,gz\n0,0,0,2.5\n10,0,0,2.5\n")
    res = run("plan", str(demand), "--method", "analytic", "--out", str(tmp_path / "o"))
    assert res.returncode == 0, res.stdout + res.stderr
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["success"] is True


def test_hypogravity_check_exits_1(tmp_path):
    demand = tmp_path / "zero.csv"
    demand.write_text("t,gx,gy,gz\n0,0,0,1\n2,0,0,0\n4,0,0,0\n")
    res = run("check", str(demand))
    assert res.returncode == 1 and "hypogravity" in res.stdout


def test_bad_input_one_line_exit_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[demand]\n[[demand.gz]]\nlevel_g = 2\nonset_g_per_s = -1\n')
    res = run("plan", str(bad), "--out", str(tmp_path / "o"))
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1 and "Traceback" not in res.stderr
    assert "demand.gz[0].onset_g_per_s" in res.stderr and "-1" in res.stderr
    assert not (tmp_path / "o" / "plan.csv").exists()


def test_missing_file_and_usage_exit_2(tmp_path):
    res = run("plan", str(tmp_path / "nope.toml"))
    assert res.returncode == 2 and "cannot be read" in res.stderr and "Traceback" not in res.stderr
    assert run("fly").returncode == 2


def test_optimal_is_the_default_and_keeps_every_limit(tmp_path):
    """The verification profile (paper, section 7) planned by the NLP: exit 0, nothing violated."""
    res = run("plan", VERIFICATION, "--out", str(tmp_path))
    assert res.returncode == 0, res.stdout + res.stderr
    info = json.loads((tmp_path / "summary.json").read_text())
    assert info["method"] == "optimal" and info["success"] is True and info["violated"] == []
    solver = info["solver"]
    assert solver["success"] and solver["iterations"] > 0 and solver["setup_s"] > 0 and solver["solve_s"] > 0
    assert {"status", "message", "objective", "constraint_violation"} <= set(solver)
    assert info["tracking"]["gz"]["max"] < 0.2
    assert "pitch.acceleration" in info["binding"]


def test_solver_failure_exits_1_with_a_reason(tmp_path):
    res = run("plan", VERIFICATION, "--max-iter", "1", "--out", str(tmp_path))
    assert res.returncode == 1 and "Traceback" not in res.stderr
    info = json.loads((tmp_path / "summary.json").read_text())
    assert info["success"] is False and info["solver"]["success"] is False
    assert "did not converge" in info["solver"]["message"]


@pytest.mark.parametrize("verb", ["plan", "compare"])
def test_a_planner_that_raises_is_a_result_with_its_reason(tmp_path, monkeypatch, capsys, verb):
    """Issue 14: an exception from a planner (here a FloatingPointError from the limited planner)
    ends in exit 1 with the reason in the text and in summary.json, never a traceback; compare
    still plans and writes the other methods."""
    from htc_plan.planners import limited

    def overflow(*args, **kwargs):
        raise FloatingPointError("overflow in a ruckig step")

    monkeypatch.setattr(limited, "solve_limited", overflow)
    demand = tmp_path / "short.csv"
    demand.write_text("t,gx,gy,gz\n0,0,0,1.4\n2,0,0,1.4\n2.5,0,0,4\n6,0,0,4\n")
    out = tmp_path / "out"
    args = [verb, str(demand), "--out", str(out)] + (["--method", "limited"] if verb == "plan" else [])
    code = main(args)
    said = capsys.readouterr().out
    folder = out if verb == "plan" else out / "limited"
    info = json.loads((folder / "summary.json").read_text())
    assert info["exit_code"] == 1 and info["solver"]["status"] == "planner error"
    assert "FloatingPointError: overflow in a ruckig step" in info["verdict"]
    assert "the limited planner raised FloatingPointError" in said
    if verb == "plan":
        assert code == 1
    else:  # compare exits as the optimal plan does; the others are still there
        assert code == 0 and (out / "optimal" / "plan.csv").exists() and (out / "analytic" / "plan.csv").exists()


def test_compare_writes_every_plan_and_the_table(tmp_path):
    demand = tmp_path / "short.csv"
    demand.write_text("t,gx,gy,gz\n0,0,0,1.4\n2,0,0,1.4\n2.5,0,0,4\n6,0,0,4\n")
    res = run("compare", str(demand), "--out", str(tmp_path / "cmp"))
    assert res.returncode == 0, res.stdout + res.stderr
    for method in ("analytic", "limited", "optimal"):
        assert method in res.stdout
        assert (tmp_path / "cmp" / method / "plan.csv").exists()
    table = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    rows = {r["method"]: r for r in table["rows"]}
    assert rows["optimal"]["violated"] == [] and rows["analytic"]["violated"] != []


def test_infeasible_demand_still_plans_and_reports_departures(tmp_path):
    """0 g (hypogravity) for 3 s: the closest feasible plan, exit 1, deviations with reasons."""
    demand = tmp_path / "zero.csv"
    demand.write_text("t,gx,gy,gz\n0,0,0,1.5\n3,0,0,1.5\n3.5,0,0,0\n6.5,0,0,0\n7,0,0,1.5\n10,0,0,1.5\n")
    res = run("plan", str(demand), "--out", str(tmp_path / "o"))
    assert res.returncode == 1
    info = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert info["violated"] == [] and info["demand"]["findings"][0]["kind"] == "hypogravity"
    low = [d for d in info["deviations"] if d["start_s"] < 5.0 < d["end_s"]]
    assert len(low) == 1 and low[0]["max_error"]["gz"] > 0.9 and low[0]["start_s"] < 4.0


def test_quiet_in_a_pipe(tmp_path):
    """No progress line and no solver chatter when the output is not a terminal."""
    res = run("plan", VERIFICATION, "--out", str(tmp_path))
    assert res.returncode == 0 and res.stderr == ""


def test_progress_line_on_a_terminal(tmp_path):
    """On a terminal the optimiser's iterations show live (and --quiet hides them)."""
    import os
    import pty

    env = {k: v for k, v in os.environ.items() if k != "CI"}
    outputs = []
    for extra in ([], ["--quiet"]):
        leader, follower = pty.openpty()
        proc = subprocess.Popen([sys.executable, "-m", "htc_plan.cli", "plan", VERIFICATION, *extra],
                                stdout=subprocess.DEVNULL, stderr=follower, env=env)
        os.close(follower)
        chunks = []
        while True:
            try:
                data = os.read(leader, 4096)
            except OSError:
                break
            if not data:
                break
            chunks.append(data)
        proc.wait()
        os.close(leader)
        outputs.append(b"".join(chunks).decode(errors="replace"))
    assert "iteration" in outputs[0] and "optimal" in outputs[0]
    assert "iteration" not in outputs[1]


@pytest.mark.parametrize("verb", ["plan", "compare"])
def test_a_closed_pipe_loses_no_plan(tmp_path, verb):
    """Piped into a command that exits at once, the command writes its outputs, prints no traceback
    and exits with its usual code."""
    import shlex

    problem = PROBLEMS / "gor-9g.toml"
    cmd = (f"{shlex.quote(sys.executable)} -m htc_plan.cli {verb} {shlex.quote(str(problem))} "
           f"--out {shlex.quote(str(tmp_path))} 2>{shlex.quote(str(tmp_path / 'err.txt'))} | true; "
           "exit ${PIPESTATUS[0]}")
    done = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True)
    assert done.returncode == 0
    assert "Traceback" not in (tmp_path / "err.txt").read_text()
    folder = tmp_path / "optimal" if verb == "compare" else tmp_path
    assert (folder / "plan.csv").stat().st_size > 0 and (folder / "summary.json").exists()


def test_verify_checks_any_plan_file(tmp_path, capsys):
    """htc-plan verify: a plan file (here one written with the public columns only, as another
    program would) against the machine's limits, and against a demand when a problem is given."""
    out = tmp_path / "o"
    assert main(["plan", VERIFICATION, "--out", str(out), "--quiet"]) == 0
    public = tmp_path / "public.csv"
    lines = (out / "plan.csv").read_text().splitlines()
    public.write_text("\n".join(",".join(ln.split(",")[: len(CSV_COLUMNS)]) for ln in lines) + "\n")
    assert main(["verify", str(public)]) == 0
    assert "violated: none" in capsys.readouterr().out
    analytic = tmp_path / "a"
    assert main(["plan", VERIFICATION, "--method", "analytic", "--out", str(analytic), "--quiet"]) == 1
    assert main(["verify", str(analytic / "plan.csv"), "--problem", VERIFICATION, "--out", str(tmp_path / "v")]) == 1
    info = json.loads((tmp_path / "v" / "summary.json").read_text())
    assert "pitch.acceleration" in info["violated"] and info["exit_code"] == 1


@pytest.mark.parametrize(("body", "says"), [
    ("t,a\n1,2\n", "the header must start"),
    ("HEADER\n0,nan" + ",0" * 15 + "\n0.1" + ",0" * 15 + "\n", "finite numbers"),
    ("HEADER\n0" + ",0" * 15 + "\n0" + ",0" * 15 + "\n", "times must increase"),
    ("HEADER\n0,x" + ",0" * 14 + "\n", "must be a number"),
    ("HEADER\n0" + ",0" * 15 + "\n", "at least two rows"),
])
def test_verify_names_what_is_wrong_with_a_plan_file(tmp_path, capsys, body, says):
    path = tmp_path / "bad.csv"
    path.write_text(body.replace("HEADER", ",".join(CSV_COLUMNS)))
    assert main(["verify", str(path)]) == 2
    err = capsys.readouterr().err
    assert says in err and str(path) in err and "Traceback" not in err


def test_findings_are_counted_in_words(capsys):
    assert main(["check", str(PROBLEMS / "push-pull-banks.toml")]) == 1
    out = capsys.readouterr().out
    assert "1 infeasibility in the demand" in out and "(ies)" not in out


def test_the_seat_back_angle_is_reported(tmp_path, capsys):
    assert main(["plan", str(PROBLEMS / "burton-sacm-65deg.toml"), "--method", "analytic", "--out", str(tmp_path),
                 "--force"]) == 1  # the analytic plan breaks the gimbal limits
    assert "seat reclined 65°" in capsys.readouterr().out
    assert json.loads((tmp_path / "summary.json").read_text())["demand"]["seat_back_deg"] == 65.0


def test_the_command_exits_normally():
    """The htc-plan command ends as a Python program does: its exit code, and atexit handlers
    run (a plugin's, a coverage tool's), after the output is flushed."""
    problem = Path(__file__).resolve().parent.parent / "problems" / "paper-verification.toml"
    code = ("import atexit, sys\natexit.register(lambda: print('atexit ran'))\n"
            f"sys.argv = ['htc-plan', 'check', {str(problem)!r}]\nfrom htc_plan.cli import run\nrun()\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.rstrip().endswith("atexit ran") and "feasible" in done.stdout
