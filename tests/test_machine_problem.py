"""Machine files, problem files and demand CSVs: the values they give and the errors they raise."""

import numpy as np
import pytest

from htc_plan.model.errors import ProblemError
from htc_plan.model.machine import load_machine
from htc_plan.model.problem import load_problem


def test_htc07_tables(htc07):
    """model.md's tables, from the paper's sections 1 and 3 and Table 1."""
    assert htc07.arm_length_m == 8.0 and htc07.gravity_m_per_s2 == 9.81
    joints = (htc07.arm, htc07.roll, htc07.pitch)
    assert tuple(j.max_acceleration for j in joints) == (2.82, 5, 8)
    assert (htc07.gz.min_g, htc07.gz.max_g, htc07.gz.max_onset) == (-3, 16, 14.5)
    assert (htc07.gx.max_g, htc07.gx.max_onset, htc07.gy.max_g, htc07.gy.max_onset) == (10, 10, 6, 6)
    assert htc07.roll.max_angle == pytest.approx(2 * np.pi)
    # model.md: |G| = 16 needs ψ̇ = sqrt(sqrt(16² − 1)·g/d_A) ≈ 4.42 rad/s
    assert htc07.max_g_magnitude == pytest.approx(16.0, abs=0.05)  # 4.42 is rounded: 15.96 g


MACHINE = """
name = "test"
arm_length_m = 8.0
[arm]
max_speed_rad_per_s = 4.42
max_acceleration_rad_per_s2 = 2.82
[roll]
min_angle_rad = -6.0
max_angle_rad = 6.0
max_acceleration_rad_per_s2 = 5.0
[pitch]
min_angle_rad = -6.0
max_angle_rad = 6.0
max_acceleration_rad_per_s2 = 8.0
[gx]
min_g = -10.0
max_g = 10.0
max_onset_g_per_s = 10.0
[gy]
min_g = -6.0
max_g = 6.0
max_onset_g_per_s = 6.0
[gz]
min_g = -3.0
max_g = 16.0
max_onset_g_per_s = 14.5
"""


@pytest.mark.parametrize("old, new, key, rule", [
    ("arm_length_m = 8.0", "arm_length_m = -8.0", "arm_length_m", "greater than 0"),
    ("arm_length_m = 8.0", "arm_length_m = nan", "arm_length_m", "finite"),
    ("min_g = -3.0", "min_g = 20.0", "gz.max_g", "greater than min_g"),
    ("max_onset_g_per_s = 6.0", "max_onset_g_per_s = 0.0", "gy.max_onset_g_per_s", "greater than 0"),
    ("max_angle_rad = 6.0\nmax_acceleration_rad_per_s2 = 5.0", "max_angle_rad = -7.0\n"
     "max_acceleration_rad_per_s2 = 5.0", "roll.max_angle_rad", "greater than min_angle_rad"),
    ("max_speed_rad_per_s", "max_sped_rad_per_s", "arm.max_sped_rad_per_s", "did you mean"),
])
def test_bad_machine_values(tmp_path, old, new, key, rule):
    path = tmp_path / "m.toml"
    path.write_text(MACHINE.replace(old, new, 1))
    with pytest.raises(ProblemError) as exc:
        load_machine(path)
    assert exc.value.key == key and rule in exc.value.rule and str(path) in exc.value.line()


def test_good_machine_file(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text(MACHINE)
    assert load_machine(path).name == "test"


def test_verification_profile_segments(verification_problem):
    """Section 7 with our holds: 0.2 g/s to 1.41 g (2.05 s), 20 s, 3 g/s to 6 g (1.53 s), 15 s,
    3 g/s back (1.53 s), 20 s."""
    d = verification_problem.demand
    assert d.duration_s == pytest.approx(2.05 + 20 + 4.59 / 3 * 2 + 15 + 20)
    g = d.sample(np.array([0.0, 1.0, 10.0, 22.05 + 0.5, 30.0, 50.0]))
    assert np.allclose(g[:, 2], [1.0, 1.2, 1.41, 2.91, 6.0, 1.41])
    assert np.all(g[:, :2] == 0.0)
    assert verification_problem.rate_hz == 200.0


def test_csv_demand_resampled(tmp_path):
    path = tmp_path / "d.csv"
    path.write_text("t,gx,gy,gz\n0,0,0,1.5\n0.7,0,0,2.0\n3.1,1,0,2.0\n")
    p = load_problem(path)
    t = p.demand.grid(p.rate_hz)
    assert t[1] - t[0] == pytest.approx(0.005) and t[-1] == pytest.approx(3.1)
    assert p.demand.sample(np.array([0.35]))[0, 2] == pytest.approx(1.75)
    assert p.machine.name == "HTC-07"


@pytest.mark.parametrize("text, key, rule", [
    ("t,gx,gy,gz\n0,0,0,1\n0,0,0,2\n", "line 3, t", "time must increase"),
    ("t,gx,gz\n0,0,1\n1,0,2\n", "line 1", "lacks column(s) gy"),
    ("t,gx,gy,gz\n0,0,0,1\n1,0,x,2\n", "line 3, gy", "must be a number"),
    ("t,gx,gy,gz\n0,0,0,1\n1,0,0,inf\n", "line 3, gz", "finite"),
    ("", "", "empty"),
])
def test_bad_csv(tmp_path, text, key, rule):
    path = tmp_path / "d.csv"
    path.write_text(text)
    with pytest.raises(ProblemError) as exc:
        load_problem(path)
    assert exc.value.key == key and rule in exc.value.rule


PROBLEM = """
name = "p"
[demand]
[[demand.gz]]
level_g = 3.0
onset_g_per_s = 1.0
hold_s = 5.0
"""


@pytest.mark.parametrize("old, new, key, rule", [
    ("onset_g_per_s = 1.0", "onset_g_per_s = 0.0", "demand.gz[0].onset_g_per_s", "greater than 0"),
    ("onset_g_per_s = 1.0", "onset_rate = 1.0", "demand.gz[0].onset_rate", "did you mean 'onset_g_per_s'"),
    ("onset_g_per_s = 1.0", "", "demand.gz[0].onset_g_per_s", "is required"),
    ("hold_s = 5.0", "hold_s = -5.0", "demand.gz[0].hold_s", "must not be negative"),
    ('name = "p"', 'name = "p"\nrate_hz = "fast"', "rate_hz", "must be a number"),
    ('name = "p"', 'name = "p"\nmachine = "HTC-99"', "machine", "HTC-07"),
    ('name = "p"', 'name = "p"\n[planner]\nmethod = "magic"', "planner.method", "one of"),
    ("level_g = 3.0", "level_g = [3.0", "", "TOML syntax error"),
])
def test_bad_problem(tmp_path, old, new, key, rule):
    path = tmp_path / "p.toml"
    path.write_text(PROBLEM.replace(old, new, 1))
    with pytest.raises(ProblemError) as exc:
        load_problem(path)
    assert exc.value.key == key and rule in exc.value.rule


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_demand_knots_are_np_uniques(seed):
    """demand._distinct (sorted distinct times, without np.unique's import of numpy.ma) is
    np.unique on the knot times of segment demands: repeated step times and ties included."""
    from htc_plan.model.demand import _distinct

    rng = np.random.default_rng(seed)
    t = np.round(rng.uniform(0, 50, 200), 1)
    assert np.array_equal(_distinct(t), np.unique(t))
    assert np.array_equal(_distinct(np.array([3.0])), np.array([3.0]))
