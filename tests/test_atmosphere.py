"""The ISA troposphere (shipnav.atmosphere): the ICAO table, the inverse, the slope, bad pressures."""

from __future__ import annotations

import math

import pytest

from shipnav.atmosphere import altitude_from_pressure, pressure_from_altitude, pressure_per_metre

# ICAO standard atmosphere (Doc 7488): pressure, Pa, at geopotential altitude, m
ICAO = [(-500.0, 107477.5), (0.0, 101325.0), (1000.0, 89874.6), (5000.0, 54019.9), (11000.0, 22632.1)]


@pytest.mark.parametrize(("h", "p"), ICAO)
def test_the_icao_table(h: float, p: float) -> None:
    assert pressure_from_altitude(h) == pytest.approx(p, abs=0.1)
    assert altitude_from_pressure(p) == pytest.approx(h, abs=0.02)


def test_round_trip_and_qnh() -> None:
    for h in (-100.0, 0.0, 3.7, 488.0, 2500.0):
        for qnh in (98000.0, 101325.0, 103500.0):
            assert altitude_from_pressure(pressure_from_altitude(h, qnh), qnh) == pytest.approx(h, abs=1e-8)
    # a higher sea-level pressure reads the same pressure as a higher altitude: ~8.3 m per hPa near sea level
    assert altitude_from_pressure(101325.0, 101425.0) == pytest.approx(8.3, abs=0.1)


def test_slope_is_the_derivative() -> None:
    assert pressure_per_metre(0.0) == pytest.approx(12.01, abs=0.01)
    for h in (0.0, 500.0, 3000.0):
        numeric = (pressure_from_altitude(h - 0.5) - pressure_from_altitude(h + 0.5)) / 1.0
        assert pressure_per_metre(h) == pytest.approx(numeric, rel=1e-6)


@pytest.mark.parametrize("p", [math.nan, 0.0, -5.0, math.inf * -1])
def test_a_pressure_that_is_not_positive_is_nan(p: float) -> None:
    assert math.isnan(altitude_from_pressure(p))
