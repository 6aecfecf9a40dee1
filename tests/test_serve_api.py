"""htc-plan serve's HTTP API as its users and its attackers meet it, through the framework's test
client: plan, check, problems, machines, bad TOML, paths that leave the folder, foreign hosts,
the token, the caps, cancelled edits, and a saved problem re-planned by the command."""

from __future__ import annotations

import json
import shutil
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("fastapi", reason="fastapi (a dependency of serve) is not installed")
from fastapi.testclient import TestClient  # noqa: E402

from htc_plan.cli import main  # noqa: E402
from htc_plan.planners.base import Hooks  # noqa: E402
from htc_plan.serve.app import MAX_BODY, MAX_SAMPLES, create_app  # noqa: E402
from htc_plan.serve.folder import Folder  # noqa: E402
from htc_plan.serve.jobs import Jobs  # noqa: E402

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
SHORT = """name = "short"
[demand]
start_g = [0.0, 0.0, 1.4]
[[demand.gz]]
level_g = 1.4
hold_s = 1.0
[[demand.gz]]
level_g = {level}
onset_g_per_s = 1.0
hold_s = 2.0
"""


@pytest.fixture()
def folder(tmp_path):
    for name in ("paper-verification.toml", "push-pull-banks.toml"):
        shutil.copy(PROBLEMS / name, tmp_path / name)
    (tmp_path / "short.toml").write_text(SHORT.format(level=3.0))
    return tmp_path


@pytest.fixture()
def client(folder):
    return TestClient(create_app(Folder.of(folder)), base_url="http://127.0.0.1:8765")


def test_plan_returns_the_summary_keys_samples_and_the_plan_file(client, folder, tmp_path):
    r = client.post("/api/plan", content=SHORT.format(level=3.0))
    assert r.status_code == 200
    data = r.json()
    assert main(["plan", str(folder / "short.toml"), "--out", str(tmp_path / "cli"), "--quiet"]) == 0
    summary = json.loads((tmp_path / "cli" / "summary.json").read_text())
    assert set(summary) - {"machine_variant"} <= set(data)  # the same keys as the command's summary.json
    assert data["exit_code"] == 0 and data["verdict"] == summary["verdict"]
    s = data["samples"]
    assert len(s["t"]) == len(s["gz"]) == len(s["gz_ref"]) and max(s["gz"]) == pytest.approx(3.0, abs=0.05)
    csv = client.get(data["links"]["plan.csv"])
    assert csv.status_code == 200 and csv.content == (tmp_path / "cli" / "plan.csv").read_bytes()
    assert client.get(data["links"]["summary.json"]).json()["exit_code"] == 0


def test_a_bad_problem_is_422_naming_the_key_value_and_rule(client):
    r = client.post("/api/plan", content=SHORT.format(level=3.0) + "[planner]\ncone_deg = 90.0\n")
    assert r.status_code == 422
    err = r.json()
    assert err["key"] == "planner.cone_deg" and err["value"] == "90.0"
    assert err["error"] == "edited.toml: planner.cone_deg = 90.0: must be a number from 0 to 45 °"
    r = client.post("/api/plan", content="name = \n")
    assert r.status_code == 422 and "TOML syntax error" in r.json()["error"] and "\n" not in r.json()["error"]
    r = client.post("/api/plan?method=simplex", content=SHORT.format(level=3.0))
    assert r.status_code == 422 and "must be one of analytic, limited, optimal" in r.json()["error"]
    r = client.post("/api/plan?machine_limit=pitch.acceleration=fast", content=SHORT.format(level=3.0))
    assert r.status_code == 422 and "must be a number" in r.json()["error"]


def test_check_problems_machines_and_settings(client, folder):
    r = client.post("/api/check", content=(folder / "push-pull-banks.toml").read_text())
    assert r.status_code == 200 and r.json()["exit_code"] == 1 and r.json()["findings"][0]["kind"] == "hypogravity"
    files = [p["file"] for p in client.get("/api/problems").json()]
    assert files == ["paper-verification.toml", "push-pull-banks.toml", "short.toml"]
    one = client.get("/api/problems/short").json()
    assert one["doc"]["demand"]["gz"][1]["level_g"] == 3.0 and one["text"] == SHORT.format(level=3.0)
    assert [m["file"] for m in client.get("/api/machines").json()] == ["HTC-07"]
    form = client.get("/api/settings?rate_hz=100").json()
    assert {f["key"]: f for f in form}["control_dt_s"]["low"] == 0.01
    assert client.get("/docs").status_code == 200 and "/api/plan" in client.get("/openapi.json").json()["paths"]


