"""verify(): limit checks on the dense grid and tracking errors."""

import numpy as np
import pytest

from htc_plan.checks.diagnose import diagnose
from htc_plan.checks.verify import check_range, verify
from htc_plan.model.demand import Demand
from htc_plan.model.machine import default_machine
from htc_plan.model.plan import JOINT_COLUMNS, achieved_g, make_plan
from htc_plan.model.problem import Problem


def test_check_range_windows_binding_margin():
    t = np.arange(10.0)
    x = np.array([0, 1, 5, 6, 2, 0, -4.96, 0, 7, 0.0])
    c = check_range("q", "u", t, x, -5.0, 5.0)
    assert c.violated and c.peak == 7.0 and c.peak_time_s == 8.0 and c.margin == -2.0
    assert c.windows == ((3.0, 3.0), (8.0, 8.0))
    b = check_range("q", "u", t, np.clip(x, -4.96, 4.96), -5.0, 5.0)  # within 1 % of the bound 5
    assert b.binding and not b.violated and b.margin == pytest.approx(0.04)
    assert b.binding_tolerance == pytest.approx(0.05) and b.binding_windows == ((2.0, 3.0), (6.0, 6.0), (8.0, 8.0))
    near = check_range("q", "u", t, np.clip(x, -4.94, 4.94), -5.0, 5.0)  # 1.2 % away: close, not at it
    assert not near.binding and near.margin == pytest.approx(0.06)
    ok = check_range("q", "u", t, x / 10, -5.0, 5.0)
    assert not ok.binding and not ok.violated and ok.windows == ()


def steady_plan(machine, psi_d=2.0, n=201, dt=0.005):
    """Constant arm speed with the free swing-out roll: no limit is anywhere near."""
    t = dt * np.arange(n)
    phi = np.arctan(machine.arm_length_m * psi_d**2 / machine.gravity_m_per_s2)
    cols = {c: np.zeros(n) for c in JOINT_COLUMNS}
    cols["psi"], cols["psi_d"], cols["phi"] = psi_d * t, np.full(n, psi_d), np.full(n, phi)
    joints = np.column_stack([cols[c] for c in JOINT_COLUMNS])
    g0 = np.hypot(machine.arm_length_m * psi_d**2 / machine.gravity_m_per_s2, 1.0)
    return make_plan(t, joints, np.tile([0.0, 0.0, g0], (n, 1)), machine, "file")


def test_steady_plan_keeps_every_limit(htc07):
    v = verify(steady_plan(htc07), htc07)
    assert v.ok and not v.binding
    assert v.error("|g|").max < 1e-12
    names = {c.name for c in v.checks}
    assert {"arm.acceleration", "roll.acceleration", "pitch.acceleration", "arm.speed", "roll.angle",
            "pitch.angle", "gx.range", "gy.range", "gz.range", "gx.onset", "gy.onset", "gz.onset",
            "g.magnitude"} <= names


def test_a_pitch_jump_breaks_onset_and_acceleration(htc07):
    p = steady_plan(htc07)
    joints = p.joints.copy()
    i = JOINT_COLUMNS.index("theta")
    joints[100:, i] = 0.3  # a pitch step of 0.3 rad between two samples
    joints[:, i + 1] = np.gradient(joints[:, i], p.t)
    joints[:, i + 2] = np.gradient(joints[:, i + 1], p.t)
    v = verify(make_plan(p.t, joints, p.g_ref, htc07, "file"), htc07)
    assert v.check("pitch.acceleration").violated and v.check("gx.onset").violated
    assert v.check("gx.onset").windows[0][0] == pytest.approx(p.t[100])
    assert v.error("gx").max > 0.5


def test_hypogravity_found_with_its_window(htc07):
    t = np.array([0.0, 5.0, 6.0, 8.0, 9.0, 12.0])
    g = np.array([[0, 0, 1.4], [0, 0, 1.4], [0, 0, 0.0], [0, 0, 0.0], [0, 0, 1.4], [0, 0, 1.4]])
    findings = diagnose(Problem("h", htc07, Demand(t, g)))
    hypo = [f for f in findings if f.kind == "hypogravity"]
    assert len(hypo) == 1 and hypo[0].worst == pytest.approx(0.0)
    (a, b), = hypo[0].windows
    assert 5.0 < a < 5.8 and 8.2 < b < 9.0  # |G| < 1 between 1.4 -> 0 crossing and back


def _smooth_plan(rate_hz=200.0, duration=4.0, backward=False):
    """A plan of a smooth pitch motion θ = 0.3·sin(t), columns either exact or by Euler's backward
    differences (as the analytic planner makes them)."""
    t = np.arange(0.0, duration + 1e-9, 1.0 / rate_hz)
    joints = np.zeros((len(t), len(JOINT_COLUMNS)))
    th = 0.3 * np.sin(t)
    if backward:
        rate = np.concatenate([[0.3], np.diff(th) * rate_hz])
        acc = np.concatenate([[0.0], np.diff(rate) * rate_hz])
    else:
        rate, acc = 0.3 * np.cos(t), -0.3 * np.sin(t)
    joints[:, JOINT_COLUMNS.index("theta")], joints[:, JOINT_COLUMNS.index("theta_d")] = th, rate
    joints[:, JOINT_COLUMNS.index("theta_dd")] = acc
    joints[:, JOINT_COLUMNS.index("psi_d")] = 1.0  # the arm turning steadily
    joints[:, JOINT_COLUMNS.index("psi")] = t
    return make_plan(t, joints, np.tile([0.0, 0.0, 1.2], (len(t), 1)), default_machine(), "file")


