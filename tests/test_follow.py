"""The live follower (htc_plan.follow): replays keep every limit (verify and the independent
checker of tests/oracle.py), every stop ends at rest within every limit, failures and lateness
fall back to the held stop, silence stops the machine, and the follow verb's contracts."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from oracle import judge_plan

from htc_plan.checks.verify import verify
from htc_plan.follow import Follower, FollowSettings
from htc_plan.follow.motion import REST
from htc_plan.follow.replay import replay
from htc_plan.model.machine import default_machine

M = default_machine()


def judged_clean(plan) -> None:  # noqa: ANN001
    v = verify(plan, M)
    assert v.ok, [c.name for c in v.violated]
    assert judge_plan(plan) == [], [str(f) for f in judge_plan(plan)]


def ends_at_rest(plan) -> None:  # noqa: ANN001
    """The last sample at rest: arm stopped, roll and pitch upright and still, 1 g."""
    last = plan.joints[-1, 1:]
    assert np.all(np.abs(last) <= REST), last
    assert np.allclose(plan.g[-1], [0.0, 0.0, 1.0], atol=1e-3)


def accelerations_continuous(plan) -> None:  # noqa: ANN001
    """No acceleration column jumps by more than its jerk limit allows over one output step."""
    dt = float(np.diff(plan.t).max())
    for col, j in ((2, M.arm), (5, M.roll), (8, M.pitch)):
        assert np.abs(np.diff(plan.joints[:, col])).max() <= j.max_jerk * dt * (1 + 1e-6) + 2 * REST


def test_a_short_demand_is_followed_within_every_limit_and_ends_at_rest(short_problem):
    r = replay(short_problem, FollowSettings(deadline_s=1.0))  # a generous deadline: the same motion on any machine
    judged_clean(r.plan)
    ends_at_rest(r.plan)
    accelerations_continuous(r.plan)
    c = r.follower.counts
    assert c.stops == [(pytest.approx(6.0, abs=0.03), "the demand ended")] and c.rest_at is not None
    # it tracks: on the plateau at (0.5, 0.2, 2.5) g (2-4 s), from 1 s into it, within 0.05 g
    on = (r.plan.t > 3.0) & (r.plan.t < 4.0)
    assert np.abs(r.plan.g[on] - r.plan.g_ref[on]).max() < 0.05


@pytest.mark.parametrize("at", [1.0, 2.5, 4.3])
def test_a_stop_commanded_mid_flight_ends_at_rest_within_every_limit(short_problem, at):
    r = replay(short_problem, FollowSettings(deadline_s=1.0), stop_at=at)
    judged_clean(r.plan)
    ends_at_rest(r.plan)
    accelerations_continuous(r.plan)
    c = r.follower.counts
    assert c.stops[0] == (pytest.approx(at, abs=0.021), f"stop commanded at {at:g} s")
    t_stop = c.stops[0][0]
    assert c.rest_at is not None and c.rest_at - t_stop <= r.follower.stopper.horizon.n * r.follower.stopper.horizon.h
    mag = np.linalg.norm(r.plan.g, axis=1)
    after = r.plan.t >= t_stop
    assert mag[after].max() <= mag[np.argmax(after)] + 0.2  # no more than a small rise as the arm brakes


def test_departures_after_a_commanded_stop_name_the_stop_as_their_cause(short_problem):
    """A stop at 2.5 s leaves the demand's plateau of 2.5 g: each departure from then on gives the
    stop as its cause (before, the report said no cause was found), and a plan judged without
    the stops names none."""
    from htc_plan.planning import judged

    r = replay(short_problem, FollowSettings(deadline_s=1.0), stop_at=2.5)
    stops = tuple(r.follower.counts.stops)
    after = [d for d in judged(short_problem, r.plan, stops=stops).reading.departures if d.end_s >= 2.5]
    assert after and all(d.cause_text().startswith("the motion is being brought to rest from 2.50 s (stop commanded")
                         for d in after)
    plain = judged(short_problem, r.plan).reading.departures
    assert not any(c.kind == "stop" for d in plain for c in d.causes)


def test_failed_cycles_fall_back_to_the_held_stop_and_keep_every_limit(short_problem):
    """Injected failures every 7th cycle: each one plays the next cycle of what is held (the last
    solution's), and the follower goes on tracking from there; the whole motion keeps every limit."""
    f = Follower(M, FollowSettings(deadline_s=1.0), short_problem_start(short_problem))
    demand = short_problem.demand
    for i in range(250):
        if i % 7 == 3:
            f.fail_next = "injected"
        sp = f.step(f.t, demand.sample(np.array([f.t]))[0])
        assert sp.status == ("fallback" if i % 7 == 3 else "tracking")
    assert f.counts.fallbacks == f.counts.reasons["injected"] == len([i for i in range(250) if i % 7 == 3])
    assert f.counts.stops == []
    plan = trace_plan(f, demand)
    judged_clean(plan)
    accelerations_continuous(plan)


def test_a_lone_fall_back_plays_the_last_solutions_next_cycle_and_a_second_the_stop(short_problem):
    """What a tracking cycle holds is the solution's next cycle and the stop after it (a Chain):
    a cycle that fails plays that next cycle (the jerks the solution had for it), and one that
    fails again the stop; then tracking goes on, every limit kept."""
    from htc_plan.follow.motion import Chain, Path, step

    f = Follower(M, FollowSettings(deadline_s=1.0), short_problem_start(short_problem))
    demand = short_problem.demand
    while f.t < 1.5:  # into the ramp from 1.4 g
        assert f.step(f.t, demand.sample(np.array([f.t]))[0]).status == "tracking"
    held, plan, x = f.held, f.plan, f.x.copy()
    assert isinstance(held, Chain) and np.array_equal(held.x0, x)
    next_jerks = plan.at(0.0)[1]
    np.testing.assert_array_equal(held.first.u[0], next_jerks)
    f.fail_next = "injected"
    sp = f.step(f.t, demand.sample(np.array([f.t]))[0])
    assert sp.status == "fallback"
    np.testing.assert_allclose(f.x, step(x, next_jerks, f.settings.dt), atol=1e-12)
    np.testing.assert_allclose(sp.jerks, held.then.at(0.0)[1])  # in force from here: the stop's
    # the rest of the last solution goes on from here: the next cycle's warm start and candidate
    assert f.plan.offset == pytest.approx(plan.offset + f.settings.dt)
    np.testing.assert_allclose(f.plan.at(0.0)[0], f.x, atol=1e-9)
    stop = f.held
    assert isinstance(stop, Path) and stop.offset == 0.0 and np.array_equal(stop.x0, held.then.x0)
    np.testing.assert_array_equal(stop.u, held.then.u)
    f.fail_next = "injected"
    assert f.step(f.t, demand.sample(np.array([f.t]))[0]).status == "fallback"
    np.testing.assert_allclose(f.x, stop.at(f.settings.dt)[0], atol=1e-12)  # the stop's first cycle
    assert f.plan is None  # off the last solution: the next solve starts from the steady states
    while f.t < 4.0:
        assert f.step(f.t, demand.sample(np.array([f.t]))[0]).status == "tracking"
    plan = trace_plan(f, demand)
    judged_clean(plan)
    accelerations_continuous(plan)


def test_a_chain_reads_as_its_two_parts_one_after_the_other():
    """motion.Chain: states, jerks and the arm's turn of its first part, then of the second from
    where the first ends; one cycle on it is the second part."""
    from htc_plan.follow.motion import Chain, Path, step

    x = np.array([1.2, 0.3, 0.1, 0.0, 0.0, 0.2, 0.0, 0.0])
    dt, u1 = 0.02, np.array([0.5, -1.0, 2.0])
    first = Path(x, u1[None, :], dt)
    x2 = step(x, u1, dt)
    then = Path(x2, np.array([[-1.0, 0.5, 0.0], [0.3, 0.0, -0.4]]), 0.2)
    c = Chain(first, then)
    assert c.duration_s == pytest.approx(0.42) and np.array_equal(c.x0, x)
    for tau in (0.0, 0.01):
        np.testing.assert_allclose(c.at(tau)[0], step(x, u1, tau))
        np.testing.assert_array_equal(c.at(tau)[1], u1)
    for tau in (0.02, 0.1, 0.3, 0.42):
        np.testing.assert_allclose(c.at(tau)[0], then.at(tau - dt)[0])
    assert c.arm_turn(0.01) == pytest.approx(first.arm_turn(0.01))
    assert c.arm_turn(0.3) == pytest.approx(first.arm_turn(dt) + then.arm_turn(0.28))
    assert isinstance(c.later(dt), Path) and c.later(dt).offset == 0.0
    np.testing.assert_allclose(c.later(0.01).at(0.0)[0], step(x, u1, 0.01))
    assert c.rests_from() == pytest.approx(dt + then.rests_from())
    plan = c.plan(M, 200.0)
    assert plan.t[-1] == pytest.approx(0.42)
    np.testing.assert_allclose(plan.joints[-1, 1:], c.at(0.42)[0])


def test_a_motions_samples_are_its_states_one_by_one_and_its_arm_turn_the_integral_of_its_speed():
    """Path.joints and Chain.joints (what plan samples, all at once) against at() at each time
    (each state stepped from its node by declaration.integrate, not grid.dense's polynomials), and
    the arm's turn against a fine trapezoid of ψ̇ (to 1e-9 rad): a Chain, and past its end; a Path
    partly run (offset) and past its end, where the state is held and the arm turns on at its end
    speed; a Path run past its end already; no times, no rows."""
    from htc_plan.follow.motion import Chain, Path, step

    x = np.array([1.2, 0.3, 0.1, 0.0, 0.0, 0.2, 0.0, 0.0])
    u1 = np.array([0.5, -1.0, 2.0])
    then = Path(step(x, u1, 0.02), np.array([[-1.0, 0.5, 0.0], [0.3, 0.0, -0.4], [0.2, -0.1, 0.3]]), 0.2)
    chain = Chain(Path(x, u1[None, :], 0.02), then)
    for motion, span in ((chain, 0.62), (chain, 0.8), (then.later(0.13), 0.7), (then.later(0.8), 0.3)):
        tau = np.linspace(0.0, span, 40001)
        got = motion.joints(tau)
        want = np.array([motion.at(t)[0] for t in tau[::400]])
        np.testing.assert_allclose(got[::400, 1:], want, rtol=0, atol=1e-12)
        turn = np.concatenate([[0.0], np.cumsum(np.diff(tau) * (got[1:, 1] + got[:-1, 1]) / 2)])
        np.testing.assert_allclose(got[:, 0], turn, rtol=0, atol=1e-9)
        assert [motion.arm_turn(t) for t in (0.05, 0.3, span)] == pytest.approx(
            np.interp([0.05, 0.3, span], tau, got[:, 0]), abs=1e-9)
        assert motion.joints(np.empty(0)).shape == (0, 9)


def test_a_replays_samples_are_what_each_cycle_commanded_in_any_order(short_problem):
    """replay.sample (the times grouped by the cycle that commanded them) against each time's own
    cycle read one by one (its arm angle plus the turn since, and at()), to 1e-12, with the times
    shuffled: 9 samples a cycle, the cycles' starts among them."""
    from htc_plan.follow.replay import sample

    f = replay(short_problem, FollowSettings(deadline_s=1.0)).follower
    t = np.random.default_rng(7).permutation(np.arange(0.0, f.t, f.settings.dt / 9))
    starts = np.array([c for c, _, _ in f.trace])
    want = np.empty((len(t), 9))
    for i, ti in enumerate(t):
        c, psi, path = f.trace[max(int(np.searchsorted(starts, ti, side="right")) - 1, 0)]
        tau = min(ti - c, f.settings.dt)
        want[i] = [psi + path.arm_turn(tau), *path.at(tau)[0]]
    np.testing.assert_allclose(sample(f, t), want, rtol=0, atol=1e-12)


def test_lone_fall_backs_cost_the_tracking_little(short_problem):
    """Every 7th cycle failed: each plays the last solution's next cycle, so the largest G error
    over the demand stays within 0.02 g of the same replay without failures (playing the held
    stop's next cycle instead, as before the Chain, braked the arm each time)."""
    demand = short_problem.demand

    def largest_error(fail: bool) -> float:
        f = Follower(M, FollowSettings(deadline_s=1.0), short_problem_start(short_problem))
        for i in range(int(5.5 * f.settings.rate_hz)):
            if fail and i % 7 == 3:
                f.fail_next = "injected"
            f.step(f.t, demand.sample(np.array([f.t]))[0])
        plan = trace_plan(f, demand)
        return float(np.linalg.norm(plan.g - plan.g_ref, axis=1).max())

    assert largest_error(True) <= largest_error(False) + 0.02


def test_a_follower_that_keeps_failing_stops(short_problem, monkeypatch):
    """Every cycle's answer comes late (each cycle made 60 ms longer, its deadline 50 ms): each is
    a fall-back counted late, and after FALLBACK_S (0.5 s) of them, 25 at 50 Hz, the stop."""
    import time

    from htc_plan.follow import follower

    on_time = follower.Follower._try

    def late(self, preview):  # noqa: ANN001, ANN202
        reason = on_time(self, preview)
        time.sleep(0.06)
        return reason

    monkeypatch.setattr(follower.Follower, "_try", late)
    r = replay(short_problem, FollowSettings(deadline_s=0.05))
    c = r.follower.counts
    assert r.follower.max_fallbacks == 25
    assert c.fallbacks == c.late == c.reasons["late"] == 25 and set(c.reasons) == {"late"}
    assert c.stops[0][0] == pytest.approx(0.48) and c.stops[0][1] == "25 fall-backs in a row (late)"
    judged_clean(r.plan)
    ends_at_rest(r.plan)


def test_silence_starts_the_stop_after_the_watchdog_time(short_problem):
    f = Follower(M, FollowSettings(watchdog_s=0.3, deadline_s=1.0), short_problem_start(short_problem))
    for _ in range(50):  # 1 s of commands
        f.step(f.t, (0.0, 0.0, 1.4))
    last = f.t - f.settings.dt
    statuses = [f.step(f.t).status for _ in range(600)]
    when, why = f.counts.stops[0]
    assert why == "no command for 0.3 s" and when == pytest.approx(last + 0.3, abs=0.021)
    assert statuses[-1] == "at rest" and "stopping" in statuses
    plan = trace_plan(f, short_problem.demand)
    ends_at_rest(plan)
    accelerations_continuous(plan)


def short_problem_start(problem):  # noqa: ANN001
    from htc_plan.optimal.warmstart import initial_state

    return initial_state(problem)


def trace_plan(f, demand):  # noqa: ANN001
    from htc_plan.follow.replay import sample
    from htc_plan.model.plan import make_plan
    from htc_plan.model.problem import Method

    t = np.arange(0.0, f.t + 1e-9, 0.005)
    return make_plan(t, sample(f, t), demand.sample(np.minimum(t, demand.t[-1])), M, Method.FOLLOW)


def test_the_follow_verb_writes_plan_columns_and_summary_keys(tmp_path, short_problem):
    demand = tmp_path / "d.csv"
    rows = "\n".join(f"{t:g},{g[0]:g},{g[1]:g},{g[2]:g}" for t, g in zip(short_problem.demand.t,
                                                                         short_problem.demand.g, strict=True))
    demand.write_text("t,gx,gy,gz\n" + rows + "\n")
    out, plan_out = tmp_path / "follow", tmp_path / "plan"
    run = subprocess.run([sys.executable, "-m", "htc_plan.cli", "follow", str(demand), "--out", str(out),
                          "--stop-at", "3"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert "follower:" in run.stdout and "stop commanded at 3 s" in run.stdout
    subprocess.run([sys.executable, "-m", "htc_plan.cli", "plan", str(demand), "--out", str(plan_out),
                    "--method", "analytic", "--quiet"], check=False)
    header = (out / "plan.csv").read_text().splitlines()[0]
    assert header == (plan_out / "plan.csv").read_text().splitlines()[0]
    summary, planned = (json.loads((d / "summary.json").read_text()) for d in (out, plan_out))
    assert set(planned) <= set(summary) and summary["method"] == "follow" and summary["exit_code"] == 0
    f = summary["follow"]
    assert f["rate_hz"] == 50 and f["stops"] == [{"t_s": 3.0, "why": "stop commanded at 3 s"}]
    assert f["time_to_rest_s"] > 0 and set(f["compute_ms"]) == {"p50", "p99", "max"}
    errors = {"max_error_g", "rms_error_g", "max_error_in_range_g", "rms_error_in_range_g"}
    assert set(f["tracking"]) == errors and errors <= set(f["live_baseline"])
    assert f["tracking"]["max_error_in_range_g"] == f["tracking"]["max_error_g"]  # a demand inside every range
    assert "within the machine's G ranges" not in run.stdout


def test_realtime_paces_the_cycles_on_the_wall_clock(tmp_path):
    """--realtime: each cycle waits for its time, so the replay lasts at least the motion it
    commands on the wall clock (its cycles × 20 ms; unpaced, this 1.5 s demand and its stop take a
    few ms a cycle), and it still ends at rest within every limit."""
    demand = tmp_path / "d.csv"
    demand.write_text("t,gx,gy,gz\n0,0,0,1.4\n1.5,0,0,1.6\n")
    out = tmp_path / "follow"
    run = subprocess.run([sys.executable, "-m", "htc_plan.cli", "follow", str(demand), "--out", str(out),
                          "--realtime", "--quiet"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    f = json.loads((out / "summary.json").read_text())["follow"]
    assert f["cycles"] >= 75 and f["time_to_rest_s"] > 0
    assert f["wall_s"] >= (f["cycles"] - 1) / f["rate_hz"]


@pytest.mark.parametrize(("flag", "value", "rule"), [("--rate-hz", "0", "from 5 to 1000 Hz"),
                                                      ("--preview", "x", "from 0 to 10 s"),
                                                      ("--watchdog", "-1", "greater than 0")])
def test_bad_follow_options_are_one_line_and_exit_2_with_nothing_written(tmp_path, flag, value, rule):
    out = tmp_path / "out"
    run = subprocess.run([sys.executable, "-m", "htc_plan.cli", "follow", "problems/paper-verification.toml",
                          "--out", str(out), flag, value], capture_output=True, text=True)
    assert run.returncode == 2 and run.stderr.count("\n") == 1, run.stderr
    assert flag in run.stderr and value in run.stderr and rule in run.stderr
    assert not out.exists()


LIBRARY = sorted(p.stem for p in (Path(__file__).parents[1] / "problems").glob("*.toml")
                 if p.stem != "long-low-g-yajima")  # an hour of 1.4 g: 180,000 cycles


@pytest.mark.slow
@pytest.mark.parametrize("name", LIBRARY)
def test_replays_of_shipped_problems_keep_every_limit(name):
    """Every shipped problem (the hour-long one aside) replayed live: the motion commanded keeps
    every limit and ends at rest, with no deadline missed against a generous deadline (speed is
    measured in benchmarks/bench_follow.py, not here)."""
    from conftest import PROBLEMS

    from htc_plan.model.problem import load_problem

    problem = load_problem(PROBLEMS / f"{name}.toml")
    r = replay(problem, FollowSettings(deadline_s=1.0))
    judged_clean(r.plan)
    ends_at_rest(r.plan)
    assert r.follower.counts.late == 0


@pytest.mark.slow
def test_held_stops_from_states_reached_by_random_commands_keep_every_limit():
    """1,000 held stops, from the states random pilot-like commands lead to (seeded), each judged
    by the independent checker; and the last run's own stop ends at rest."""
    rng = np.random.default_rng(26)
    stops = []
    while len(stops) < 1000:
        f = Follower(M, FollowSettings(deadline_s=1.0))
        g = np.array([0.0, 0.0, 1.0])
        for i in range(int(rng.integers(100, 400))):
            if i % 25 == 0:  # a new pilot command every half second
                g = np.array([rng.uniform(-2, 2), rng.uniform(-1.5, 1.5), rng.uniform(1.0, 9.0)])
            f.step(f.t, g)
            if i % 5 == 0:
                stops.append(f.held)
    for held in stops[:1000]:
        assert judge_plan(held.plan(M, 200.0)) == []
        assert np.all(np.abs(held.at(held.duration_s)[0]) <= REST)


def test_a_follower_without_a_problem_is_plain_data():
    """The Python API: plain input (time, G) and output (a frozen setpoint of floats)."""
    f = Follower(M)
    sp = f.step(0.0, (0.0, 0.0, 1.5))
    assert len(sp.joints) == 9 and len(sp.g) == 3 and len(sp.jerks) == 3
    assert sp.status in ("tracking", "fallback") and sp.t == pytest.approx(0.02)
    assert all(isinstance(v, float) for v in (*sp.joints, *sp.g, *sp.jerks))


def test_the_tracking_step_is_finer_with_a_preview_up_to_a_number_of_intervals():
    """0.1 s without a preview; 0.05 s with one (1 s: 60 intervals over its 3 s horizon), coarser
    beyond 60 intervals (2 s: 4 s in 60); a step given is kept."""
    assert FollowSettings().control_step == 0.1 and FollowSettings(preview_s=1.0).control_step == 0.05
    assert FollowSettings(preview_s=2.0).control_step == pytest.approx(4.0 / 60)
    assert FollowSettings(preview_s=2.0, control_dt_s=0.2).control_step == 0.2
    f = Follower(M, FollowSettings(preview_s=1.0))
    assert (f.track.n, f.track.h) == (60, pytest.approx(0.05))


def test_bounds_at_the_end_of_a_horizon_hold_in_its_last_intervals_only():
    """Task.at_end: a named row's physical bounds in the last END_INTERVALS intervals (scaled as
    the solver sees them), the declared ones before; an unknown name is refused, and the
    shooting back-end, which does not take them, refuses them."""
    from htc_plan.optimal.backends import END_INTERVALS, Task, row_bounds
    from htc_plan.optimal.declaration import Terms, bounds, data, declared
    from htc_plan.optimal.grid import Grid

    k = data(M, 0.1, Terms())
    grid = Grid(0.0, 0.1, 6)
    task = Task(grid, k, np.zeros((6, 9)), np.zeros(8), at_end=(("arm.speed", -0.01, 0.02),))
    lo, hi = row_bounds(task, {})
    i = declared().row_names.index("arm.speed")
    scale = float(np.asarray(declared().scales(k)).ravel()[i])
    plain = bounds(k, {})
    assert np.allclose(lo[-END_INTERVALS:, i], -0.01 / scale) and np.allclose(hi[-END_INTERVALS:, i], 0.02 / scale)
    assert np.allclose(lo[:-END_INTERVALS], plain[0]) and np.allclose(hi[:-END_INTERVALS], plain[1])
    assert np.allclose(np.delete(lo[-1], i), np.delete(plain[0], i))
    with pytest.raises(ValueError, match="not a limit row"):
        row_bounds(Task(grid, k, np.zeros((6, 9)), np.zeros(8), at_end=(("arm.sped", 0, 1),)), {})


def test_bounds_from_an_interval_on_hold_there_and_in_every_interval_after():
    """Task.end_from: at_end's bounds from that interval to the end, the declared ones before."""
    from htc_plan.optimal.backends import Task, row_bounds
    from htc_plan.optimal.declaration import Terms, bounds, data, declared
    from htc_plan.optimal.grid import Grid

    k = data(M, 0.1, Terms())
    task = Task(Grid(0.0, 0.1, 6), k, np.zeros((6, 9)), np.zeros(8), at_end=(("arm.speed", -0.01, 0.02),), end_from=2)
    lo, hi = row_bounds(task, {})
    i = declared().row_names.index("arm.speed")
    scale = float(np.asarray(declared().scales(k)).ravel()[i])
    plain = bounds(k, {})
    assert np.allclose(lo[2:, i], -0.01 / scale) and np.allclose(hi[2:, i], 0.02 / scale)
    assert np.allclose(lo[:2], plain[0]) and np.allclose(hi[:2], plain[1])


def test_a_path_rests_from_its_first_node_after_which_every_node_is_at_rest():
    """Path.rests_from: the time from now of the node after the last one that moves; its
    duration where its end moves; 0 where it rests all along."""
    from htc_plan.follow.motion import Path

    u = np.zeros((5, 3))
    u[1, 0], u[2, 0] = 1.0, -1.0  # the arm's acceleration up over 0.1-0.2 s, back to 0 by 0.3 s: moving on
    path = Path(np.zeros(8), u, 0.1)
    assert path.rests_from() == path.duration_s  # it ends spinning
    u[3, 0], u[4, 0] = -1.0, 1.0  # ... and braked back to rest by 0.5 s
    at_end = Path(np.zeros(8), u[:4], 0.1)
    assert at_end.rests_from() == pytest.approx(at_end.duration_s)
    braked = Path(np.zeros(8), np.vstack([u, np.zeros((3, 3))]), 0.1)
    assert np.all(np.abs(braked.nodes[5:]) <= REST) and np.abs(braked.nodes[4]).max() > REST
    assert braked.rests_from() == pytest.approx(0.5) and braked.later(0.12).rests_from() == pytest.approx(0.38)
    assert Path(np.zeros(8), np.zeros((3, 3)), 0.1).rests_from() == 0.0


def test_a_paths_peak_g_is_the_highest_g_of_its_dense_samples():
    """horizon.peak_g against the largest |G| of the stop's own samples at 200 Hz, from now on
    (now on a sub-step's boundary or within one)."""
    from htc_plan.follow.horizon import Stopper, peak_g
    from htc_plan.optimal.warmstart import quasi_static

    path, _ = Stopper(M, max_iter=300).plan(quasi_static(M, np.array([[0.0, 0.0, 3.0]]))[0])
    for later in (path, path.later(0.31), path.later(1.3)):  # 0.31 s: within a sub-step of 0.025 s
        dense = float(np.linalg.norm(later.plan(M, 200.0).g, axis=1).max())
        assert peak_g(later, M) == pytest.approx(dense, abs=2e-3)


def test_the_row_check_holds_a_gentler_stop_onset_where_it_is_given():
    """RowCheck with a machine file's gentler onset (2 g/s on every axis, as factors): a stop
    from 6 g that keeps HTC-07's own onsets (up to 14.5 g/s along z) but not 2 g/s passes the
    plain check and fails the gentle one."""
    from htc_plan.follow.horizon import RowCheck, Stopper
    from htc_plan.model.machine import AXES
    from htc_plan.optimal.warmstart import quasi_static

    st = Stopper(M, max_iter=300)
    path, _ = st.plan(quasi_static(M, np.array([[0.0, 0.0, 6.0]]))[0])
    onset = np.abs(np.diff(path.plan(M, 200.0).g, axis=0)).max() * 200.0
    assert onset > 2.5
    hz = st.horizon
    gentle = {f"{a}.onset": 2.0 / axis.max_onset for a, axis in zip(AXES, M.axes, strict=True)}
    assert RowCheck(M, hz.h, hz.n).holds(path) and not RowCheck(M, hz.h, hz.n, gentle).holds(path)


def test_a_sooner_stop_cut_short_by_the_cycles_time_leaves_the_soonest_not_found_where_it_was():
    """Follower._sooner: a solve that ran out of the cycle's time says nothing about the node it
    tried (the search tries it again); one that ran out of iterations does (the node becomes
    the soonest not found). Out of range, a rest node is refused."""
    from htc_plan.follow.horizon import Stopper
    from htc_plan.model.status import SolverStatus
    from htc_plan.optimal.warmstart import quasi_static

    for status, moved in ((SolverStatus.TIME_LIMIT, False), (SolverStatus.MAX_ITERATIONS, True)):
        f = Follower(M, FollowSettings(deadline_s=1.0), quasi_static(M, np.array([[0.0, 0.0, 6.0]]))[0])
        f.step(f.t, (0.0, 0.0, 6.0))
        f.stop()
        tried = []

        def failing(x0, warm=None, max_iter=None, deadline=0.0, rest_from=None, duals=None, status=status,
                    tried=tried):
            tried.append(rest_from)
            return None, type("Sol", (), {"status": status})()

        f.stopper.plan = failing
        f.step(f.t)
        assert tried and (f._no_sooner > 0) is moved, (status, f._no_sooner)
    with pytest.raises(ValueError, match="rest_from"):
        Stopper(M).plan(np.zeros(8), rest_from=0)


def test_a_commanded_stop_from_nine_g_rests_about_as_soon_as_the_arms_braking_allows():
    """From a steady 9 g: the stop held while tracking rests at the end of its horizon (4.8 s);
    once commanded, sooner stops found by halving rest 1.46 s after it. The arm cannot stop
    sooner than its speed over its top acceleration (sqrt(sqrt(80) g / 8 m) / 2.82 rad/s² =
    1.17 s: the machine file's limits); the sooner stop is within 1.5 times that, keeps every
    limit, stays continuous in acceleration and never raises |G| more than SOONER_RISE_G."""
    from htc_plan.follow.follower import SOONER_RISE_G
    from htc_plan.follow.replay import sample
    from htc_plan.model.plan import make_plan
    from htc_plan.model.problem import Method
    from htc_plan.optimal.warmstart import quasi_static

    f = Follower(M, FollowSettings(deadline_s=1.0), quasi_static(M, np.array([[0.0, 0.0, 9.0]]))[0])
    for _ in range(25):
        f.step(f.t, (0.0, 0.0, 9.0))
    assert f.held.rests_from() > 4.0  # the held stop: its horizon's end
    t_stop = f.t
    f.stop()
    while f.counts.rest_at is None and f.t < t_stop + 10.0:
        f.step(f.t)
    took = f.counts.rest_at - t_stop
    braking = np.sqrt(np.sqrt(80.0) * M.gravity_m_per_s2 / M.arm_length_m) / M.arm.max_acceleration
    assert braking <= took <= 1.5 * braking, (took, braking)
    t = np.arange(0.0, f.t, 0.005)
    plan = make_plan(t, sample(f, t), np.tile([0.0, 0.0, 1.0], (len(t), 1)), M, Method.FOLLOW)
    judged_clean(plan)
    accelerations_continuous(plan)
    mag = np.linalg.norm(plan.g, axis=1)
    assert mag[t >= t_stop].max() <= 9.0 + SOONER_RISE_G


def test_a_stop_from_nine_g_ends_at_rest_and_keeps_every_limit():
    """The stop on its own, from the steady state at 9 g (cold: as a follower's first)."""
    from htc_plan.follow.horizon import Stopper
    from htc_plan.optimal.warmstart import quasi_static

    path, sol = Stopper(M, max_iter=300).plan(quasi_static(M, np.array([[0.0, 0.0, 9.0]]))[0])
    assert sol.converged and path is not None
    judged_clean(path.plan(M, 200.0))
    assert np.all(np.abs(path.at(path.duration_s)[0]) <= REST)


def test_the_rest_cost_is_the_time_integral_of_the_scaled_distance_from_rest():
    """declaration's "rest" term on a steady state: the arm at 1 rad/s and the cabin rolled by
    0.2 rad for T s cost w·T·((1/ψ̇ scale)² + 0.2²) (Simpson's rule is exact on a constant), and
    nothing where the weight is 0 (the term is not declared)."""
    from htc_plan.optimal.declaration import Terms, cost_terms, data, features, state_scale
    from htc_plan.optimal.vectors import State

    n, h, w = 5, 0.4, 7.0
    x = np.tile(State.pack(psi_d=1.0, psi_dd=0.0, phi=0.2, phi_d=0.0, phi_dd=0.0, theta=0.0, theta_d=0.0,
                           theta_dd=0.0), (n + 1, 1))
    terms = Terms(rest_weight=w)
    costs = cost_terms(x, np.zeros((n, 3)), np.zeros((n, 9)), data(M, h, terms), features(M, terms))
    scale = float(State.of(state_scale(M)).psi_d)
    assert costs["rest"] == pytest.approx(w * n * h * ((1.0 / scale) ** 2 + 0.2**2), rel=1e-12)
    assert "rest" not in cost_terms(x, np.zeros((n, 3)), np.zeros((n, 9)), data(M, h, Terms()), features(M, Terms()))


def test_the_steady_cost_is_the_time_integral_of_the_arms_acceleration_and_the_cabins_rates():
    """declaration's "steady" term over one short interval (h = 0.1 ms, the state all but constant
    over it): the arm accelerating at 0.5 rad/s² and roll turning at 0.3 rad/s cost
    w·h·((0.5/ψ̈ scale)² + (0.3/φ̇ scale)²), each over its state's scale; a steady spin (the cabin
    rolled but still) costs nothing."""
    from htc_plan.optimal.declaration import Terms, cost_terms, data, features, state_scale
    from htc_plan.optimal.vectors import State

    h, w = 1e-4, 3.0
    x = np.tile(State.pack(psi_d=1.0, psi_dd=0.5, phi=0.2, phi_d=0.3, phi_dd=0.0, theta=0.0, theta_d=0.0,
                           theta_dd=0.0), (2, 1))
    terms = Terms(steady_weight=w)
    sc = State.of(state_scale(M))
    cost = cost_terms(x, np.zeros((1, 3)), np.zeros((1, 9)), data(M, h, terms), features(M, terms))["steady"]
    assert cost == pytest.approx(w * h * ((0.5 / sc.psi_dd) ** 2 + (0.3 / sc.phi_d) ** 2), rel=1e-3)
    spin = x.copy()
    spin[:, 1] = spin[:, 3] = 0.0
    assert cost_terms(spin, np.zeros((1, 3)), np.zeros((1, 9)), data(M, h, terms), features(M, terms))["steady"] == 0.0


def test_the_live_baseline_sees_no_command_before_its_time(short_problem):
    """Causal: a demand changed from 3 s on leaves the baseline's motion up to 3 s as it was
    (the paper's forward march, no time reversal), and changes it after."""
    from dataclasses import replace

    from htc_plan.follow.baseline import live_baseline
    from htc_plan.model.demand import Demand

    t = short_problem.demand.grid(short_problem.rate_hz)
    g = short_problem.demand.sample(t)
    changed = g.copy()
    changed[t >= 3.0] = [0.0, 0.0, 4.0]
    a, b = (live_baseline(replace(short_problem, demand=Demand(t, x))) for x in (g, changed))
    before = a.t < 3.0 - 1e-9
    assert np.array_equal(a.joints[before], b.joints[before])
    assert not np.allclose(a.joints[~before], b.joints[~before])


def test_the_live_baseline_keeps_the_joint_limits_and_breaks_an_onset_limit_the_follower_keeps(verification_problem):
    """On the verification profile (a 3 g/s ramp to 6 g) the baseline's joints stay within their
    limits (judged from its angle columns), while its uncompensated tangential load breaks the
    Gx onset limit; the follower's plan of the same commands keeps every limit (the slow replay
    test) and the summary says both."""
    from htc_plan.follow.baseline import live_baseline

    plan = live_baseline(verification_problem)
    joints = {"arm.acceleration", "roll.acceleration", "pitch.acceleration", "arm.speed", "roll.angle", "pitch.angle"}
    assert [f for f in judge_plan(plan) if f.name in joints] == []
    assert "gx.onset" in [c.name for c in verify(plan, M).violated]


def test_the_forward_march_is_the_analytic_arm_where_g_only_rises_and_restarts_where_it_falls():
    """model.inverse.arm_march: on a rising |G| (no offset to reverse) it is arm_reversal itself;
    where |G| falls faster than 6.8 can follow it restarts at the quasi-static speed k^¼ (eq 6.9)."""
    from htc_plan.model.inverse import arm_k, arm_march, arm_reversal

    dt = 0.005
    t = np.arange(0.0, 4.0, dt)
    rising = np.column_stack([0 * t, 0 * t, 1.4 + np.minimum(t, 2.0)])
    k = arm_k(rising, M.arm_length_m, M.gravity_m_per_s2)
    assert np.array_equal(arm_march(k, dt)[0], arm_reversal(k, dt)[0])
    falling = np.column_stack([0 * t, 0 * t, np.where(t < 1.0, 6.0, 2.0)])
    k = arm_k(falling, M.arm_length_m, M.gravity_m_per_s2)
    w, a = arm_march(k, dt)
    after = t >= 1.0
    assert np.allclose(w[after], k[after] ** 0.25) and np.allclose(a[after], 0.0, atol=1e-12)


def test_a_machine_files_gentler_stop_onset_is_kept_through_the_stop(tmp_path):
    """[stop] onset_g_per_s = 2: a stop from the steady state at 6 g changes every G axis by at
    most 2 g/s (measured on the stop's own G at 200 Hz) and so takes at least (6 − 1)/2 s to
    reach 1 g; the file's key is checked as every machine key is, and written back."""
    from htc_plan.follow.horizon import Stopper
    from htc_plan.model.errors import ProblemError
    from htc_plan.model.machine import load_machine, machine_toml
    from htc_plan.optimal.warmstart import quasi_static

    path = tmp_path / "gentle.toml"
    text = (htc07_file().read_text() + "\n[stop]\nonset_g_per_s = 2.0\n")
    path.write_text(text)
    gentle = load_machine(path)
    assert gentle.stop_onset == 2.0 and "[stop]" in machine_toml(gentle)
    stop, _ = Stopper(gentle, onset_g_per_s=gentle.stop_onset, max_iter=300).plan(
        quasi_static(gentle, np.array([[0.0, 0.0, 6.0]]))[0])
    plan = stop.plan(gentle, 200.0)
    onset = np.abs(np.diff(plan.g, axis=0)).max(axis=0) * 200.0
    assert onset.max() <= 2.0 * 1.001, onset
    mag = np.linalg.norm(plan.g, axis=1)
    assert plan.t[np.argmax(mag < 1.01)] >= 2.5
    path.write_text(text.replace("onset_g_per_s = 2.0", "onset_g_per_s = -1"))
    with pytest.raises(ProblemError, match="onset_g_per_s"):
        load_machine(path)


def test_a_commanded_stop_on_a_machine_with_a_gentler_stop_onset_keeps_it_while_it_rests_sooner(tmp_path):
    """[stop] onset_g_per_s = 2, a follower at a steady 6 g told to stop: the sooner stops it
    finds keep the file's onset too (every G axis within 2 g/s on the commanded motion at 200 Hz),
    so |G| takes at least (6 − 1)/2 s to reach 1 g."""
    from htc_plan.follow.replay import sample
    from htc_plan.model.machine import load_machine
    from htc_plan.model.plan import achieved_g
    from htc_plan.optimal.warmstart import quasi_static

    path = tmp_path / "gentle.toml"
    path.write_text(htc07_file().read_text() + "\n[stop]\nonset_g_per_s = 2.0\n")
    gentle = load_machine(path)
    f = Follower(gentle, FollowSettings(deadline_s=1.0), quasi_static(gentle, np.array([[0.0, 0.0, 6.0]]))[0])
    for _ in range(10):
        f.step(f.t, (0.0, 0.0, 6.0))
    t_stop = f.t
    f.stop()
    while f.counts.rest_at is None and f.t < t_stop + 10.0:
        f.step(f.t)
    assert f.counts.rest_at is not None
    t = np.arange(t_stop, f.t, 0.005)
    joints = sample(f, t)
    g = achieved_g(joints, gentle)
    assert (np.abs(np.diff(g, axis=0)).max(axis=0) * 200.0).max() <= 2.0 * 1.001
    mag = np.linalg.norm(g, axis=1)
    assert t[np.argmax(mag < 1.01)] - t_stop >= 2.5


def htc07_file():  # noqa: ANN201
    from pathlib import Path

    import htc_plan

    return Path(htc_plan.__file__).parent / "machines" / "htc-07.toml"


@pytest.mark.slow
def test_a_stop_at_every_25th_cycle_of_a_replay_ends_at_rest_within_every_limit(verification_problem):
    """A stop pressed at any cycle runs the stop held there: at every 25th cycle of the
    verification replay, the last second commanded before it and that stop to rest, as one
    motion, keep every limit (verify and the independent checker) and end at rest."""
    from htc_plan.follow.replay import sample
    from htc_plan.model.plan import make_plan
    from htc_plan.model.problem import Method
    from htc_plan.optimal.warmstart import initial_state

    p = verification_problem
    f = Follower(M, FollowSettings(deadline_s=1.0), initial_state(p), float(p.demand.t[0]))
    checked = 0
    while f.t < float(p.demand.t[-1]):
        f.step(f.t, p.demand.sample(np.array([f.t]))[0])
        if f.counts.cycles % 25 or f.t < 1.0:
            continue
        held = f.held  # a Path or a Chain: read the same way
        t = np.arange(f.t - 1.0, f.t + held.duration_s, 0.005)
        before = t < f.t
        joints = np.empty((len(t), 9))
        joints[before] = sample(f, t[before])
        joints[~before] = held.joints(t[~before] - f.t)
        joints[~before, 0] += f.psi
        plan = make_plan(t, joints, np.tile([0.0, 0.0, 1.0], (len(t), 1)), M, Method.FOLLOW)
        judged_clean(plan)
        assert np.all(np.abs(joints[-1, 1:]) <= REST)
        checked += 1
    assert checked >= 110


@pytest.mark.slow
def test_a_demand_beyond_the_machines_range_is_followed_at_the_nearest_it_can_give():
    """Gx ramped to 12 g (HTC-07's range ends at 10 g), previewed 0.5 s: the follower holds Gx
    near its bound (tracking the demand brought within reach) instead of falling back until it
    stops, and keeps every limit."""
    from htc_plan.model.demand import Demand
    from htc_plan.model.problem import Problem

    t = np.array([0.0, 1.0, 4.0, 8.0])
    g = np.array([[0.0, 0.0, 1.4], [0.0, 0.0, 1.4], [12.0, 0.0, 1.0], [12.0, 0.0, 1.0]])
    r = replay(Problem("beyond", M, Demand(t, g)), FollowSettings(preview_s=0.5, deadline_s=1.0))
    assert [why for _, why in r.follower.counts.stops] == ["the demand ended"]
    held = (r.plan.t > 5.0) & (r.plan.t <= 8.0)
    assert r.plan.g[held, 0].min() > 9.5
    judged_clean(r.plan)


@pytest.mark.slow
def test_a_held_level_is_followed_by_a_steady_spin_not_a_swing():
    """From rest at 1 g up to 1.4 g, held 12 s (the verification profile's start): |G| is met as
    well by the arm swinging to and fro (ψ̇⁴ + ψ̈² = k on an orbit, the cabin rolling and pitching
    with it) as by a steady spin; the follower spins steadily: the arm never reverses, and on the
    plateau it neither accelerates nor turns the cabin."""
    from htc_plan.model.demand import Demand
    from htc_plan.model.problem import Problem

    t = np.array([0.0, 2.0, 14.0])
    g = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.4], [0.0, 0.0, 1.4]])
    r = replay(Problem("plateau", M, Demand(t, g)), FollowSettings(deadline_s=1.0))
    speed = r.plan.column("psi_d")
    moving = np.abs(speed) > 1e-3
    assert np.all(np.sign(speed[moving]) == np.sign(speed[moving][0]))
    plateau = (r.plan.t > 6.0) & (r.plan.t < 14.0)
    for column in ("psi_dd", "phi_d", "theta_d"):
        assert np.abs(r.plan.column(column)[plateau]).max() < 0.02, column