@pytest.mark.parametrize("path", ["/api/problems/.hidden", "/api/problems/..", "/api/problems/a%5Cb",
                                  "/api/problems/%2E%2E%2Fsecret"])
def test_paths_that_leave_the_folder_are_refused(client, path, folder):
    (folder.parent / "secret.toml").write_text(SHORT.format(level=2.0))
    r = client.get(path)
    assert r.status_code in (403, 404) and "level_g" not in r.text


def test_a_problem_may_not_reach_outside_the_folder(client, folder):
    outside = folder.parent / "elsewhere.machine.toml"
    shutil.copy(Path(__file__).resolve().parent.parent / "src/htc_plan/machines/htc-07.toml", outside)
    for line in (f'machine = "{outside}"', 'machine = "../elsewhere.machine.toml"'):
        r = client.post("/api/plan", content=line + "\n" + SHORT.format(level=3.0))
        assert r.status_code == 403, line
        assert "leaves the folder" in r.json()["error"] or "plain file name" in r.json()["error"]
    r = client.post("/api/plan", content='name = "c"\n[demand]\ncsv = "/etc/hostname"\n')
    assert r.status_code == 403


@pytest.mark.slow
def test_saving_stays_in_the_folder_and_asks_before_overwriting(client, folder):
    body = {"name": "../escape", "toml": SHORT.format(level=3.0)}
    assert client.post("/api/save", json=body).status_code == 403
    assert not (folder.parent / "escape.toml").exists()
    plan_id = client.post("/api/plan", content=SHORT.format(level=2.5)).json()["links"]["plan.csv"].split("/")[3]
    body = {"name": "mine", "toml": SHORT.format(level=2.5), "plan_id": plan_id}
    r = client.post("/api/save", json=body)
    assert r.status_code == 200 and sorted(r.json()["saved"]) == ["mine.toml", "mine/plan.csv", "mine/report.html",
                                                                  "mine/summary.json"]
    assert client.post("/api/save", json={**body, "toml": SHORT.format(level=2.0)}).status_code == 409
    assert "2.5" in (folder / "mine.toml").read_text()
    assert client.post("/api/save", json={**body, "overwrite": True}).status_code == 200
    assert client.post("/api/save", json={"name": "bad", "toml": "name = 3\n"}).status_code == 422


def test_a_saved_problem_planned_by_the_command_gives_the_plan_the_page_showed(client, folder, tmp_path):
    text = SHORT.format(level=3.5) + "[planner]\ncoupled_weight = 0.01\n"
    shown = client.post("/api/plan", content=text).json()
    plan_id = shown["links"]["plan.csv"].split("/")[3]
    assert client.post("/api/save", json={"name": "round", "toml": text, "plan_id": plan_id}).status_code == 200
    assert main(["plan", str(folder / "round.toml"), "--out", str(tmp_path / "again"), "--quiet"]) == 0
    assert (tmp_path / "again" / "plan.csv").read_bytes() == (folder / "round" / "plan.csv").read_bytes()
    assert client.get(shown["links"]["plan.csv"]).content == (folder / "round" / "plan.csv").read_bytes()


def test_a_saved_problem_with_changed_limits_round_trips(client, folder, tmp_path):
    """Planned with machine limits changed on the page: the save writes the changed machine as a
    machine file the problem names, so that the command plans the same plan.csv from the file
    alone; summary.json (the link and the saved one) carries machine_variant."""
    text = "# a designer's note\n" + SHORT.format(level=4.5)
    limits = ["pitch.acceleration=5", "gz.onset=2.5"]
    shown = client.post("/api/plan", params={"machine_limit": limits}, content=text).json()
    plan_id = shown["links"]["plan.csv"].split("/")[3]
    body = {"name": "weaker", "toml": text, "plan_id": plan_id, "machine_limit": limits}
    r = client.post("/api/save", json=body)
    assert r.status_code == 200 and "weaker.machine.toml" in r.json()["saved"]
    saved = (folder / "weaker.toml").read_text()
    assert saved.startswith('machine = "weaker.machine.toml"\n# a designer\'s note\n')
    assert main(["plan", str(folder / "weaker.toml"), "--out", str(tmp_path / "again"), "--quiet"]) in (0, 1)
    assert (tmp_path / "again" / "plan.csv").read_bytes() == client.get(shown["links"]["plan.csv"]).content
    variant = {"pitch.acceleration": 5.0, "gz.onset": 2.5}
    assert client.get(shown["links"]["summary.json"]).json()["machine_variant"] == variant
    assert json.loads((folder / "weaker" / "summary.json").read_text())["machine_variant"] == variant
    assert client.post("/api/save", json=body).status_code == 409  # the machine file is there too


