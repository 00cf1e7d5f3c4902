"""The ``ekf`` estimator: the paper's architecture (docs/paper.md "Architecture: three stages").

- Stages A-B: :class:`~shipnav.estimation.inertial.QuadInertialFilter` (quadrotor from GPS +
  IMU + barometer, with the accelerometer bias and the baro's offset as states) and
  :class:`~shipnav.estimation.inertial.ShipInertialFilter` (ship GPS antenna, constant
  velocity), in the ENU frame E. A barometer reading is its pressure altitude
  (:func:`~shipnav.atmosphere.altitude_from_pressure`) minus the datum's; one whose pressure is
  not a positive number is skipped and counted in an ``input`` event.
- Stage C: :class:`~shipnav.estimation.bfi.BfiRelativeFilter`, the BFI relative filter of
  paper eq. 24, from the tag detections and the IMU only; initialised from the first
  detection with the velocity ``R_E_Qp^T (v_E_S - v_E_Q)`` of the inertial filters.

What it reports (:class:`~shipnav.records.NavEstimate`): ``yaw_rad`` is the *reported*
(magnetometer) yaw: this estimator cannot see the heading bias, so ``heading_bias_rad = 0``
with the variance of the assumed bias spread (``heading_bias_std_deg``). ``p_E_S``/``v_E_S``
are the ship GPS antenna's track. The quadrotor and ship covariances include the GPS bias
variance (the filters track GPS-frame positions, see :mod:`shipnav.estimation.inertial`).
``v_Qp_M`` is ``R_Qp_E (v_E_M - v_E_Q)``, the relative velocity resolved in BFI (see
:mod:`shipnav.estimation.bfi`). ``relative_valid``: a tag was accepted within
``mission.tag_loss_timeout_s``, tags have been tracked over ``min_tag_span_s`` since the
filter was initialised, and the horizontal relative position std is at most
``max_coast_std_m`` (a glimpse of the tag leaves the velocity from the inertial filters,
metres per second off with the heading bias, and a 2 s coast on it drifted 2.4 m); the
relative state keeps propagating past that but is reported invalid. Before the first detection the relative fields are zero with a huge
covariance. ``wind_E_mps``: :class:`~shipnav.estimation.wind.WindObserver` on the quadrotor filter's
velocity, in the frame of the reported heading (the wind the drag says, rotated by the heading bias); ``cov_wind``
adds the heading bias's assumed spread (the airspeed rotated by it), ``cov_wind_given_heading`` does not (what the
controllers, rotating by the same ``yaw_rad``, are off by). ``estimate()`` returns None until the first quadrotor GPS fix.
"""

from __future__ import annotations

import math

import numpy as np

from shipnav.atmosphere import altitude_from_pressure
from shipnav.beliefs import belief_view
from shipnav.config import Scenario
from shipnav.estimation.base import register_estimator
from shipnav.estimation.bfi import BfiRelativeFilter
from shipnav.estimation.common import GpsModel
from shipnav.estimation.inertial import QuadInertialFilter, ShipInertialFilter
from shipnav.estimation.wind import WindObserver
from shipnav.frames import Datum, geodetic_to_enu
from shipnav.records import (
    AttitudeCommand,
    BaroPressure,
    EstimatorEvent,
    GpsFix,
    GpsSource,
    GpsVelocity,
    ImuSample,
    NavEstimate,
    Record,
    TagDetections,
)

__all__ = ["EkfEstimator"]

_UNKNOWN_VAR = 1e6


