"""Custom GTSAM factors of the shipnav graphs, with analytic Jacobians.

Frames (docs/paper.md "Frames"): ``E`` East-North-Up, ``Q`` quadrotor body, ``M`` landing pad / ship
deck. Pose variables are ``gtsam.Pose3`` ``T_E_Q`` and ``T_E_M``; GTSAM perturbs a pose
on the right, ``T Exp([dtheta, dt])``, so a translation perturbation ``dt`` is in the
body frame and moves the origin by ``R dt`` in E.

Only what no built-in factor covers is a Python ``CustomFactor`` (it costs about 20x a
built-in one per linearisation); the linear Gauss-Markov step is a built-in
``LinearContainerFactor``:

- :func:`gps_bias_error`: GPS with a bias state, docs/paper.md "Sensor models",
  ``y_g = P + b_P + eps_P`` (with an optional antenna lever arm ``l``: ``P = p + R l``);
- :func:`gauss_markov_error`: the first-order Gauss-Markov bias, ``b_dot = -b / tau + eps_b``,
  discretised as ``b_{k+1} = phi b_k + w``, ``phi = exp(-dt / tau)``,
  ``Var(w) = sigma_ss^2 (1 - phi^2)``;
- :func:`heading_attitude_error`: the autopilot's attitude with the magnetometer
  heading bias, ``R_E_Q_reported = Rz(b_psi) R_E_Q`` (docs/paper.md "Sensor models", IMU
  ``y_i = [psi + b_psi + eps, theta + eps, phi + eps]``);
- :func:`deck_tilt_error`: the deck's roll and pitch as damped oscillators about level,
  ``omega_dot = -w0^2 tau - 2 zeta w0 omega + eps`` (ship motion, ``shipnav.models.ship``).

The AprilTag factor is the built-in ``BetweenFactorPose3(T_E_Q, T_E_M, T_Q_M)`` with a
Huber kernel (on the deck point the graph estimates, :func:`shipnav.estimation.graph.tag.tag_factor`);
the ship motion prior is the built-in ``WnoaMotionFactorPose3``; IMU factors are built-in
preintegrated factors.

Every error function returns ``(e, [H_1, H_2])`` and is tested against numerical
derivatives in ``tests/estimation/graph/test_factors.py``.
"""

from __future__ import annotations

import functools
import math

import gtsam
import numpy as np

from shipnav.frames import rot_z, skew

__all__ = [
    "deck_tilt_error",
    "deck_tilt_factor",
    "gauss_markov_error",
    "gauss_markov_factor",
    "gps_bias_error",
    "gps_bias_factor",
    "heading_attitude_error",
    "heading_attitude_factor",
    "so3_right_jacobian_inverse",
]

_E_Z = np.array([0.0, 0.0, 1.0])
_EYE3 = np.eye(3)


def so3_right_jacobian_inverse(phi: np.ndarray) -> np.ndarray:
    """``Jr^{-1}(phi)``: ``Log(Exp(phi) Exp(d)) ~ phi + Jr^{-1}(phi) d`` for small ``d``."""
    theta = float(np.linalg.norm(phi))
    K = skew(phi)
    if theta < 1e-6:
        return np.eye(3) + 0.5 * K + (1.0 / 12.0) * K @ K
    coef = 1.0 / theta**2 - (1.0 + math.cos(theta)) / (2.0 * theta * math.sin(theta))
    return np.eye(3) + 0.5 * K + coef * K @ K


def gps_bias_error(T_E_B: gtsam.Pose3, b_E: np.ndarray, z_E: np.ndarray, lever_B: np.ndarray | None = None) -> tuple[np.ndarray, list]:
    """GPS with bias: ``e = p_E_B + R_E_B l + b - z`` (3), Jacobians wrt the pose (3x6) and the bias (3x3).

    ``T_E_B`` is the body (quadrotor Q or pad M) pose, ``l`` the antenna lever arm in the body.
    """
    R = T_E_B.rotation().matrix()
    t = T_E_B.translation()
    H_pose = np.zeros((3, 6))
    H_pose[:, 3:] = R
    if lever_B is None:
        e = t + b_E - z_E
    else:
        e = t + R @ lever_B + b_E - z_E
        H_pose[:, :3] = -R @ skew(lever_B)
    return e, [H_pose, np.eye(3)]


def gauss_markov_error(b0: np.ndarray, b1: np.ndarray, phi: float) -> tuple[np.ndarray, list]:
    """Discrete Gauss-Markov step: ``e = b1 - phi b0`` (3), Jacobians ``[-phi I, I]``."""
    return b1 - phi * b0, [-phi * np.eye(3), np.eye(3)]