@pytest.mark.parametrize("host", ["evil.example", "127.0.0.1.nip.io", "localhost.evil.example:8765", ""])
def test_a_foreign_host_header_is_refused(client, host):
    """DNS rebinding: a page elsewhere whose name resolves to 127.0.0.1 sends its own Host."""
    r = client.get("/api/problems", headers={"host": host})
    assert r.status_code == 403 and "Host header" in r.json()["error"]


def test_localhost_spellings_are_answered(client):
    for host in ("127.0.0.1:8765", "localhost:8765", "[::1]:8765", "localhost"):
        assert client.get("/api/problems", headers={"host": host}).status_code == 200, host


def test_beyond_localhost_a_token_is_required(folder):
    app = create_app(Folder.of(folder), host="0.0.0.0", token="s3cret")
    c = TestClient(app, base_url="http://0.0.0.0:8765")
    assert c.get("/api/problems").status_code == 403
    assert c.get("/api/problems", headers={"authorization": "Bearer wrong"}).status_code == 403
    assert c.get("/api/problems", headers={"authorization": "Bearer s3cret"}).status_code == 200
    page = c.get("/?token=s3cret")
    assert page.status_code == 200 and "htc_token" in page.headers.get("set-cookie", "")
    assert c.get("/api/problems").status_code == 200  # the cookie the page got


def test_on_every_interface_any_host_name_with_the_token(folder):
    """Bound to 0.0.0.0 the server is reached by its addresses on each network (names it cannot
    know): any Host header, the token required; a token that is not ASCII is refused, not a fault."""
    c = TestClient(create_app(Folder.of(folder), host="0.0.0.0", token="s3cret"), base_url="http://0.0.0.0:8765")
    for host in ("192.168.1.5:8765", "centrifuge-lab.local:8765"):
        assert c.get("/api/problems", headers={"host": host, "authorization": "Bearer s3cret"}).status_code == 200
        assert c.get("/api/problems", headers={"host": host}).status_code == 403
    assert c.get("/api/problems", params={"token": "sécret"}).status_code == 403


def test_a_named_host_answers_as_itself_only(folder):
    c = TestClient(create_app(Folder.of(folder), host="10.0.0.7", token="s3cret"), base_url="http://10.0.0.7:8765")
    ok = {"authorization": "Bearer s3cret"}
    assert c.get("/api/problems", headers={**ok, "host": "10.0.0.7:8765"}).status_code == 200
    r = c.get("/api/problems", headers={**ok, "host": "rebound.example:8765"})
    assert r.status_code == 403 and "rebound.example" in r.json()["error"]


def test_a_save_refused_for_one_file_writes_none(client, folder):
    """The plan's files are there already: 409, and the problem's TOML is not written either."""
    text = SHORT.format(level=3.0)
    plan_id = client.post("/api/plan", content=text).json()["links"]["plan.csv"].split("/")[-2]
    (folder / "fresh").mkdir()
    (folder / "fresh" / "plan.csv").write_text("kept\n")
    r = client.post("/api/save", json={"name": "fresh", "toml": text, "plan_id": plan_id})
    assert r.status_code == 409 and "fresh/plan.csv" in r.json()["error"]
    assert not (folder / "fresh.toml").exists() and (folder / "fresh" / "plan.csv").read_text() == "kept\n"


def test_caps_on_the_body_and_the_profile(client):
    r = client.post("/api/plan", content="#" * (MAX_BODY + 1))
    assert r.status_code == 413 and str(MAX_BODY) in r.json()["error"]
    long = SHORT.format(level=3.0).replace("hold_s = 2.0", "hold_s = 2000.0")
    r = client.post("/api/plan", content=long)
    assert r.status_code == 422 and str(MAX_SAMPLES) in r.json()["error"] and "samples" in r.json()["error"]


def test_a_planner_fault_is_a_result_and_the_server_goes_on(client, monkeypatch):
    from htc_plan.planners import limited

    def overflow(*args, **kwargs):
        raise FloatingPointError("overflow in a ruckig step")

    monkeypatch.setattr(limited, "solve_limited", overflow)
    r = client.post("/api/plan?method=limited", content=SHORT.format(level=3.0))
    assert r.status_code == 200 and r.json()["exit_code"] == 1 and "FloatingPointError" in r.json()["verdict"]
    assert client.post("/api/plan?method=analytic", content=SHORT.format(level=3.0)).status_code == 200


