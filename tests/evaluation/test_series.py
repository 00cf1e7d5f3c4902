"""Truth tracks of :mod:`shipnav.evaluation.series`: interpolation between samples."""

from __future__ import annotations

import numpy as np

from shipnav.evaluation.series import Track
from shipnav.frames import R_from_euler_zyx, rot_z


def test_rotations_are_interpolated_along_the_geodesic_and_held_at_the_ends() -> None:
    R0, R1 = R_from_euler_zyx(0.1, -0.05, 0.3), R_from_euler_zyx(0.1, -0.05, 0.3) @ rot_z(0.2)
    track = Track(np.array([1.0, 2.0]), np.zeros((2, 3)), np.array([R0, R1]))
    R = track.R_at(np.array([0.0, 1.0, 1.25, 1.5, 2.0, 3.0]))
    np.testing.assert_allclose(R[0], R0, atol=1e-12)  # before the first sample: held
    np.testing.assert_allclose(R[1], R0, atol=1e-12)
    np.testing.assert_allclose(R[2], R0 @ rot_z(0.05), atol=1e-12)
    np.testing.assert_allclose(R[3], R0 @ rot_z(0.1), atol=1e-12)  # halfway: half the rotation, not the next sample
    np.testing.assert_allclose(R[4], R1, atol=1e-12)
    np.testing.assert_allclose(R[5], R1, atol=1e-12)  # after the last: held
