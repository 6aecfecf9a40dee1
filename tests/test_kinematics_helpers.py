"""Kinematics helpers that a mutation run found untested (benchmarks/mutation.py), checked against
the paper's numbers and against the independent checker (tests/oracle.py)."""

import numpy as np
import pytest
from oracle import g_cabin

from htc_plan.model.kinematics import steady_arm_speed, steady_roll

D, G = 8.0, 9.81


@pytest.mark.parametrize(("level", "speed"), [(1.41, 1.104), (6.0, 2.693), (16.0, 4.425)])
def test_steady_arm_speed_at_the_checkpoints(level, speed):
    """Section 7 of the paper (model.md): 1.104 rad/s at 1.41 g, 2.693 rad/s at 6 g; and HTC-07's
    top speed from its 16 g ceiling, sqrt(sqrt(16² − 1)·g/d) = 4.425 rad/s (4.42 in the machine file)."""
    assert steady_arm_speed(np.array([level]), D, G)[0] == pytest.approx(speed, abs=0.002)


def test_steady_arm_speed_gives_its_load_and_none_below_1_g():
    """At that speed and the swing-out roll, the oracle's G is (0, 0, |G|); at |G| <= 1 the arm
    stands still (no motion gives less than 1 g)."""
    levels = np.array([0.0, 0.5, 1.0, 1.2, 3.0, 9.0, 15.0])
    w = steady_arm_speed(levels, D, G)
    assert np.all(w[:3] == 0.0)
    z = np.zeros_like(w)
    gs = g_cabin(z, w, z, steady_roll(w, D, G), z, D, G)
    assert np.allclose(gs[3:], np.column_stack([z, z, levels])[3:], atol=1e-12)


def test_symbols_get_casadi_functions():
    """A casadi symbol among the arguments selects casadi's sin and cos (numpy's dispatch on casadi
    values is deprecated, casadi issue #2959); plain numbers select numpy."""
    import casadi as ca

    from htc_plan.model.kinematics import _lib

    assert _lib(0.1, ca.SX.sym("x")) is ca and _lib(0.1, np.zeros(2)) is np