def hold_at_the_second_iteration(monkeypatch, problem, until) -> None:
    """The server's solves of problem wait at their second iteration (the first reported) until
    until() is true (30 s at most): a solve surely still under way while a test looks at it, not
    a race with the clock."""
    from htc_plan.serve import jobs as jobs_module

    solve = jobs_module.solve

    def held(problem_, method, hooks):
        waiting = [problem_ is problem]

        def on_iteration(k, objective):
            if waiting[0] and k >= 1:
                waiting[0] = False
                deadline = time.monotonic() + 30
                while not until() and time.monotonic() < deadline:
                    time.sleep(0.005)
            hooks.on_iteration(k, objective)

        return solve(problem_, method, Hooks(on_iteration=on_iteration))

    monkeypatch.setattr(jobs_module, "solve", held)


@pytest.mark.parametrize("solver", ["banded", "ipopt"])
def test_a_newer_edit_abandons_the_stale_solve_within_one_iteration(folder, monkeypatch, solver):
    """Two edits of one client: the first, still solving when the second arrives, stops at its
    next iteration (Cancelled), and only the second is planned; another client is not touched.
    The first solve's second iteration waits until the second edit has been received. Under
    IPOPT too: casadi would turn the hook's exception into a failed solve and the planner would
    try its next guess; instead IPOPT stops at that iteration and the edit is Cancelled."""
    from htc_plan.planners.base import Cancelled

    jobs = Jobs()
    f = Folder.of(folder)
    text = (folder / "paper-verification.toml").read_text()
    if solver == "ipopt":
        text = text.replace("[planner]", '[planner]\nsolver = "ipopt"') if "[planner]" in text \
            else text + '\n[planner]\nsolver = "ipopt"\n'
    slow = f.problem(text, "paper-verification.toml")
    assert str(slow.settings.solver) == solver
    quick = f.problem(SHORT.format(level=3.0), "short.toml")
    outcome: dict[str, object] = {}
    hold_at_the_second_iteration(monkeypatch, slow, lambda: jobs._latest.get("a") != 1)

    def first() -> None:
        try:
            outcome["first"] = jobs.plan("a", slow)
        except Exception as exc:  # noqa: BLE001
            outcome["first"] = exc

    thread = threading.Thread(target=first)
    thread.start()
    deadline = time.monotonic() + 30
    while "a" not in jobs._latest and time.monotonic() < deadline:
        time.sleep(0.005)
    _, second = jobs.plan("a", quick)
    other_id, other = jobs.plan("b", quick)
    thread.join(60)
    assert isinstance(outcome["first"], Cancelled), outcome["first"]
    assert second.success and other.success and jobs.result(other_id) is other
    assert jobs.counts.cancelled == 1 and jobs.counts.iterations_after_cancel == 1


def test_progress_shows_the_solver_at_work_and_then_nothing(folder, monkeypatch, client):
    """While a client's solve runs, /api/progress says so with the solver's iteration; another
    client has nothing in the planner; once planned, neither has."""
    text = (folder / "paper-verification.toml").read_text()
    jobs = client.app.state.jobs
    seen: list[dict] = []
    f = Folder.of(folder)
    slow = f.problem(text, "paper-verification.toml")
    hold_at_the_second_iteration(monkeypatch, slow, lambda: bool(seen))
    done: dict[str, object] = {}
    thread = threading.Thread(target=lambda: done.setdefault("result", jobs.plan("designer", slow)))
    thread.start()
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        now = client.get("/api/progress", params={"client": "designer"}).json()
        if now["planning"] and now["iteration"] >= 0:
            seen.append(now)
            break
        time.sleep(0.01)
    assert client.get("/api/progress", params={"client": "someone-else"}).json() == {"planning": False}
    thread.join(60)
    assert seen and seen[0]["waiting"] is False and seen[0]["iteration"] == 0 and seen[0]["elapsed_s"] > 0
    assert seen[0]["objective"] > 0 and done["result"][1].success
    assert client.get("/api/progress", params={"client": "designer"}).json() == {"planning": False}


def test_naming_the_machine_replaces_the_top_level_key_only():
    from htc_plan.serve.app import naming_machine

    text = 'name = "a"\nmachine  = "old.toml"\n[demand]\nstart_g = [0.0, 0.0, 1.0]\n'
    assert naming_machine(text, "new.toml") == 'name = "a"\nmachine = "new.toml"\n[demand]\nstart_g = [0.0, 0.0, 1.0]\n'
    assert naming_machine('[demand]\nmachine = 1\n', "m.toml") == 'machine = "m.toml"\n[demand]\nmachine = 1\n'
