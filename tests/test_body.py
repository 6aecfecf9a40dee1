"""What the trainee feels: G at body points, the vestibular load, and demands given at a body point."""

import json
from pathlib import Path

import numpy as np
import pytest

from htc_plan.checks.vestibular import vestibular
from htc_plan.cli import main
from htc_plan.model.errors import ProblemError
from htc_plan.model.machine import default_machine
from htc_plan.model.plan import achieved_g, cabin_motion
from htc_plan.model.problem import load_problem

M = default_machine()
ROOT = Path(__file__).resolve().parents[1]
STEADY = """
[demand]
start_g = [0.0, 0.0, 3.0]
{point}
[[demand.gz]]
level_g = 3.0
onset_g_per_s = 1.0
hold_s = 4.0
"""


def write(tmp_path, point=""):
    (tmp_path / "p.toml").write_text(STEADY.format(point=point))
    return tmp_path / "p.toml"


def test_htc07_points_and_defaults():
    """Head at the gimbal centre (the paper), heart 0.3 m below the eyes, feet forward and below
    (our choice, reasoned in htc-07.toml)."""
    assert M.point("head") == (0.0, 0.0, 0.0) and M.point("heart") == (0.0, 0.0, -0.3)
    assert M.point("feet")[2] < -1.0


def test_a_steady_spin_has_no_cross_coupling_and_a_g_gradient(tmp_path):
    """At a steady 3 g the cabin turns with the arm only: ω is the arm's rate, no cross-coupled
    term, and the heart 0.3 m down the body feels the centripetal load of its distance from the
    vertical through the head: ψ̇²·0.3·sin(ε)/g more, ε the body axis's tilt from the vertical
    (cos ε = cos φ·cos θ, the (z, z) entry of the cabin → Earth rotation)."""
    p = load_problem(write(tmp_path))
    from htc_plan.optimal.planner import plan_optimal

    plan = plan_optimal(p)
    motion = cabin_motion(plan.joints)
    w = np.sqrt(sum(motion[f"omega_{a}"] ** 2 for a in "xyz"))
    assert np.allclose(w, plan.column("psi_d"), atol=1e-6)
    assert np.abs([motion[f"coupled_{a}"] for a in "xyz"]).max() < 1e-6
    heart = achieved_g(plan.joints, M, M.point("heart"))
    centre = achieved_g(plan.joints, M)
    tilt = np.sqrt(1 - (np.cos(plan.column("phi")) * np.cos(plan.column("theta"))) ** 2)
    gradient = plan.column("psi_d") ** 2 * 0.3 * tilt / M.gravity_m_per_s2
    assert np.allclose(np.linalg.norm(heart - centre, axis=1), gradient, atol=1e-6)
    v = vestibular(plan)
    assert v.measure("|coupled|").peak < 1e-6 and v.measure("|coupled|").time_above_s == 0.0
    assert v.measure("|omega|").peak == pytest.approx(plan.column("psi_d").max(), rel=1e-6)


def test_a_plans_cabin_motion_is_computed_once_and_read_only(short_problem):
    """Plan.motion is cabin_motion of its joints, computed on first use and then the same arrays
    for every reader (read-only, so that none can change another's); a changed plan has its own."""
    from dataclasses import replace

    from htc_plan.planners.analytic import plan_analytic

    plan = plan_analytic(short_problem)
    motion = plan.motion
    assert motion is plan.motion and motion.keys() == cabin_motion(plan.joints).keys()
    assert all(np.array_equal(v, cabin_motion(plan.joints)[k]) for k, v in motion.items())
    with pytest.raises(ValueError):
        motion["omega_x"][0] = 1.0
    other = replace(plan, joints=plan.joints * 0.5)
    assert not np.array_equal(other.motion["omega_x"], motion["omega_x"])


@pytest.mark.slow
def test_a_demand_at_the_heart_is_tracked_there(tmp_path):
    """[demand] point = "heart": the plan's gx, gy, gz are G at the heart and track the demand;
    the CSV carries G at every named point and the cabin's motion; summary.json says so."""
    out = tmp_path / "out"
    assert main(["plan", str(write(tmp_path, 'point = "heart"')), "--out", str(out), "--quiet"]) == 0
    header = (out / "plan.csv").read_text().split("\n", 1)[0].split(",")
    assert header[16:] == ["gx_head", "gy_head", "gz_head", "gx_heart", "gy_heart", "gz_heart", "gx_feet",
                           "gy_feet", "gz_feet", "omega_x", "omega_y", "omega_z", "alpha_x", "alpha_y", "alpha_z"]
    d = np.genfromtxt(out / "plan.csv", delimiter=",", names=True)
    assert np.allclose(d["gz"], d["gz_heart"]) and not np.allclose(d["gz"], d["gz_head"], atol=1e-3)
    assert np.abs(d["gz"] - d["gz_ref"]).max() < 1e-4
    joints = np.column_stack([d[c] for c in header[1:10]])
    for name, r in M.points:  # each point's columns are body_g there (written from one ω, α), to the float
        assert np.array_equal(np.column_stack([d[f"{a}_{name}"] for a in ("gx", "gy", "gz")]),
                              achieved_g(joints, M, r)), name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["point"]["name"] == "heart" and summary["point"]["offset_m"] == [0.0, 0.0, -0.3]
    assert summary["vestibular"]["measures"]["|omega|"]["peak"] > 0


def test_point_inputs(tmp_path):
    p = load_problem(write(tmp_path, "point_m = [0.1, 0.0, -0.5]"))
    assert p.point == "custom" and p.point_m == (0.1, 0.0, -0.5)
    for text, key in (('point = "knee"', "point"), ('point = "heart"\npoint_m = [0, 0, 0]', "point_m"),
                      ("point_m = [0, 0, 9]", "point_m")):
        with pytest.raises(ProblemError) as err:
            load_problem(write(tmp_path, text))
        assert err.value.key.endswith(key)


