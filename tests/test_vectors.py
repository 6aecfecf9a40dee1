"""The optimal planner's vectors read by name: each part indexes the vector it views, casadi or numpy."""

import casadi as ca
import numpy as np
import pytest

from htc_plan.model.machine import default_machine
from htc_plan.optimal import declaration
from htc_plan.optimal.vectors import NDATA, NPAR, NU, NX, Controls, Data, Reference, State


def test_the_parts_are_the_layouts_entries_in_order():
    """A state's parts are x[0] … x[7] as the declaration writes them, the controls' u[0] … u[2],
    an interval's demand p[0:3], p[3:6], p[6:9]; the sizes are the vectors' lengths."""
    assert (NX, NU, NPAR) == (8, 3, 9)
    s = State.of(np.arange(8.0))
    assert [s.psi_d, s.psi_dd, s.phi, s.phi_d, s.phi_dd, s.theta, s.theta_d, s.theta_dd] == list(range(8))
    assert s.roll == (2.0, 3.0, 4.0) and s.pitch == (5.0, 6.0, 7.0)
    j = Controls.of(np.arange(3.0))
    assert (j.psi_ddd, j.phi_ddd, j.theta_ddd) == (0.0, 1.0, 2.0)
    ref = Reference.of(np.arange(9.0))
    assert [list(ref.start), list(ref.mid), list(ref.end)] == [[0, 1, 2], [3, 4, 5], [6, 7, 8]]


def test_a_view_reads_casadi_symbols_and_numpy_rows():
    """On a casadi symbol a part is that symbol's entry (the same expression as indexing it); on
    numpy rows of states (n, 8) a part is a column."""
    x = ca.SX.sym("x", NX)
    assert ca.is_equal(State.of(x).theta, x[5])
    rows = np.arange(24.0).reshape(3, 8)
    assert np.array_equal(State.of(rows).phi_d, rows[:, 3])
    assert np.array_equal(Reference.of(np.arange(18.0).reshape(2, 9)).end, [[6, 7, 8], [15, 16, 17]])


def test_data_is_one_vector_packed_by_name():
    """A machine's data is one vector of NDATA numbers whose parts read back what was packed; packing
    takes every part by name, no more and no fewer."""
    m = default_machine()
    k = declaration.data(m, 0.05, declaration.Terms(point_m=(0.1, 0.2, 0.3)))
    assert k.shape == (NDATA,)
    d = Data.of(k)
    assert d.h == 0.05 and list(d.point) == [0.1, 0.2, 0.3] and d.arm_length_m == m.arm_length_m
    assert np.array_equal(d.x_scale, declaration.state_scale(m)) and np.array_equal(d.u_scale,
                                                                                    declaration.control_scale(m))
    with pytest.raises(TypeError):
        Controls.pack(psi_ddd=1.0, phi_ddd=2.0)
    assert list(Controls.pack(theta_ddd=3.0, psi_ddd=1.0, phi_ddd=2.0)) == [1.0, 2.0, 3.0]