@pytest.mark.parametrize("backward", [False, True])
def test_consistent_columns_pass(backward):
    v = verify(_smooth_plan(backward=backward), default_machine())
    assert not any(c.violated for c in v.checks if c.name.endswith("consistency"))


def test_a_state_jump_its_derivative_does_not_explain_is_named():
    """The pitch rate jumps by 0.04 rad/s at one sample while the acceleration column stays smooth
    (the limited planner's hand-over defect): pitch.consistency breaks, there and then."""
    plan = _smooth_plan()
    joints = plan.joints.copy()
    i = 400
    joints[i:, JOINT_COLUMNS.index("theta_d")] += 0.04
    bad = make_plan(plan.t, joints, plan.g_ref, default_machine(), "file")
    c = verify(bad, default_machine()).check("pitch.consistency")
    assert c.violated and abs(c.windows[0][0] - plan.t[i]) < 0.011


def test_accelerations_are_judged_from_the_angles_too():
    """Angles that chatter by ±1 mrad from sample to sample need about 160 rad/s² at 200 Hz,
    whatever the acceleration column says: pitch.acceleration breaks."""
    plan = _smooth_plan()
    joints = plan.joints.copy()
    joints[:, JOINT_COLUMNS.index("theta")] += 1e-3 * (-1.0) ** np.arange(len(plan.t))
    v = verify(make_plan(plan.t, joints, plan.g_ref, default_machine(), "file"), default_machine())
    assert v.check("pitch.acceleration").violated and abs(v.check("pitch.acceleration").peak) > 100


def test_arm_onset_advice_never_suggests_the_baseline_it_starts_from():
    """A 1.4 g baseline with a fast onset: the advice names a higher baseline from which the arm
    could sustain the onset (and never 1.4 g itself), or none."""
    t = np.array([0.0, 2.0, 2.0 + 4.6 / 9.0, 6.0])
    g = np.array([[0, 0, 1.4], [0, 0, 1.4], [0, 0, 6.0], [0, 0, 6.0]])
    findings = [f for f in diagnose(Problem("b", default_machine(), Demand(t, g))) if f.kind == "arm-onset"]
    assert findings
    for f in findings:
        assert "1.4 g)" not in f.advice and "(e.g." not in f.advice
        if "baseline of at least" in f.advice:
            level = float(f.advice.split("baseline of at least ")[1].split(" g")[0])
            assert level > 1.4


def test_an_onset_that_only_the_speed_column_shows_is_caught():
    """The arm's acceleration column ramps at 10 rad/s³ (tangential Gx onset d·jerk/g = 8.2 g/s at
    zero roll and pitch, under HTC-07's 10 g/s), but its speed column switches at one sample from
    forward to backward differences, so the speed's own mean acceleration changes by two steps of
    jerk there: what the arm does has an onset near 16 g/s. Its columns still agree within the
    consistency tolerances; the onset check must see it (found by the independent checker of the
    tests on the limited planner, issue 14's stress run)."""
    machine = default_machine()
    dt, n, k = 0.005, 100, 50  # the acceleration within ±2.5 rad/s²
    t = dt * np.arange(n)
    acc = 10.0 * (t - t[k])  # jerk 10 rad/s³ through zero at t[k]
    speed = np.empty(n)
    speed[0] = 1.35
    for i in range(n - 1):  # forward Euler before k, backward from k on
        speed[i + 1] = speed[i] + dt * (acc[i] if i < k else acc[i + 1])
    psi = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * dt)])
    joints = np.zeros((n, 9))
    joints[:, 0], joints[:, 1], joints[:, 2] = psi, speed, acc
    v = verify(make_plan(t, joints, achieved_g(joints, machine), machine, "file"), machine)
    assert not v.check("arm.consistency").violated and not v.check("arm.acceleration").violated
    onset = v.check("gx.onset")
    assert onset.violated and abs(onset.peak) > 12.0 and abs(onset.peak_time_s - t[k]) < 3 * dt


@pytest.mark.parametrize("decimals", [6, 5])
def test_a_plan_file_rounded_to_fewer_decimals_still_verifies(short_problem, decimals, tmp_path):
    """Another program's plan file with 5 or 6 decimals: the second differences of its rounded
    angles are noise of up to 4·q/dt² (0.4 rad/s² at q = 1e-5, dt = 5 ms), which must not be
    taken for accelerations, onsets or disagreeing columns; the same motion at full precision
    keeps the strict check (no allowance for a plan computed here)."""
    from htc_plan.model.plan import read_plan_csv
    from htc_plan.optimal.planner import plan_optimal

    plan = plan_optimal(short_problem)
    assert verify(plan, short_problem.machine).ok and plan.rounding == (0.0,) * 9
    table = np.column_stack([plan.t, np.round(plan.joints, decimals), plan.g, plan.g_ref])
    path = tmp_path / "plan.csv"
    path.write_text(plan.to_csv_text().splitlines()[0] + "\n"
                    + "\n".join(",".join(f"{x:.{decimals}f}" for x in row) for row in table) + "\n")
    read = read_plan_csv(path)
    assert read.rounding == (10.0 ** -decimals,) * 9
    v = verify(read, short_problem.machine)
    assert v.ok, [(c.name, c.peak) for c in v.violated]
