"""The deck fields of fgo's NavEstimate: from the keyframe's twist and the tilt oscillators."""

import gtsam
import numpy as np
import pytest

from shipnav.estimation.graph.output import nav_estimate
from shipnav.estimation.graph.state import KeyframeState
from shipnav.frames import rot_z, so3_exp


def test_deck_fields_from_the_twist_and_the_tilt_oscillators():
    R_E_M = rot_z(0.7) @ so3_exp(np.array([0.03, -0.05, 0.0]))  # pitched 1.7 deg, rolled -2.9 deg
    twist = np.array([0.02, -0.04, 0.001, 0.1, 2.0, 0.4])  # [omega_M, v_M]
    st = KeyframeState(
        k=0,
        stamp_ns=0,
        T_E_Q=gtsam.Pose3(gtsam.Rot3(rot_z(0.2)), np.array([1.0, 2.0, 5.0])),
        v_E_Q=np.zeros(3),
        imu_bias=gtsam.imuBias.ConstantBias(),
        T_E_M=gtsam.Pose3(gtsam.Rot3(R_E_M), np.array([0.0, 0.0, 1.0])),
        twist_M=twist,
        gps_bias_quad=np.zeros(3),
        gps_bias_ship=np.zeros(3),
        heading_bias=0.0,
    )
    omega0, zeta = 2 * np.pi / np.array([5.0, 9.0]), np.array([0.3, 0.1])
    est = nav_estimate(st, st.T_E_Q, np.zeros(3), 0, True, (omega0, zeta))
    assert est.deck_model
    assert est.v_deck_mps == pytest.approx((R_E_M @ twist[3:])[2], abs=1e-12)
    np.testing.assert_allclose(est.R_Qp_M.T @ est.omega_Qp_M, twist[:3], atol=1e-12)
    u = R_E_M.T @ np.array([0.0, 0.0, 1.0])
    tau = np.array([u[1], -u[0]])
    np.testing.assert_allclose(tau, [0.03, -0.05], atol=2e-3)  # the tilt is the rotation from level about x and y
    alpha_M = est.R_Qp_M.T @ est.alpha_Qp_M
    np.testing.assert_allclose(alpha_M[:2], -(omega0**2) * tau - 2 * zeta * omega0 * twist[:2], atol=1e-12)
    assert abs(alpha_M[2]) < 1e-15 and est.a_deck_mps2 == 0.0
    off = nav_estimate(st, st.T_E_Q, np.zeros(3), 0, True)  # tilt oscillators off: no angular acceleration predicted
    np.testing.assert_array_equal(off.alpha_Qp_M, np.zeros(3))
