"""The wind observer on synthetic data: convergence within its covariance (NEES), model mismatch, the heading state."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy import stats

from shipnav.config import Scenario
from shipnav.estimation.wind import WindObserver, drag_specific_force
from shipnav.frames import GRAVITY_MPS2, R_from_euler_zyx, rot_z
from shipnav.records import UNKNOWN_WIND_VAR

NS = 1_000_000_000
IMU_HZ = 20  # the observer averages what it gets: a low rate keeps the tests quick


def _scenario(**wind) -> Scenario:
    scn = Scenario()
    if wind:
        scn = dataclasses.replace(scn, estimator=dataclasses.replace(scn.estimator, wind=dataclasses.replace(scn.estimator.wind, **wind)))
    return scn


def _fly(
    observer: WindObserver,
    rng: np.random.Generator,
    wind_E: np.ndarray,
    *,
    duration_s: float = 60.0,
    drag_coeff: np.ndarray | None = None,
    mass_kg: float = 1.5,
    heading_bias_rad: float = 0.0,
    pass_heading: bool = False,
    accel_bias: np.ndarray | None = None,
    velocity_std: float = 0.05,
    hover: bool = False,
    attitude_std_rad: float = 0.0,
    heading_var: float = math.radians(1.0) ** 2,
    host_accel_bias: np.ndarray | None = None,
) -> np.ndarray:
    """Synthetic flight: a ground velocity that wanders over a few m/s, small tilts, a fixed yaw; the specific force of
    the world's drag (``drag_coeff``) with the accelerometer's noise and bias; the observer fed the velocity with
    ``velocity_std`` of white noise and that covariance; ``host_accel_bias`` (3,): the host's accelerometer bias
    estimate handed to the update. Returns the wind at the end."""
    mu = np.array([0.04, 0.04, 0.08]) if drag_coeff is None else np.asarray(drag_coeff, dtype=float)
    b_a = np.zeros(2) if accel_bias is None else accel_bias
    yaw = 0.6
    for i in range(int(duration_s * IMU_HZ)):
        t = i / IMU_HZ
        stamp = round(t * NS)
        v = np.zeros(3) if hover else np.array([4.0 * math.sin(0.11 * t), 3.0 * math.cos(0.07 * t + 0.5), 0.3 * math.sin(0.3 * t)])
        R_true = R_from_euler_zyx(0.05 * math.sin(0.5 * t), 0.08 * math.cos(0.4 * t), yaw)
        va_Q = R_true.T @ (v - wind_E)
        f = np.zeros(3)
        f[:2] = drag_specific_force(va_Q[:2], mu[:2], mass_kg) + b_a + rng.normal(0.0, 0.05, 2)
        f[2] = GRAVITY_MPS2
        R_rep = rot_z(heading_bias_rad) @ R_true
        if attitude_std_rad > 0.0:
            R_rep = R_rep @ R_from_euler_zyx(*rng.normal(0.0, attitude_std_rad, 2), 0.0)
        if observer.add_imu(stamp, f, R_rep):
            v_meas = v + rng.normal(0.0, velocity_std, 3)
            cov_v = np.eye(3) * velocity_std**2
            if pass_heading:
                observer.update(stamp, v_meas, cov_v, heading_bias_rad, heading_var, host_accel_bias)
            else:
                observer.update(stamp, v_meas, cov_v, accel_bias_Q=host_accel_bias)
    return observer.wind_at(round(duration_s * NS))[0]


def test_before_the_first_update_the_wind_is_unknown():
    obs = WindObserver(_scenario(), estimate_heading=False)
    w, P = obs.wind_at(0)
    assert np.all(w == 0.0) and P[0, 0] == UNKNOWN_WIND_VAR


@pytest.mark.slow
def test_converges_within_its_covariance():
    """NEES of the horizontal wind at the end of 40 independent runs of data that follow the observer's model (a
    constant wind, an accelerometer bias drawn from the belief, the belief's accelerometer and attitude noise, the
    vertical wind at zero): their mean must lie in the two-sided 99% chi-square band of 2 x 40 dof, and the error be
    small."""
    rng = np.random.default_rng(3)
    runs = 40
    nees, errors = [], []
    scn = _scenario(gust_std_mps=0.01, specific_force_std_mps2=1e-3, vertical_std_mps=0.0)
    for _ in range(runs):
        wind = np.array([rng.uniform(-8, 8), rng.uniform(-8, 8), 0.0])
        obs = WindObserver(scn, estimate_heading=False)
        w = _fly(
            obs, rng, wind, duration_s=30.0, accel_bias=rng.normal(0.0, 0.02, 2), pass_heading=True, heading_var=0.0,
            attitude_std_rad=math.radians(0.5),
        )  # fmt: skip
        P = obs.wind_at(int(30 * NS))[1][:2, :2]
        e = w[:2] - wind[:2]
        nees.append(float(e @ np.linalg.solve(P, e)))
        errors.append(e)
    lo, hi = stats.chi2.ppf([0.005, 0.995], 2 * runs) / runs
    assert lo <= np.mean(nees) <= hi, (np.mean(nees), lo, hi)
    assert np.sqrt(np.mean(np.square(errors))) < 0.3


def test_the_quadratic_drag_is_weak_at_low_airspeed():
    """Hovering in a light wind: less information per update (the drag's slope is proportional to the airspeed), so
    with a steady wind a larger reported std than in a strong wind after the same time."""
    std = {}
    for speed in (1.0, 8.0):
        obs = WindObserver(_scenario(gust_std_mps=0.01), estimate_heading=False)
        _fly(obs, np.random.default_rng(0), np.array([speed, 0.0, 0.0]), duration_s=20.0, hover=True, pass_heading=True)
        std[speed] = math.sqrt(obs.wind_at(int(20 * NS))[1][0, 0])
    assert std[1.0] > 3.0 * std[8.0], std


def test_more_drag_in_the_world_than_in_the_beliefs_overestimates_the_wind():
    """World drag x1.5 over the nominal vehicle's, hovering: the measured force needs sqrt(1.5) times the airspeed,
    so the estimate lies along the true wind, about 22% longer."""
    wind = np.array([6.0, -4.0, 0.0])
    obs = WindObserver(_scenario(), estimate_heading=False)
    w = _fly(obs, np.random.default_rng(1), wind, hover=True, drag_coeff=np.array([0.06, 0.06, 0.12]), pass_heading=True)
    ratio = float(np.linalg.norm(w[:2]) / np.linalg.norm(wind[:2]))
    cos = float(w[:2] @ wind[:2] / (np.linalg.norm(w[:2]) * np.linalg.norm(wind[:2])))
    assert ratio == pytest.approx(math.sqrt(1.5), rel=0.05)
    assert cos > 0.995


def test_the_hosts_accelerometer_bias_is_taken_off_the_drag():
    """Hovering in a 2 m/s wind with an accelerometer bias of three times its assumed std (0.06 m/s^2): unknown to
    the observer it reads as drag, a wind error of about ``b m / (2 mu |v_a|)`` (0.56 m/s); handed the host's
    estimate of the bias (here off by a tenth), the error is a tenth of that."""
    wind = np.array([2.0, 0.0, 0.0])
    bias = np.array([0.06, 0.0])
    errors = {}
    for host in (None, np.array([0.054, 0.0, 0.0])):
        obs = WindObserver(_scenario(gust_std_mps=0.3), estimate_heading=False)
        w = _fly(obs, np.random.default_rng(3), wind, hover=True, accel_bias=bias, pass_heading=True, host_accel_bias=host)
        errors[host is None] = float(np.linalg.norm(w[:2] - wind[:2]))
    assert errors[True] > 0.4, errors
    assert errors[False] < 0.12, errors


@pytest.mark.slow
def test_the_heading_state_finds_the_heading_bias_from_velocity_changes():
    """The ekf's configuration: no heading from the host; a 20 deg heading bias is found from the ground velocity
    changing against the measured airspeed, and the wind with it (a steady wind: a gusty one that wanders as fast as
    the velocity changes explains the rotation as well)."""
    wind = np.array([3.0, -4.0, 0.0])
    obs = WindObserver(_scenario(gust_std_mps=0.1), estimate_heading=True, heading_std_rad=math.radians(30.0))
    w = _fly(obs, np.random.default_rng(2), wind, duration_s=120.0, heading_bias_rad=math.radians(20.0))
    assert obs.heading_bias_rad is not None
    assert math.degrees(obs.heading_bias_rad) == pytest.approx(20.0, abs=3.0)
    assert np.linalg.norm(w[:2] - wind[:2]) < 0.5


def test_ignoring_the_heading_bias_rotates_the_wind():
    """The same data with the heading bias neither estimated nor passed: the wind comes out rotated by about b |v_a|."""
    wind = np.array([3.0, -4.0, 0.0])
    obs = WindObserver(_scenario(), estimate_heading=False)
    w = _fly(obs, np.random.default_rng(2), wind, duration_s=60.0, heading_bias_rad=math.radians(20.0))
    assert np.linalg.norm(w[:2] - wind[:2]) > 1.0


def test_disabled_observer_reports_nothing():
    obs = WindObserver(_scenario(enabled=False), estimate_heading=False)
    _fly(obs, np.random.default_rng(0), np.array([5.0, 0.0, 0.0]), duration_s=2.0)
    assert obs.wind_at(0)[1][0, 0] == UNKNOWN_WIND_VAR


def test_in_the_reported_heading_frame_the_airspeed_is_right_and_the_heading_spread_covers_the_wind_in_E():
    """The ekf's configuration: the observer takes the reported heading as true (a 20 deg bias it does not see). Its
    wind is the airspeed rotated by the bias, so the airspeed rotated back by the reported heading is right (what the
    controllers use, within the covariance given the heading), while the wind in E is off by about ``b |v_a|``;
    :meth:`WindObserver.cov_with_heading` with the assumed 30 deg spread covers that error, the given-heading one does not."""
    wind = np.array([6.0, -8.0, 0.0])
    bias = math.radians(20.0)
    obs = WindObserver(_scenario(gust_std_mps=0.1), estimate_heading=False)
    end = round(30.0 * NS)
    w = _fly(obs, np.random.default_rng(4), wind, duration_s=30.0, hover=True, heading_bias_rad=bias)
    _, cov_given = obs.wind_at(end)
    cov_E = obs.cov_with_heading(end, np.zeros(3), math.radians(30.0) ** 2)
    err = w[:2] - wind[:2]
    assert np.linalg.norm(err) > 3.0  # about 20 deg of a 10 m/s airspeed
    assert float(err @ np.linalg.solve(cov_given[:2, :2], err)) > 100.0  # overconfident about the wind in E
    assert float(err @ np.linalg.solve(cov_E[:2, :2], err)) < stats.chi2.ppf(0.99, 2)  # honest
    # the airspeed rotated back by the reported heading (as the controllers do) is the true one
    va_rep = rot_z(bias).T @ (np.zeros(3) - w)
    assert np.linalg.norm(va_rep[:2] - (-wind[:2])) < 3.0 * math.sqrt(max(cov_given[0, 0], cov_given[1, 1])) + 0.1
