"""The compiled filter kernels against the numpy expressions of the same equations."""

import math

import numpy as np
import pytest

from shipnav.estimation.bfi import _propagate_bfi
from shipnav.estimation.common import R_Qp_Q_from_roll_pitch, cv_process_noise
from shipnav.estimation.inertial import _propagate_cv, gated_update_block


def _spd(rng: np.random.Generator, n: int) -> np.ndarray:
    A = rng.normal(size=(n, n))
    return A @ A.T + n * np.eye(n)


@pytest.mark.parametrize("seed", range(5))
def test_cv_propagation_is_F_P_Ft_plus_Q(seed: int) -> None:
    rng = np.random.default_rng(seed)
    x, P = rng.normal(size=6), _spd(rng, 6)
    dt, a = 0.01 * (1 + seed), rng.normal(size=3)
    psd_acc, psd_pos = rng.uniform(0.1, 2.0, 3), rng.uniform(0.0, 0.1, 3)
    F = np.eye(6)
    F[:3, 3:] = dt * np.eye(3)
    Q = cv_process_noise(dt, psd_acc)
    Q[:3, :3] += np.diag(dt * psd_pos)
    x_ref = F @ x + np.concatenate([0.5 * dt * dt * a, dt * a])
    P_ref = F @ P @ F.T + Q
    _propagate_cv(x, P, dt, a, psd_acc, psd_pos)
    np.testing.assert_allclose(x, x_ref, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(P, P_ref, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("block", [0, 3])
def test_gated_update_is_the_joseph_form(block: int) -> None:
    rng = np.random.default_rng(block)
    x, P, R = rng.normal(size=6), _spd(rng, 6), _spd(rng, 3)
    z = x[block : block + 3] + rng.normal(size=3)
    H = np.zeros((3, 6))
    H[:, block : block + 3] = np.eye(3)
    S = H @ P @ H.T + R
    y = z - H @ x
    K = P @ H.T @ np.linalg.inv(S)
    IKH = np.eye(6) - K @ H
    x_ref, P_ref, nis_ref = x + K @ y, IKH @ P @ IKH.T + K @ R @ K.T, float(y @ np.linalg.solve(S, y))
    nis = gated_update_block(x, P, z, R, block, 1e9)
    assert nis == pytest.approx(nis_ref, rel=1e-12)
    np.testing.assert_allclose(x, x_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(P, P_ref, rtol=1e-12, atol=1e-12)
    # beyond the gate nothing changes
    x0, P0 = x.copy(), P.copy()
    far = x[block : block + 3] + 100.0
    assert gated_update_block(x, P, far, R, block, 7.8) > 7.8
    assert np.array_equal(x, x0) and np.array_equal(P, P0)


@pytest.mark.parametrize("thrust_mode", [True, False])
def test_bfi_propagation_matches_numpy(thrust_mode: bool) -> None:
    """Paper eq. 24 step (bfi module docstring) written with numpy, against the kernel."""
    rng = np.random.default_rng(7)
    x, P, R_pad = rng.normal(size=6) * 3.0, _spd(rng, 6), R_Qp_Q_from_roll_pitch(0.1, -0.2)
    dt, dpsi, a_in, roll, pitch = 0.01, 0.003, rng.normal(size=3), 0.05, -0.08
    mu, mass, psd, gyro_var = np.array([0.3, 0.3, 0.5]), 1.5, np.array([0.5, 0.5, 0.2]), 1e-4
    R = R_Qp_Q_from_roll_pitch(roll, pitch)
    a, D = a_in.copy(), np.zeros((3, 3))
    if thrust_mode:
        v_Q = -(R.T @ x[3:])
        mu_abs = mu * np.abs(v_Q)
        a = a_in - R @ (-mu_abs * v_Q) / mass
        D = (-2.0 / mass) * (R * mu_abs) @ R.T
    c, s = math.cos(dpsi), math.sin(dpsi)
    RzT = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    x_ref = np.concatenate([RzT @ (x[:3] + x[3:] * dt + 0.5 * dt * dt * a), RzT @ (x[3:] + a * dt)])
    F = np.zeros((6, 6))
    F[:3, :3] = RzT
    F[:3, 3:] = RzT @ (dt * np.eye(3) + 0.5 * dt * dt * D)
    F[3:, 3:] = RzT @ (np.eye(3) + dt * D)
    j = np.array([x_ref[1], -x_ref[0], 0.0, x_ref[4], -x_ref[3], 0.0])
    P_ref = F @ P @ F.T + cv_process_noise(dt, psd) + gyro_var * dt * dt * np.outer(j, j)
    R_ref = RzT @ R_pad
    # the deck oscillators on states 6-11: F_k = I + A dt + A^2 dt^2 / 2, forcing q [[dt^3/3, dt^2/2], [dt^2/2, dt]]
    osc = np.array([[0.84, 0.1, 0.15], [0.79, 0.2, 1e-4], [0.79, 0.2, 2e-3]])
    x12, P12 = np.concatenate([x, rng.normal(size=6)]), _spd(rng, 12)
    P12[:6, :6] = P
    F12, Q12 = np.eye(12), np.zeros((12, 12))
    F12[:6, :6] = F
    Q12[:6, :6] = cv_process_noise(dt, psd) + gyro_var * dt * dt * np.outer(j, j)
    for k, (w, z, q) in enumerate(osc):
        A = np.array([[0.0, 1.0], [-w * w, -2.0 * z * w]])
        b = 6 + 2 * k
        F12[b : b + 2, b : b + 2] = np.eye(2) + A * dt + A @ A * dt * dt / 2
        Q12[b : b + 2, b : b + 2] = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    x12_ref = np.concatenate([x_ref, F12[6:, 6:] @ x12[6:]])
    P12_ref = F12 @ P12 @ F12.T + Q12
    R12 = R_pad.copy()
    _propagate_bfi(x12, P12, R12, dt, dpsi, a_in, roll, pitch, thrust_mode, mu, mass, psd, gyro_var, osc)
    np.testing.assert_allclose(x12, x12_ref, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(P12, P12_ref, rtol=1e-12, atol=1e-12)
    _propagate_bfi(x, P, R_pad, dt, dpsi, a_in, roll, pitch, thrust_mode, mu, mass, psd, gyro_var, osc)  # 6 states: no oscillators
    np.testing.assert_allclose(x, x_ref, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(P, P_ref, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(R_pad, R_ref, rtol=1e-14, atol=1e-14)
