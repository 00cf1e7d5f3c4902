"""The quadrotor inertial filter's accelerometer bias and barometer states (estimation.inertial.InsFilter)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from shipnav.atmosphere import pressure_from_altitude
from shipnav.config import EkfConfig, Scenario, SensorBeliefsConfig
from shipnav.estimation.common import GpsModel
from shipnav.estimation.ekf import EkfEstimator
from shipnav.estimation.inertial import QuadInertialFilter
from shipnav.frames import GRAVITY_MPS2, rot_z
from shipnav.records import BaroPressure

NS = 1_000_000_000
BIAS = np.array([0.03, -0.02, 0.04])


def _hover(
    seconds: float,
    *,
    cfg: EkfConfig | None = None,
    baro: bool = True,
    outage_s: tuple[float, float] | None = None,
    baro_offset_m: float = 0.7,
    yaw_rate: float = 0.3,
    seed: int = 0,
) -> tuple[QuadInertialFilter, np.ndarray]:
    """Hover at 10 m turning at ``yaw_rate``: IMU at 100 Hz with ``BIAS`` in the body, GPS at 10 Hz, baro at 25 Hz
    reading ``baro_offset_m`` high; returns the filter and ``(t, p_z, b_a)`` per IMU sample."""
    rng = np.random.default_rng(seed)
    sensors = SensorBeliefsConfig()
    f = QuadInertialFilter(cfg or EkfConfig(), GpsModel.quad(sensors), sensors)
    out = []
    for k in range(round(seconds * 100)):
        t = k * NS // 100
        R = rot_z(yaw_rate * k / 100)
        f.process_imu(t, R, R.T @ np.array([0.0, 0.0, GRAVITY_MPS2]) + BIAS + 0.05 * rng.standard_normal(3))
        in_outage = outage_s is not None and outage_s[0] <= k / 100 < outage_s[1]
        if k % 10 == 0 and not in_outage:
            f.process_fix(t, np.array([0.0, 0.0, 10.0]) + np.array([0.5, 0.5, 1.0]) * rng.standard_normal(3), np.zeros((3, 3)))
        if baro and k % 4 == 0:
            f.process_baro(t, 10.0 + baro_offset_m + 0.2 * rng.standard_normal())
        out.append((k / 100, f.kf.x[2], *f.kf.x[6:9]))
    return f, np.array(out)


def test_the_accelerometer_bias_converges_in_the_body_frame() -> None:
    # with the process noise near the IMU's own, all three axes are observable (the turning yaw separates x and y)
    cfg = dataclasses.replace(EkfConfig(), accel_noise_std_mps2=0.05, vertical_accel_noise_std_mps2=0.05)
    f, trace = _hover(120.0, cfg=cfg)
    std = np.sqrt(np.diag(f.kf.P)[6:9])
    assert np.all(std < 0.01)
    np.testing.assert_allclose(f.accel_bias_Q_mps2, BIAS, atol=0.01)
    # a wrong frame (E instead of Q) or sign would leave x and y near 0 or flipped
    assert f.accel_bias_Q_mps2[0] > 0.02 and f.accel_bias_Q_mps2[1] < -0.01
    assert np.abs(trace[-1, 1] - 10.0) < 0.5


def test_with_a_low_vertical_process_noise_the_vertical_bias_converges_through_the_baro() -> None:
    cfg = dataclasses.replace(EkfConfig(), vertical_accel_noise_std_mps2=0.05)
    f, _ = _hover(60.0, cfg=cfg)
    assert f.accel_bias_Q_mps2[2] == pytest.approx(BIAS[2], abs=0.01)
    assert math.sqrt(f.kf.P[8, 8]) < 0.01
    # the baro offset: the reading's 0.7 m above the GPS altitude
    assert f.kf.x[9] == pytest.approx(0.7, abs=0.5)


def test_the_baro_holds_the_height_through_a_30_s_gps_outage() -> None:
    _, with_baro = _hover(45.0, outage_s=(15.0, 45.0))
    _, without = _hover(45.0, outage_s=(15.0, 45.0), baro=False)
    err_with = np.abs(with_baro[with_baro[:, 0] >= 15.0, 1] - 10.0).max()
    err_without = np.abs(without[-1, 1] - 10.0)
    assert err_with < 0.8
    assert err_without > 5.0  # 0.04 m/s^2 unestimated over 30 s: 18 m


def test_the_baro_offset_starts_at_the_first_fix_and_resets_after_repeated_rejections() -> None:
    sensors = SensorBeliefsConfig()
    cfg = EkfConfig()
    f = QuadInertialFilter(cfg, GpsModel.quad(sensors), sensors)
    f.process_imu(0, np.eye(3), np.array([0.0, 0.0, GRAVITY_MPS2]))
    f.process_baro(0, 3.0)  # before the first fix: kept for the offset
    assert not f.kf.initialised
    f.process_fix(10_000_000, np.array([0.0, 0.0, 1.0]), np.zeros((3, 3)))
    assert f.kf.baro_ready and f.kf.x[9] == pytest.approx(2.0)
    assert f.kf.P[9, 2] == pytest.approx(-f.kf.P[2, 2])  # c = y - p_z: the covariance with the height follows
    t = 10_000_000
    for _ in range(cfg.max_consecutive_rejects):
        t += 40_000_000
        f.process_imu(t, np.eye(3), np.array([0.0, 0.0, GRAVITY_MPS2]))
        f.process_baro(t, 60.0)  # a 58 m jump
    kinds = [e.kind for e in f.kf.events]
    assert kinds.count("gate_reject") == cfg.max_consecutive_rejects and kinds.count("reset") == 1
    assert f.kf.x[9] == pytest.approx(60.0 - f.kf.x[2], abs=1e-9)
    assert abs(f.kf.x[2] - 1.0) < 0.5  # the height never followed the jump


def test_ekf_counts_a_nan_pressure_and_uses_the_next() -> None:
    scenario = Scenario()
    est = EkfEstimator(scenario)
    est.process(BaroPressure(0, math.nan))
    est.process(BaroPressure(1, -3.0))
    events = est.drain_events()
    assert [e.kind for e in events] == ["input", "input"]
    assert "nan" in events[0].detail and "(2 so far)" in events[1].detail
    est.quad.process_imu(2, np.eye(3), np.array([0.0, 0.0, GRAVITY_MPS2]))
    est.quad.process_fix(3, np.array([0.0, 0.0, 5.0]), np.zeros((3, 3)))
    est.process(BaroPressure(4, pressure_from_altitude(scenario.datum.alt_m + 5.5)))
    assert est.quad.kf.baro_ready and est.quad.kf.x[9] == pytest.approx(0.5, abs=1e-6)
