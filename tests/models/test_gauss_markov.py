"""First-order Gauss-Markov biases (GPS, heading): steady-state std and growth from zero."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shipnav.config import GpsConfig, ImuConfig
from shipnav.frames import Datum
from shipnav.models.sensors import GaussMarkov, GpsSensor, ImuSensor
from shipnav.records import GpsSource


def test_steady_state_std_of_a_long_chain() -> None:
    gm = GaussMarkov(np.array([3.5, 3.5, 4.0]), 30.0, np.random.default_rng(2))
    values = np.array([gm.step(1.0).copy() for _ in range(30000)])  # 1000 correlation times
    np.testing.assert_allclose(np.std(values, axis=0), [3.5, 3.5, 4.0], rtol=0.10)
    lag = 30
    x = values[:, 0]
    rho = np.mean(x[:-lag] * x[lag:]) / np.mean(x * x)
    assert rho == pytest.approx(math.exp(-1.0), abs=0.05)


@pytest.mark.parametrize("dt", [0.1, 1.0])
def test_growth_from_zero_is_independent_of_the_step(dt: float) -> None:
    n = 4000
    gm = GaussMarkov(np.full(n, 2.0), 120.0, np.random.default_rng(3), initial=np.zeros(n))
    for _ in range(round(60.0 / dt)):
        gm.step(dt)
    expected = 2.0 * math.sqrt(1.0 - math.exp(-2.0 * 60.0 / 120.0))
    assert np.std(gm.value) == pytest.approx(expected, rel=0.05)


def test_sensors_use_their_configured_bias_models() -> None:
    gps = GpsSensor(GpsConfig(), GpsSource.QUAD, Datum(44.0, -63.0), np.random.default_rng(0))
    np.testing.assert_allclose(gps.bias.sigma, [3.5, 3.5, 1.0])
    assert gps.bias.tau_s == 300.0
    # the paper's "wander to about 5 m": RMS horizontal radius of the stationary bias
    assert math.hypot(gps.bias.sigma[0], gps.bias.sigma[1]) == pytest.approx(5.0, rel=0.02)
    imu = ImuSensor(ImuConfig(), np.random.default_rng(0))
    assert imu.heading_bias_rad == pytest.approx(math.radians(20.0))
    assert imu._heading_gm.sigma[0] == pytest.approx(math.radians(2.0))
