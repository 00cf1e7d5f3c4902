"""The output of the graph: a keyframe's estimate, extrapolated to an instant, as a :class:`~shipnav.records.NavEstimate`."""

from __future__ import annotations

import bisect
import dataclasses
import math
from typing import TYPE_CHECKING

import gtsam
import numpy as np

from shipnav.estimation.graph.state import COV_Y, NS, KeyframeState
from shipnav.estimation.wind import WindObserver
from shipnav.frames import rot_z, skew, yaw_from_R
from shipnav.records import ImuSample, NavEstimate, Record

if TYPE_CHECKING:
    from shipnav.config import Scenario
    from shipnav.estimation.graph.builder import GraphBuilder

__all__ = ["GraphWind", "covariances", "nav_estimate"]


class GraphWind:
    """The wind observer (:mod:`shipnav.estimation.wind`) on a graph's causal estimate: at each of its updates the
    builder's latest ground velocity, its covariance and the estimated heading bias with its variance.
    ``history``: every update's ``(stamp_ns, wind, cov)``, for a smoother asked about the past (``fgo-batch``)."""

    def __init__(self, scenario: Scenario, source: str, *, keep_history: bool = False) -> None:
        self.observer = WindObserver(scenario, estimate_heading=False, source=f"{source}.wind")
        self.keep_history = keep_history
        self.history_ns: list[int] = []
        self.history: list[tuple[np.ndarray, np.ndarray]] = []

    def process(self, builder: GraphBuilder, record: Record) -> None:
        if not isinstance(record, ImuSample):
            return
        obs = self.observer
        if not obs.add_imu(record.stamp_ns, record.specific_force_Q_mps2, record.R_E_Q_reported):
            return
        est = builder.velocity_estimate()
        if est is None:
            return
        v_E_Q, cov_v, yaw, heading_var, accel_bias = est
        b = math.remainder(yaw_from_R(record.R_E_Q_reported) - yaw, math.tau)  # the reported yaw less the estimated true one
        obs.update(record.stamp_ns, v_E_Q, cov_v, b, heading_var, accel_bias)
        if self.keep_history and obs.initialised:
            self.history_ns.append(record.stamp_ns)
            self.history.append(obs.wind_at(record.stamp_ns))

    def apply(self, est: NavEstimate | None) -> NavEstimate | None:
        """``est`` with the wind at its stamp (the latest update's, or from :attr:`history` for an earlier stamp)."""
        if est is None:
            return None
        if self.keep_history and self.history_ns and est.stamp_ns < self.history_ns[-1]:
            i = max(0, bisect.bisect_right(self.history_ns, est.stamp_ns) - 1)
            wind, cov = self.history[i]
        else:
            wind, cov = self.observer.wind_at(est.stamp_ns)
        return dataclasses.replace(est, wind_E_mps=wind, cov_wind=cov)

    def drain_events(self) -> list:
        events, self.observer.events = self.observer.events, []
        return events