def heading_attitude_error(T_E_Q: gtsam.Pose3, b_psi_rad: float, R_E_Q_reported: np.ndarray) -> tuple[np.ndarray, list]:
    """Reported attitude with heading bias: ``e = Log(R_rep^T Rz(b_psi) R_E_Q)`` (3, body frame).

    With ``E = R_rep^T Rz(b) R``: ``d e / d theta = Jr^{-1}(e)`` (right perturbation of the
    pose rotation) and ``d e / d b = Jr^{-1}(e) R^T z`` (since ``Rz(b + db) = Rz(b) Exp(z db)``).
    """
    R = T_E_Q.rotation().matrix()
    E_err = R_E_Q_reported.T @ rot_z(b_psi_rad) @ R
    e = gtsam.Rot3.Logmap(gtsam.Rot3(E_err))
    Jinv = so3_right_jacobian_inverse(e)
    H_pose = np.zeros((3, 6))
    H_pose[:, :3] = Jinv
    H_b = (Jinv @ (R.T @ _E_Z)).reshape(3, 1)
    return e, [H_pose, H_b]


def gps_bias_factor(
    pose_key: int, bias_key: int, z_E: np.ndarray, noise: gtsam.noiseModel.Base, lever_B: np.ndarray | None = None
) -> gtsam.CustomFactor:
    """Factor of :func:`gps_bias_error` on ``(pose_key: Pose3, bias_key: Vector3)``."""
    z = np.asarray(z_E, dtype=float).copy()
    lever = None if lever_B is None or not np.any(lever_B) else np.asarray(lever_B, dtype=float).copy()
    if lever is None:  # gps_bias_error's arithmetic without a lever arm

        def error(this: gtsam.CustomFactor, values: gtsam.Values, H: list | None) -> np.ndarray:
            keys = this.keys()
            T = values.atPose3(keys[0])
            e = T.translation() + values.atVector(keys[1]) - z
            if H is not None:
                H_pose = np.zeros((3, 6))
                H_pose[:, 3:] = T.rotation().matrix()
                H[0], H[1] = H_pose, _EYE3
            return e

        return gtsam.CustomFactor(noise, [pose_key, bias_key], error)

    def error(this: gtsam.CustomFactor, values: gtsam.Values, H: list | None) -> np.ndarray:
        keys = this.keys()
        e, J = gps_bias_error(values.atPose3(keys[0]), values.atVector(keys[1]), z, lever)
        if H is not None:
            H[0], H[1] = J
        return e

    return gtsam.CustomFactor(noise, [pose_key, bias_key], error)


def gauss_markov_factor(key0: int, key1: int, phi: float, noise: gtsam.noiseModel.Base) -> gtsam.LinearContainerFactor:
    """Factor of :func:`gauss_markov_error` on two Vector3 bias states.

    The error is linear in Euclidean variables, so it is a built-in ``LinearContainerFactor``
    of the Jacobian factor ``[-phi I, I] [b0; b1] = 0`` (linearised at 0, exact everywhere):
    no Python call at each linearisation.
    """
    zero = np.zeros(3)
    (H0, H1) = gauss_markov_error(zero, zero, phi)[1]
    return _linear_factor([(key0, H0), (key1, H1)], noise)


def _linear_factor(terms: list[tuple[int, np.ndarray]], noise: gtsam.noiseModel.Base) -> gtsam.LinearContainerFactor:
    """``sum_i A_i x_i = 0`` on Euclidean (vector) variables as a built-in factor, linearised at 0 and exact
    everywhere: no Python call at each linearisation (gtsam takes up to 3 terms)."""
    args: list = []
    at = gtsam.Values()
    for key, A in terms:
        args += [key, A]
        at.insert(key, np.zeros(A.shape[1]))
    return gtsam.LinearContainerFactor(gtsam.JacobianFactor(*args, np.zeros(terms[0][1].shape[0]), noise), at)


def heading_attitude_factor(
    pose_key: int, heading_key: int, R_E_Q_reported: np.ndarray, noise: gtsam.noiseModel.Base
) -> gtsam.CustomFactor:
    """Factor of :func:`heading_attitude_error` on ``(pose_key: Pose3, heading_key: double)``."""
    R_rep_T = np.asarray(R_E_Q_reported, dtype=float).copy().T

    def error(this: gtsam.CustomFactor, values: gtsam.Values, H: list | None) -> np.ndarray:  # heading_attitude_error's arithmetic
        keys = this.keys()
        R = values.atPose3(keys[0]).rotation().matrix()
        e = gtsam.Rot3.Logmap(gtsam.Rot3(R_rep_T @ rot_z(values.atDouble(keys[1])) @ R))
        if H is not None:
            Jinv = so3_right_jacobian_inverse(e)
            H_pose = np.zeros((3, 6))
            H_pose[:, :3] = Jinv
            H[0], H[1] = H_pose, (Jinv @ (R.T @ _E_Z)).reshape(3, 1)
        return e

    return gtsam.CustomFactor(noise, [pose_key, heading_key], error)


