"""Where the machine's parts are in the Earth frame (for drawing it): the gimbal centre and the
roll ring's and the cabin's axes, from the joint angles (model.md's frames: z up, ψ counter-
clockwise seen from above; the arm frame's axes are the direction of travel, the direction to
the hub and up; roll and pitch turn left-handed about x and y, as ω_x = −φ̇ and ω_y = −θ̇ say)."""

from __future__ import annotations

import numpy as np

_TRAVEL_HUB_UP = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # the arm frame at ψ = 0


def _rot(axis: int, a: np.ndarray) -> np.ndarray:
    """Right-handed rotations about axis 0, 1 or 2 by the angles a (n×3×3)."""
    c, s = np.cos(a), np.sin(a)
    out = np.zeros((len(a), 3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out[:, axis, axis] = 1.0
    out[:, i, i], out[:, i, j], out[:, j, i], out[:, j, j] = c, -s, s, c
    return out


def gimbal_centre(psi: np.ndarray, arm_length_m: float) -> np.ndarray:
    """The gimbal centre (n×3, m) at the arm's tip, the hub at the origin."""
    psi = np.asarray(psi, dtype=float)
    return arm_length_m * np.column_stack([np.cos(psi), np.sin(psi), np.zeros_like(psi)])


def ring_axes(psi: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """The roll ring's axes in the Earth frame (n×3×3, columns x, y, z): the arm frame rolled by φ."""
    psi, phi = np.asarray(psi, dtype=float), np.asarray(phi, dtype=float)
    return _rot(2, psi) @ _TRAVEL_HUB_UP @ _rot(0, -phi)


def cabin_axes(psi: np.ndarray, phi: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """The cabin's (head) axes in the Earth frame (n×3×3, columns x, y, z): the ring pitched by θ.
    A vector v in cabin axes is cabin_axes @ v in the Earth frame."""
    return ring_axes(psi, phi) @ _rot(1, -np.asarray(theta, dtype=float))