def nav_estimate(
    st: KeyframeState,
    T_E_Q: gtsam.Pose3,
    v_E_Q: np.ndarray,
    stamp_ns: int,
    relative_valid: bool,
    tilt_oscillators: tuple[np.ndarray, np.ndarray] | None = None,
) -> NavEstimate:
    """The estimate at ``stamp_ns`` from the quadrotor's pose and velocity there and keyframe ``st``'s ship (carried to
    ``stamp_ns`` at its constant twist), biases and covariance.

    The deck's motion (``deck_model``): the pad's vertical velocity ``(R_E_M v_M)_z``, its angular velocity
    ``R_Qp_M omega_M``, and with the tilt oscillators ``(omega0, zeta)`` on, the angular acceleration they predict,
    ``alpha = -omega0^2 tau - 2 zeta omega0 omega`` about the pad's x and y axes (the tilt ``tau`` of
    :func:`~shipnav.estimation.graph.factors.deck_tilt_error`); the vertical acceleration is the keyframe's
    ``a_deck_mps2`` (the heave oscillator's, 0 without it: the constant-twist model)."""
    dt_ship = (stamp_ns - st.stamp_ns) / NS
    T_E_M = st.T_E_M.compose(gtsam.Pose3.Expmap(st.twist_M * dt_ship))
    R_E_M = T_E_M.rotation().matrix()
    v_E_M = R_E_M @ st.twist_M[3:]
    R_E_Q = T_E_Q.rotation().matrix()
    yaw = yaw_from_R(R_E_Q)
    R_E_Qp = rot_z(yaw)
    p_E_Q, p_E_M = T_E_Q.translation(), T_E_M.translation()
    p_rel = R_E_Qp.T @ (p_E_M - p_E_Q)
    v_rel = R_E_Qp.T @ (v_E_M - v_E_Q)
    cov_quad, cov_ship, cov_rel = np.zeros((6, 6)), np.zeros((6, 6)), np.zeros((6, 6))
    R_Qp_M = R_E_Qp.T @ R_E_M
    omega_M = np.asarray(st.twist_M[:3], dtype=float)
    alpha_M = np.zeros(3)
    if tilt_oscillators is not None:
        omega0, zeta = tilt_oscillators
        u = R_E_M.T @ np.array([0.0, 0.0, 1.0])
        tau = np.array([u[1], -u[0]])
        alpha_M[:2] = -(omega0**2) * tau - 2.0 * zeta * omega0 * omega_M[:2]
    cov_deck = np.zeros((3, 3))
    if st.cov is not None:
        cov_quad, cov_ship, cov_rel = covariances(st, R_E_Q, R_E_M, p_rel, v_rel)
        J = np.zeros((3, 22))  # [v_deck, omega_Qp x, y] from the marginal's w = [omega_M, v_M] (columns 15:21)
        J[0, 18:21] = R_E_M[2]
        J[1:, 15:18] = R_Qp_M[:2]
        cov_deck = J @ st.cov @ J.T
    return NavEstimate(
        stamp_ns=stamp_ns,
        p_E_Q=np.asarray(p_E_Q, dtype=float),
        v_E_Q=v_E_Q,
        yaw_rad=yaw,
        p_E_S=np.asarray(p_E_M, dtype=float),
        v_E_S=v_E_M,
        p_Qp_M=p_rel,
        v_Qp_M=v_rel,
        relative_valid=bool(relative_valid),
        heading_bias_rad=st.heading_bias,
        gps_bias_quad_E_m=st.gps_bias_quad,
        gps_bias_ship_E_m=st.gps_bias_ship,
        cov_quad=cov_quad,
        cov_ship=cov_ship,
        cov_relative=cov_rel,
        heading_bias_var_rad2=float(st.cov[COV_Y, COV_Y]) if st.cov is not None else 0.0,
        R_Qp_M=R_Qp_M,
        inertial_valid=True,
        deck_model=True,
        v_deck_mps=float(v_E_M[2]),
        a_deck_mps2=float(st.a_deck_mps2),
        omega_Qp_M=R_Qp_M @ omega_M,
        alpha_Qp_M=R_Qp_M @ alpha_M,
        cov_deck=cov_deck,
    )


def covariances(st: KeyframeState, R_E_Q: np.ndarray, R_E_M: np.ndarray, p_rel: np.ndarray, v_rel: np.ndarray):
    """Position/velocity covariances from the joint marginal of ``[x (6), v (3), s (6), w (6), y (1)]`` (tangent coordinates).

    ``p_Qp_M = Rz(psi)^T (p_E_M - p_E_Q)``: with right perturbations, ``dp_E_Q = R_E_Q dt_Q``,
    ``dp_E_M = R_E_M dt_M``, ``dpsi ~ (R_E_Q dtheta_Q)_z`` and ``d(Rz^T a)/dpsi = -[z]x Rz^T a``.
    """
    C = st.cov
    yaw = yaw_from_R(R_E_Q)
    Rz = rot_z(yaw)
    ez = np.array([0.0, 0.0, 1.0])
    J = np.zeros((12, 22))  # rows: p_E_Q, v_E_Q, p_E_M, v_E_M -> later combined
    J[0:3, 3:6] = R_E_Q
    J[3:6, 6:9] = np.eye(3)
    J[6:9, 12:15] = R_E_M
    J[9:12, 18:21] = R_E_M
    J[9:12, 9:12] = -R_E_M @ skew(st.twist_M[3:])
    inertial = J @ C @ J.T
    cov_quad = inertial[0:6, 0:6]
    cov_ship = inertial[6:12, 6:12]
    Jr = np.zeros((6, 22))
    Jr[0:3, :] = Rz.T @ (J[6:9] - J[0:3])
    Jr[3:6, :] = Rz.T @ (J[9:12] - J[3:6])
    dpsi = (R_E_Q @ np.eye(3))[2]  # row: d psi / d theta_Q
    Jr[0:3, 0:3] += -np.outer(skew(ez) @ p_rel, dpsi)
    Jr[3:6, 0:3] += -np.outer(skew(ez) @ v_rel, dpsi)
    cov_rel = Jr @ C @ Jr.T
    return cov_quad, cov_ship, cov_rel
