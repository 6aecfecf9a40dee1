"""The drawing's frames against the physics: the specific force of the circling gimbal centre,
computed in the Earth frame and turned into the cabin's axes by geometry.cabin_axes, is the G of
eq 5.3 (model.md's "full 3-D check"), and the axes are rotations."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from htc_plan.model.geometry import cabin_axes, gimbal_centre, ring_axes
from htc_plan.model.kinematics import cabin_g

D, G = 8.0, 9.81  # HTC-07's arm (m) and gravity (m/s²): the paper's Table 1

angle, rate = st.floats(-3.0, 3.0), st.floats(-3.0, 3.0)


@settings(max_examples=80)
@given(angle, rate, rate, angle, angle)
def test_cabin_axes_turn_the_earth_frame_force_into_eq_5_3(psi, psi_d, psi_dd, phi, theta):
    h = 1e-4  # the centre's acceleration by central differences of gimbal_centre on ψ(t)
    ts = np.array([-h, 0.0, h])
    psis = psi + psi_d * ts + psi_dd * ts**2 / 2
    p = gimbal_centre(psis, D)
    acc = (p[2] - 2 * p[1] + p[0]) / h**2
    force = (acc + np.array([0.0, 0.0, G])) / G  # specific force over g: at rest (0, 0, +1)
    axes = cabin_axes(np.array([psi]), np.array([phi]), np.array([theta]))[0]
    assert np.allclose(axes.T @ force, cabin_g(psi_d, psi_dd, phi, theta, D, G), atol=2e-5)


@given(angle, angle, angle)
def test_the_axes_are_rotations_and_the_cabin_hangs_in_the_ring(psi, phi, theta):
    ring = ring_axes(np.array([psi]), np.array([phi]))[0]
    cabin = cabin_axes(np.array([psi]), np.array([phi]), np.array([theta]))[0]
    for r in (ring, cabin):
        assert np.allclose(r.T @ r, np.eye(3), atol=1e-12) and np.isclose(np.linalg.det(r), 1.0)
    assert np.allclose(cabin[:, 1], ring[:, 1], atol=1e-12)  # pitch turns about the ring's y axis


def test_at_rest_the_cabin_is_upright_and_faces_the_direction_of_travel():
    axes = cabin_axes(np.array([0.0]), np.array([0.0]), np.array([0.0]))[0]
    assert np.allclose(axes[:, 2], [0, 0, 1]) and np.allclose(axes[:, 1], [-1, 0, 0])  # y to the hub
    assert np.allclose(axes[:, 0], [0, 1, 0])  # x along travel: ψ grows counter-clockwise
    assert np.allclose(gimbal_centre(np.array([np.pi / 2]), D), [[0.0, D, 0.0]], atol=1e-12)
