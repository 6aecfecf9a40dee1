"""The independent checker (tests/oracle.py) against what it must find and must not: the physics
it is written from, the paper's checkpoints, and plans with planted faults."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from oracle import g_cabin, judge, judge_csv, judge_plan, read_limits, second

from htc_plan.model.kinematics import cabin_g
from htc_plan.optimal.planner import plan_optimal

LIM = read_limits()
D, G = LIM.d, LIM.g
state = st.tuples(st.floats(-6, 6), st.floats(-4.5, 4.5), st.floats(-3, 3), st.floats(-7, 7), st.floats(-7, 7))


@settings(max_examples=200, deadline=None)
@given(state)
def test_length_is_the_arm_load_alone(s):
    """model.md, eqs 5.1-5.3: |G|² = Gx0² + Gy0² + 1 whatever the arm angle, roll and pitch."""
    psi, w, a, phi, theta = (np.array([v]) for v in s)
    gs = g_cabin(psi, w, a, phi, theta, D, G)[0]
    assert gs @ gs == pytest.approx((D * w[0] ** 2 / G) ** 2 + (D * a[0] / G) ** 2 + 1.0, rel=1e-12)


@settings(max_examples=200, deadline=None)
@given(state)
def test_earth_frame_derivation_equals_eq_5_3(s):
    """The oracle's G (specific force in the Earth frame, rotated into the cabin) and htc_plan's
    eq 5.3, written from the paper: two derivations, one answer."""
    psi, w, a, phi, theta = (np.array([v]) for v in s)
    ours = g_cabin(psi, w, a, phi, theta, D, G)[0]
    assert np.allclose(ours, np.ravel(cabin_g(w, a, phi, theta, D, G)), rtol=0, atol=1e-12)


def test_at_rest_and_turning_slowly():
    """A pilot at rest reads (0, 0, +1); arm acceleration alone is a load along x (tangential),
    arm speed alone along y (to the hub), at zero roll and pitch."""
    z = np.zeros(1)
    assert np.allclose(g_cabin(z, z, z, z, z, D, G), [[0, 0, 1]])
    assert np.allclose(g_cabin(z, z, z + 1.0, z, z, D, G), [[D / G, 0, 1]])
    assert np.allclose(g_cabin(z, z + 1.0, z, z, z, D, G), [[0, D / G, 1]])


@pytest.mark.parametrize(("speed", "level"), [(1.104, 1.41), (2.693, 6.0)])
def test_checkpoints_of_the_verification_profile(speed, level):
    """Section 7 of the paper (checkpoints in model.md, section 7): steady arm speeds of
    1.104 rad/s at the 1.41 g baseline and 2.693 rad/s at 6 g. A steady run at that speed, the
    roll swung out so that Gy = 0, judged from its angles alone: Gz is the level, within 0.002 g,
    and the run keeps every limit of HTC-07."""
    t = np.arange(0.0, 2.0, 0.005)
    psi = speed * t
    phi = np.full_like(t, np.arctan(D * speed**2 / G))
    theta = np.zeros_like(t)
    gs = g_cabin(psi[1:-1], (psi[2:] - psi[:-2]) / 0.01, second(t, psi), phi[1:-1], theta[1:-1], D, G)
    assert np.abs(gs[:, :2]).max() < 1e-9
    assert gs[:, 2] == pytest.approx(level, abs=0.002)
    assert judge(t, psi, phi, theta, LIM) == []


def test_second_difference_on_an_uneven_grid():
    """On any grid the second difference of a parabola is its acceleration exactly."""
    t = np.cumsum(np.random.default_rng(1).uniform(0.001, 0.01, 50))
    assert np.allclose(second(t, 1.5 * t**2 - t), 3.0, rtol=0, atol=1e-8)


@pytest.fixture(scope="module")
def good_plan(short_problem):
    plan = plan_optimal(short_problem)
    assert plan.solver.success
    return plan


def test_a_plan_within_its_limits_passes(good_plan):
    assert judge_plan(good_plan) == []


def test_a_planted_pitch_rate_jump_is_found(good_plan):
    """The issue's fault: the pitch rate jumps from one sample to the next (there by 0.04 rad/s)
    where the acceleration column stays within its limit. A jump of 0.05 rad/s the way the cabin
    already accelerates is 10 rad/s² on top, beyond 8 rad/s² whatever the plan did there."""
    t = good_plan.t
    k = int(np.searchsorted(t, 3.0))
    theta = good_plan.column("theta").copy()
    theta[k:] += np.copysign(0.05, second(t, theta)[k - 1]) * (t[k:] - t[k])
    found = judge(t, good_plan.column("psi"), good_plan.column("phi"), theta, LIM)
    names = {f.name for f in found}
    assert "pitch.acceleration" in names
    f = next(f for f in found if f.name == "pitch.acceleration")
    assert f.time_s == pytest.approx(t[k]) and abs(f.value) > 8.0


def test_a_planted_arm_speed_step_is_found(good_plan):
    """A 0.02 rad/s step of the arm speed: 4 rad/s² of arm acceleration over one sample, and a
    tangential load step, (d/g)·4 = 3.3 g in 5 ms, on the onset rates."""
    t = good_plan.t
    k = int(np.searchsorted(t, 2.0))
    psi = good_plan.column("psi").copy()
    psi[k:] += 0.02 * (t[k:] - t[k])
    names = {f.name for f in judge(t, psi, good_plan.column("phi"), good_plan.column("theta"), LIM)}
    assert "arm.acceleration" in names and names & {"gx.onset", "gz.onset"}


def test_ranges_of_angles_speed_and_g():
    """A steady run past HTC-07's top arm speed (4.42 rad/s) breaks the speed and, at 17 g,
    the +16 g Gz ceiling; a pitch angle beyond 2π breaks the pitch range."""
    t = np.arange(0.0, 1.0, 0.005)
    speed = 4.6
    psi, theta = speed * t, np.zeros_like(t)
    phi = np.full_like(t, np.arctan(D * speed**2 / G))
    names = {f.name for f in judge(t, psi, phi, theta, LIM)}
    assert {"arm.speed", "gz.range"} <= names
    names = {f.name for f in judge(t, 0 * t, 0 * t, np.full_like(t, 6.3), LIM)}
    assert names == {"pitch.angle"}


def test_reads_a_plan_file(good_plan, tmp_path):
    path = tmp_path / "plan.csv"
    path.write_text(good_plan.to_csv_text())
    assert judge_csv(path) == []
    theta = good_plan.column("theta").copy()
    theta[300] += 1e-3  # one sample off by 1 mrad: ±40 rad/s² in its second differences
    joints = good_plan.joints.copy()
    joints[:, 6] = theta
    path.write_text(good_plan.__class__(good_plan.t, joints, good_plan.g, good_plan.g_ref, "file").to_csv_text())
    assert "pitch.acceleration" in {f.name for f in judge_csv(path)}
