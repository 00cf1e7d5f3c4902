import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from shipnav.frames import (
    Datum,
    R_from_euler_zyx,
    R_from_q_wxyz,
    Rbar,
    Transform,
    bfi_from_attitude,
    enu_to_geodetic,
    euler_zyx_from_R,
    geodetic_to_enu,
    q_wxyz_from_R,
    rot_z,
    so3_exp,
    so3_log,
    wrap_angle,
)

angle = st.floats(-math.pi, math.pi, allow_nan=False)
pitch = st.floats(-1.5, 1.5, allow_nan=False)
coord = st.floats(-1e3, 1e3, allow_nan=False)
vec3 = st.tuples(coord, coord, coord).map(np.array)


@st.composite
def transforms(draw):
    return Transform.from_euler_zyx(draw(angle), draw(pitch), draw(angle), draw(vec3))


@given(angle, pitch, angle)
def test_euler_round_trip(roll, pitch_, yaw):
    r, p, y = euler_zyx_from_R(R_from_euler_zyx(roll, pitch_, yaw))
    assert abs(wrap_angle(r - roll)) < 1e-9 and abs(p - pitch_) < 1e-9 and abs(wrap_angle(y - yaw)) < 1e-9


@given(angle, pitch, angle)
def test_quaternion_round_trip(roll, pitch_, yaw):
    R = R_from_euler_zyx(roll, pitch_, yaw)
    q = q_wxyz_from_R(R)
    assert q[0] >= 0 and abs(np.linalg.norm(q) - 1) < 1e-12
    np.testing.assert_allclose(R_from_q_wxyz(q), R, atol=1e-12)


@given(st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-3, 3)).map(np.array))
def test_so3_exp_log_round_trip(omega):
    R = so3_exp(omega)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(so3_exp(so3_log(R)), R, atol=1e-9)


@given(transforms(), transforms(), vec3)
def test_chain_and_inverse(T_a_b, T_b_c, p_c):
    T_a_c = T_a_b @ T_b_c
    np.testing.assert_allclose(T_a_c @ p_c, T_a_b @ (T_b_c @ p_c), atol=1e-7)
    assert (T_a_c @ T_a_c.inverse()).allclose(Transform.identity(), atol=1e-9)
    assert (T_a_b.inverse() @ T_a_c).allclose(T_b_c, atol=1e-7)
    np.testing.assert_allclose(T_a_c.matrix(), T_a_b.matrix() @ T_b_c.matrix(), atol=1e-7)


@given(angle, st.floats(-1e3, 1e3), st.floats(-1e3, 1e3))
def test_Rbar_is_the_transposed_yaw_rotation(psi, x, y):
    v_E = np.array([x, y, 0.0])
    np.testing.assert_allclose(Rbar(psi) @ v_E[:2], (rot_z(psi).T @ v_E)[:2], atol=1e-9)


@given(angle, pitch, angle, vec3)
def test_bfi_keeps_yaw_and_drops_tilt(roll, pitch_, yaw, p):
    T_E_Q = Transform.from_euler_zyx(roll, pitch_, yaw, p)
    T_E_Qp = bfi_from_attitude(T_E_Q)
    r, pt, y = T_E_Qp.euler_zyx()
    assert abs(r) < 1e-9 and abs(pt) < 1e-9 and abs(wrap_angle(y - yaw)) < 1e-9
    np.testing.assert_allclose(T_E_Qp.R[2], [0, 0, 1], atol=1e-12)
    # the body z axis seen from BFI only tilts: its yaw rotation about Up is gone
    R_Qp_Q = T_E_Qp.R.T @ T_E_Q.R
    np.testing.assert_allclose(R_Qp_Q, R_from_euler_zyx(roll, pitch_, 0.0), atol=1e-9)


@given(st.floats(-5e3, 5e3), st.floats(-5e3, 5e3), st.floats(-100, 500))
def test_geodetic_round_trip(e, n, u):
    datum = Datum(44.6488, -63.5752, 10.0)
    lat, lon, alt = enu_to_geodetic(np.array([e, n, u]), datum)
    np.testing.assert_allclose(geodetic_to_enu(lat, lon, alt, datum), [e, n, u], atol=1e-6)


def test_geodetic_north_is_plus_y():
    datum = Datum(0.0, 0.0, 0.0)
    p = geodetic_to_enu(1e-3, 0.0, 0.0, datum)
    assert p[1] > 100 and abs(p[0]) < 1e-6


@given(transforms(), vec3)
def test_relative_position_bfi_matches_the_bfi_transform(T_E_Q, p_E_M):
    from shipnav.frames import relative_position_bfi

    expected = bfi_from_attitude(T_E_Q).inverse() @ p_E_M
    np.testing.assert_allclose(relative_position_bfi(T_E_Q, p_E_M), expected, atol=1e-7)
