"""The ``truth`` oracle: a perfect estimator, for controller work and upper bounds.

It reads the truth records (QuadTruth, ShipTruth, SensorBiasTruth) that flow through the
same :meth:`process` as the measurements (the runner passes them only to estimators whose
``uses_truth`` is True). Frames: E (ENU), Qp (BFI of the *true* yaw psi), M (pad).

    p_Qp_M = R_Qp_E (p_E_M - p_E_Q),      v_Qp_M = R_Qp_E (v_E_M - v_E_Q),      R_Qp_M = R_Qp_E R_E_M,

with ``R_Qp_E = Rz(psi)^T`` (the same definitions as the ``ekf``'s BFI state). Between truth
records the oracle extrapolates positions at constant velocity to the asked stamp.
``relative_valid`` mimics a real estimator so that the mission behaves as it would: a frame
with at least one tag detection *arrived* within ``mission.tag_loss_timeout_s``. Heading and
GPS biases come from SensorBiasTruth, the wind from WindTruth; covariances are zero. ``p_E_S`` is the pad position.
"""

from __future__ import annotations

import math

import numpy as np

from shipnav.config import Scenario
from shipnav.estimation.base import register_estimator
from shipnav.frames import yaw_from_R
from shipnav.records import (
    UNKNOWN_WIND_VAR,
    EstimatorEvent,
    NavEstimate,
    QuadTruth,
    Record,
    SensorBiasTruth,
    ShipTruth,
    TagDetections,
    WindTruth,
)

__all__ = ["TruthEstimator"]

_NS = 1e-9


class TruthEstimator:
    """Estimates straight from the truth records (see the module docstring)."""

    name = "truth"
    uses_truth = True

    def __init__(self, scenario: Scenario) -> None:
        self.timeout_ns = int(scenario.mission.tag_loss_timeout_s * 1e9)
        self._quad: QuadTruth | None = None
        self._ship: ShipTruth | None = None
        self._bias: SensorBiasTruth | None = None
        self._wind: WindTruth | None = None
        self._last_detection_ns: int | None = None

    def process(self, record: Record) -> None:
        if isinstance(record, QuadTruth):
            self._quad = record
        elif isinstance(record, ShipTruth):
            self._ship = record
        elif isinstance(record, SensorBiasTruth):
            self._bias = record
        elif isinstance(record, WindTruth):
            self._wind = record
        elif isinstance(record, TagDetections) and record.detections:
            self._last_detection_ns = record.arrival_ns

    def estimate(self, stamp_ns: int) -> NavEstimate | None:
        quad, ship = self._quad, self._ship
        if quad is None or ship is None:
            return None
        p_E_Q = quad.T_E_Q.p + quad.v_E_Q * ((stamp_ns - quad.stamp_ns) * _NS)
        p_E_M = ship.T_E_M.p + ship.v_E_M * ((stamp_ns - ship.stamp_ns) * _NS)
        yaw = yaw_from_R(quad.T_E_Q.R)
        c, s = math.cos(yaw), math.sin(yaw)
        R_Qp_E = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        bias = self._bias
        valid = self._last_detection_ns is not None and 0 <= stamp_ns - self._last_detection_ns <= self.timeout_ns
        return NavEstimate(
            stamp_ns=stamp_ns,
            p_E_Q=p_E_Q,
            v_E_Q=quad.v_E_Q.copy(),
            yaw_rad=yaw,
            p_E_S=p_E_M,
            v_E_S=ship.v_E_M.copy(),
            p_Qp_M=R_Qp_E @ (p_E_M - p_E_Q),
            v_Qp_M=R_Qp_E @ (ship.v_E_M - quad.v_E_Q),
            relative_valid=valid,
            heading_bias_rad=0.0 if bias is None else float(bias.heading_bias_rad),
            gps_bias_quad_E_m=np.zeros(3) if bias is None else bias.gps_bias_quad_E_m.copy(),
            gps_bias_ship_E_m=np.zeros(3) if bias is None else bias.gps_bias_ship_E_m.copy(),
            R_Qp_M=R_Qp_E @ ship.T_E_M.R,
            wind_E_mps=np.zeros(3) if self._wind is None else self._wind.wind_E_mps.copy(),
            cov_wind=np.eye(3) * UNKNOWN_WIND_VAR if self._wind is None else np.zeros((3, 3)),
        )

    def drain_events(self) -> list[EstimatorEvent]:
        return []


@register_estimator("truth")
def make_truth(scenario: Scenario) -> TruthEstimator:
    """The truth oracle for ``scenario``."""
    return TruthEstimator(scenario)
