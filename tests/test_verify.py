"""verify(): limit checks on the dense grid and tracking errors."""

import numpy as np
import pytest

from htc_plan.checks.diagnose import diagnose
from htc_plan.checks.verify import check_range, verify
from htc_plan.model.demand import Demand
from htc_plan.model.plan import JOINT_COLUMNS, make_plan
from htc_plan.model.problem import Problem


def test_check_range_windows_binding_margin():
    t = np.arange(10.0)
    x = np.array([0, 1, 5, 6, 2, 0, -4.96, 0, 7, 0.0])
    c = check_range("q", "u", t, x, -5.0, 5.0)
    assert c.violated and c.peak == 7.0 and c.peak_time_s == 8.0 and c.margin == -2.0
    assert c.windows == ((3.0, 3.0), (8.0, 8.0))
    b = check_range("q", "u", t, np.clip(x, -4.96, 4.96), -5.0, 5.0)
    assert b.binding and not b.violated and b.margin == pytest.approx(0.04)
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
    return make_plan(t, joints, np.tile([0.0, 0.0, g0], (n, 1)), machine, "test")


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
    v = verify(make_plan(p.t, joints, p.g_ref, htc07, "test"), htc07)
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