def deck_tilt_error(
    T_E_P: gtsam.Pose3, w0: np.ndarray, w1: np.ndarray, omega0: np.ndarray, zeta: np.ndarray, dt: float
) -> tuple[np.ndarray, list]:
    """One Euler step of the deck's tilt oscillators about the body x and y axes (2).

    ``e = omega_1 - omega_0 + (omega0^2 tau + 2 zeta omega0 omega_0) dt`` for the body rates
    ``omega = w[0:2]`` of the twists ``w = [omega, v]`` at two keyframes, and the tilt
    ``tau = (u_y, -u_x)`` with ``u = R^T z`` (the up direction in the body; ``tau`` is the
    small rotation from level, ``R ~ Rz(psi) Exp([tau, 0])``). With ``R Exp(d)``,
    ``du = [u]x d``. Jacobians wrt the pose (2x6), ``w0`` and ``w1`` (2x6 each).
    """
    u = T_E_P.rotation().matrix().T @ _E_Z
    tau = np.array([u[1], -u[0]])
    du = skew(u)
    dtau = np.vstack([du[1], -du[0]])
    k_tau = omega0**2 * dt
    e = w1[:2] - w0[:2] + k_tau * tau + 2.0 * zeta * omega0 * dt * w0[:2]
    H_pose = np.zeros((2, 6))
    H_pose[:, :3] = k_tau[:, None] * dtau
    H0 = np.zeros((2, 6))
    H0[:, :2] = np.diag(2.0 * zeta * omega0 * dt - 1.0)
    H1 = np.zeros((2, 6))
    H1[:, :2] = np.eye(2)
    return e, [H_pose, H0, H1]


def deck_tilt_factor(
    pose_key: int, twist0_key: int, twist1_key: int, omega0: np.ndarray, zeta: np.ndarray, dt: float, noise: gtsam.noiseModel.Base
) -> gtsam.CustomFactor:
    """Factor of :func:`deck_tilt_error` on ``(pose_key: Pose3 at k, twist0_key, twist1_key: Vector6 at k, k + 1)``."""
    k_tau, k_col, damp, H0, H1 = _deck_tilt_constants(tuple(np.asarray(omega0, dtype=float)), tuple(np.asarray(zeta, dtype=float)), dt)

    def error(this: gtsam.CustomFactor, values: gtsam.Values, H: list | None) -> np.ndarray:
        keys = this.keys()
        w0, w1 = values.atVector(keys[1]), values.atVector(keys[2])
        u = values.atPose3(keys[0]).rotation().matrix().T @ _E_Z
        e = w1[:2] - w0[:2] + k_tau * np.array([u[1], -u[0]]) + damp * w0[:2]
        if H is not None:
            H_pose = np.zeros((2, 6))
            H_pose[:, :3] = k_col * np.array([[u[2], 0.0, -u[0]], [-0.0, u[2], -u[1]]])  # d tau / d theta: rows 1, -0 of [u]x
            H[0], H[1], H[2] = H_pose, H0, H1
        return e

    return gtsam.CustomFactor(noise, [pose_key, twist0_key, twist1_key], error)


@functools.lru_cache(maxsize=8)
def _deck_tilt_constants(omega0: tuple[float, ...], zeta: tuple[float, ...], dt: float) -> tuple:
    """What :func:`deck_tilt_factor`'s arithmetic (:func:`deck_tilt_error`'s) takes from the oscillators alone, computed
    once per ``(omega0, zeta, dt)`` (each keyframe interval asks for the same): ``k_tau``, it as a column, the damping
    term and the Jacobians wrt the two twists (read-only)."""
    w0, z = np.array(omega0), np.array(zeta)
    k_tau = w0**2 * dt
    _, H0, H1 = deck_tilt_error(gtsam.Pose3(), np.zeros(6), np.zeros(6), w0, z, dt)[1]
    for a in (k_tau, H0, H1):
        a.flags.writeable = False
    k_col = k_tau[:, None]
    return k_tau, k_col, 2.0 * z * w0 * dt, H0, H1


def heave_oscillator_factor(
    key0: int, key1: int, key2: int, omega0: float, zeta: float, dt: float, noise: gtsam.noiseModel.Base
) -> gtsam.LinearContainerFactor:
    """The deck point's heave (deck-normal) velocity ``v = w[5]`` as a damped oscillator, on three consecutive twists.

    An oscillating heave ``z`` has an oscillating rate: ``v'' = -omega0^2 v - 2 zeta omega0 v' + eps``. With
    ``v' ~ (v_1 - v_0) / dt``, one Euler step is ``e = v_2 - 2 v_1 + v_0 + omega0^2 dt^2 v_1 + 2 zeta omega0 dt
    (v_1 - v_0)``, with std ``sqrt(q dt) dt`` for a forcing PSD ``q``. Linear in the twists: a built-in factor.
    """
    terms = []
    for key, c in zip(
        (key0, key1, key2), (1.0 - 2.0 * zeta * omega0 * dt, -2.0 + (omega0 * dt) ** 2 + 2.0 * zeta * omega0 * dt, 1.0), strict=True
    ):
        row = np.zeros((1, 6))
        row[0, 5] = c
        terms.append((key, row))
    return _linear_factor(terms, noise)