class EkfEstimator:
    """Inertial filters + BFI relative filter behind the :class:`~shipnav.estimation.base.Estimator` protocol."""

    name = "ekf"
    uses_truth = False

    def __init__(self, scenario: Scenario) -> None:
        scenario = belief_view(scenario)
        self.scenario = scenario
        cfg = scenario.estimator.ekf
        self.quad = QuadInertialFilter(cfg, GpsModel.quad(scenario.estimator.sensors), scenario.estimator.sensors)
        self.ship = ShipInertialFilter(cfg, GpsModel.ship(scenario.estimator.sensors))
        self.relative = BfiRelativeFilter.from_scenario(scenario, cfg)
        self.datum = Datum(scenario.datum.lat_deg, scenario.datum.lon_deg, scenario.datum.alt_m)
        self._heading_var = math.radians(cfg.heading_bias_std_deg) ** 2
        # the wind from the drag on the quadrotor filter's velocity, in the reported (magnetometer) heading's frame
        self.wind = WindObserver(scenario, estimate_heading=False, source="ekf.wind")
        self._yaw_reported = 0.0
        self._events: list[EstimatorEvent] = []
        self._bad_baro = 0

    # ---------------------------------------------------------------- input
    def process(self, record: Record) -> None:
        if isinstance(record, ImuSample):
            R = record.R_E_Q_reported
            self.quad.process_imu(record.stamp_ns, R, record.specific_force_Q_mps2)
            self.relative.process_imu(record.stamp_ns, R, record.gyro_Q_radps, record.specific_force_Q_mps2, record.attitude_cov)
            self._yaw_reported = math.atan2(float(R[1, 0]), float(R[0, 0]))
            if self.wind.add_imu(record.stamp_ns, record.specific_force_Q_mps2, R) and self.quad.kf.initialised:
                self.wind.update(record.stamp_ns, self.quad.kf.velocity, self.quad.kf.velocity_cov)
        elif isinstance(record, TagDetections):
            if record.detections:
                self.relative.process_detections(record.stamp_ns, record.detections, self._velocity_prior)
        elif isinstance(record, GpsFix):
            p_E = geodetic_to_enu(record.lat_deg, record.lon_deg, record.alt_m, self.datum)
            target = self.quad if record.source is GpsSource.QUAD else self.ship
            target.process_fix(record.stamp_ns, p_E, record.cov_enu_m2)
        elif isinstance(record, GpsVelocity):
            target = self.quad if record.source is GpsSource.QUAD else self.ship
            target.process_velocity(record.stamp_ns, record.v_E_mps, record.cov_m2ps2)
        elif isinstance(record, BaroPressure):
            self._process_baro(record)
        elif isinstance(record, AttitudeCommand):
            self.relative.process_thrust(record.thrust_N)

    def _process_baro(self, record: BaroPressure) -> None:
        altitude = altitude_from_pressure(record.pressure_pa)
        if not math.isfinite(altitude):
            self._bad_baro += 1
            self._events.append(
                EstimatorEvent(
                    record.stamp_ns,
                    "ekf",
                    "input",
                    f"baro: pressure {record.pressure_pa!r} Pa is not a positive number: skipped ({self._bad_baro} so far)",
                )
            )
            return
        self.quad.process_baro(record.stamp_ns, altitude - self.datum.alt_m)

    def _velocity_prior(self, stamp_ns: int) -> tuple[np.ndarray, np.ndarray] | None:
        """``v_Qp_M = R_E_Qp^T (v_E_S - v_E_Q)`` from the inertial filters, rotated by the reported
        yaw at the exposure time; its covariance adds the heading uncertainty ``sigma_psi^2 (e_z x v)(e_z x v)^T``."""
        if not (self.quad.kf.initialised and self.ship.kf.initialised):
            return None
        rpy = self.relative.attitude.interpolate(stamp_ns)
        yaw = rpy[2] if rpy is not None else self._yaw_reported
        c, s = math.cos(yaw), math.sin(yaw)
        R_Qp_E = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        v = R_Qp_E @ (self.ship.kf.velocity - self.quad.kf.velocity)
        cov = R_Qp_E @ (self.ship.kf.velocity_cov + self.quad.kf.velocity_cov) @ R_Qp_E.T
        j = np.array([-v[1], v[0], 0.0])
        return v, cov + self._heading_var * np.outer(j, j)

    # --------------------------------------------------------------- output
    def estimate(self, stamp_ns: int) -> NavEstimate | None:
        if not self.quad.kf.initialised:
            return None
        xq, Pq = self.quad.kf.predicted(stamp_ns, self.quad.a_E)
        if self.ship.kf.initialised:
            xs, Ps = self.ship.kf.predicted(stamp_ns, self.ship.a_E)
            cov_ship = self.ship.kf.reported_cov(Ps)
        else:
            xs, cov_ship = np.zeros(6), np.eye(6) * _UNKNOWN_VAR
        rel = self.relative
        deck = {}
        if rel.initialised:
            xr, Pr, R_Qp_M = rel.state_at(stamp_ns)
            d = rel.deck_at(stamp_ns)
            deck = dict(
                deck_model=True, v_deck_mps=d.v_z_mps, a_deck_mps2=d.a_z_mps2, omega_Qp_M=d.omega_Qp, alpha_Qp_M=d.alpha_Qp, cov_deck=d.cov
            )
        else:
            xr, Pr, R_Qp_M = np.zeros(6), np.eye(6) * _UNKNOWN_VAR, np.eye(3)
        wind, cov_wind_given_heading = self.wind.wind_at(stamp_ns)
        cov_wind = self.wind.cov_with_heading(stamp_ns, xq[3:6], self._heading_var)
        return NavEstimate(
            stamp_ns=stamp_ns,
            p_E_Q=xq[:3],
            v_E_Q=xq[3:6],
            yaw_rad=self._yaw_reported,
            p_E_S=xs[:3],
            v_E_S=xs[3:],
            p_Qp_M=xr[:3],
            v_Qp_M=xr[3:],
            relative_valid=rel.relative_valid(stamp_ns, Pr),
            heading_bias_rad=0.0,
            cov_quad=self.quad.kf.reported_cov(Pq),
            cov_ship=cov_ship,
            cov_relative=Pr,
            heading_bias_var_rad2=self._heading_var,
            R_Qp_M=R_Qp_M,
            inertial_valid=self.ship.kf.initialised,
            wind_E_mps=wind,
            cov_wind=cov_wind,
            cov_wind_given_heading=cov_wind_given_heading,
            **deck,
        )

    def drain_events(self) -> list[EstimatorEvent]:
        out = self._events + self.quad.kf.events + self.ship.kf.events + self.relative.events + self.wind.events
        out.sort(key=lambda e: e.stamp_ns)
        self._events, self.quad.kf.events, self.ship.kf.events, self.relative.events, self.wind.events = [], [], [], [], []
        return out


@register_estimator("ekf")
def make_ekf(scenario: Scenario) -> EkfEstimator:
    """The paper's EKF architecture for ``scenario``."""
    return EkfEstimator(scenario)