CORNER = """
[demand]
start_g = [0.0, 0.0, 1.4]
[[demand.gz]]
level_g = 1.4
onset_g_per_s = 1.0
hold_s = 3.0
[[demand.gz]]
level_g = 4.0
onset_g_per_s = 3.0
hold_s = 4.0
[planner]
{planner}
"""


def corner(tmp_path, planner="", machine=None):
    text = CORNER.format(planner=planner)
    if machine is not None:
        text = f'machine = "{machine}"\n' + text
    (tmp_path / "c.toml").write_text(text)
    return load_problem(tmp_path / "c.toml")


def _angles(plan):
    cos = np.sum(plan.g * plan.g_ref, axis=1) / (np.linalg.norm(plan.g, axis=1) * np.linalg.norm(plan.g_ref, axis=1))
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


@pytest.mark.slow
def test_weighing_the_cross_coupling_trades_it_against_tracking(tmp_path):
    from htc_plan.optimal.planner import plan_optimal

    base, weighed = (plan_optimal(corner(tmp_path, w)) for w in ("", "coupled_weight = 0.1"))
    assert base.solver.success and weighed.solver.success
    cc = [vestibular(p).measure("|coupled|") for p in (base, weighed)]
    assert cc[1].rms < 0.8 * cc[0].rms and cc[1].peak < cc[0].peak
    err = [np.abs(p.g - p.g_ref).max() for p in (base, weighed)]
    assert err[1] > err[0]  # it costs tracking


def test_a_direction_cone_frees_the_direction_and_keeps_the_magnitude(tmp_path):
    """COHAM: within a 5° cone the direction of G costs nothing; |G| tracks better, and the
    misalignment stays within the cone (up to the smooth edge) where the demand is steady."""
    from htc_plan.optimal.planner import plan_optimal

    base, coned = (plan_optimal(corner(tmp_path, c)) for c in ("", "cone_deg = 5.0"))
    assert base.solver.success and coned.solver.success
    mag = [np.abs(np.linalg.norm(p.g, axis=1) - np.linalg.norm(p.g_ref, axis=1)).max() for p in (base, coned)]
    assert mag[1] < mag[0]
    assert _angles(coned).max() < 5.5 and _angles(coned).max() > _angles(base).max()


@pytest.mark.slow
def test_a_cabin_limit_on_cross_coupling_holds(tmp_path):
    """A machine limit on the cross-coupled angular acceleration is a named check of verify, and
    the optimal plan keeps it (where the plan without it does not)."""
    from htc_plan.checks.verify import verify
    from htc_plan.optimal.planner import plan_optimal

    free = plan_optimal(corner(tmp_path))
    peak = vestibular(free).measure("|coupled|").peak
    machine = (ROOT / "src" / "htc_plan" / "machines" / "htc-07.toml").read_text()
    limited = machine.replace("[arm]", f"[cabin]\nmax_cross_coupled_rad_per_s2 = {peak / 2}\n\n[arm]")
    (tmp_path / "m.toml").write_text(limited)
    p = corner(tmp_path, machine="m.toml")
    plan = plan_optimal(p)
    v = verify(plan, p.machine)
    assert plan.solver.success and v.ok and v.check("cabin.coupled").binding
    assert verify(free, p.machine).check("cabin.coupled").violated


@pytest.mark.slow
def test_compare_shows_a_setting_side_by_side(tmp_path, capsys):
    path = tmp_path / "c.toml"
    path.write_text(CORNER.format(planner=""))
    out = tmp_path / "out"
    assert main(["compare", str(path), "--vs", "coupled_weight=0.1", "--out", str(out)]) == 0
    table = capsys.readouterr().out
    assert "optimal coupled_weight=0.1" in table and "coupled rad/s²" in table
    rows = json.loads((out / "compare.json").read_text())["rows"]
    assert [r["method"] for r in rows][-1] == "optimal coupled_weight=0.1"
    assert rows[-1]["coupled_peak"] < rows[2]["coupled_peak"]
    assert (out / "optimal_coupled_weight=0.1" / "plan.csv").exists()
    assert main(["compare", str(path), "--vs", "speed=3"]) == 2
    assert main(["compare", str(path), "--vs", "cone_deg=90"]) == 2  # beyond what a problem file allows


def test_weighing_the_head_rate_lowers_it(tmp_path):
    from htc_plan.optimal.planner import plan_optimal

    base, weighed = (plan_optimal(corner(tmp_path, w)) for w in ("", "rate_weight = 1.0"))
    assert weighed.solver.success
    rates = [vestibular(p).measure("|omega|") for p in (base, weighed)]
    assert rates[1].rms < rates[0].rms


def test_a_cabin_rate_limit_holds(tmp_path):
    from htc_plan.checks.verify import verify
    from htc_plan.optimal.planner import plan_optimal

    free = plan_optimal(corner(tmp_path))
    peak = vestibular(free).measure("|omega|").peak
    machine = (ROOT / "src" / "htc_plan" / "machines" / "htc-07.toml").read_text()
    (tmp_path / "m.toml").write_text(machine.replace("[arm]", f"[cabin]\nmax_rate_rad_per_s = {0.97 * peak}\n\n[arm]"))
    p = corner(tmp_path, machine="m.toml")
    plan = plan_optimal(p)
    v = verify(plan, p.machine)
    assert plan.solver.success and v.ok and v.check("cabin.rate").binding
    assert verify(free, p.machine).check("cabin.rate").violated
