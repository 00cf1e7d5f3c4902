"""The simulated barometer (models.sensors.BaroSensor and the world's stream): white noise, drift, QNH, rate."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from shipnav.atmosphere import altitude_from_pressure, pressure_per_metre
from shipnav.config import BaroConfig, Scenario
from shipnav.frames import GRAVITY_MPS2, Datum
from shipnav.models.sensors import BaroSensor
from shipnav.records import AttitudeCommand, BaroPressure, QuadTruth
from shipnav.sim.world import World

NS = 1_000_000_000


def _errors(cfg: BaroConfig, seconds: float, seed: int = 4, height_m: float = 12.0) -> np.ndarray:
    """Altitude read minus the true altitude, at the configured rate, over ``seconds``."""
    datum = Datum(44.6, -63.6, 30.0)
    baro = BaroSensor(cfg, datum, np.random.default_rng(seed))
    dt = 1.0 / cfg.rate_hz
    out = []
    for k in range(round(seconds * cfg.rate_hz)):
        (r,) = baro.sample(round(k * dt * NS), dt, height_m)
        out.append(altitude_from_pressure(r.pressure_pa, cfg.sea_level_pressure_pa) - (datum.alt_m + height_m))
    return np.array(out)


def test_white_noise_and_drift_statistics() -> None:
    cfg = BaroConfig(rate_hz=25.0, noise_std_m=0.3, drift_std_m=1.5, drift_tau_s=60.0)
    e = _errors(cfg, 6000.0)  # 100 correlation times
    # consecutive samples: the drift moves 1.5 sqrt(2 * 0.04 / 60) = 0.05 m between them, the white noise sqrt(2) 0.3
    assert np.std(np.diff(e)) / math.sqrt(2.0) == pytest.approx(0.3, rel=0.05)
    drift = np.convolve(e, np.ones(250) / 250, mode="valid")  # 10 s means: the white noise averages out to 0.02 m
    assert np.std(drift) == pytest.approx(1.5, rel=0.2)
    lag = round(60.0 * 25)
    rho = np.mean((drift[:-lag] - drift.mean()) * (drift[lag:] - drift.mean())) / np.var(drift)
    assert rho == pytest.approx(math.exp(-1.0), abs=0.15)


def test_no_drift_no_noise_reads_the_altitude_and_qnh_shifts_it() -> None:
    exact = BaroConfig(noise_std_m=0.0, drift_std_m=0.0)
    assert np.max(np.abs(_errors(exact, 2.0))) < 1e-6
    # on a high-pressure day the air at 10 m is denser than ISA's: read with the standard 101325 Pa it is ~8.3 m lower per 100 Pa
    high = BaroConfig(noise_std_m=0.0, drift_std_m=0.0, sea_level_pressure_pa=101425.0)
    baro = BaroSensor(high, Datum(44.6, -63.6, 0.0), np.random.default_rng(0))
    (r,) = baro.sample(0, 0.04, 10.0)
    assert altitude_from_pressure(r.pressure_pa) - 10.0 == pytest.approx(-8.3, abs=0.1)


def test_reported_variance_and_disabled() -> None:
    cfg = BaroConfig(noise_std_m=0.25)
    baro = BaroSensor(cfg, Datum(44.6, -63.6, 0.0), np.random.default_rng(0))
    (r,) = baro.sample(0, 0.04, 5.0)
    assert r.variance_pa2 == pytest.approx((0.25 * pressure_per_metre(0.0)) ** 2, rel=1e-9)
    off = BaroSensor(dataclasses.replace(cfg, enabled=False), Datum(44.6, -63.6, 0.0), np.random.default_rng(0))
    assert off.sample(0, 0.04, 5.0) == []


def test_initial_drift_is_kept() -> None:
    e = _errors(BaroConfig(noise_std_m=0.0, drift_std_m=1.0, drift_tau_s=600.0, initial_drift_m=3.0), 0.2)
    assert e[0] == pytest.approx(3.0, abs=0.05)


def test_the_world_reports_the_baro_at_its_rate_and_altitude() -> None:
    sc = Scenario()
    sc = dataclasses.replace(
        sc,
        baro=dataclasses.replace(sc.baro, rate_hz=40.0, drift_std_m=0.0, noise_std_m=0.1),
        sim=dataclasses.replace(sc.sim, truth_rate_hz=40.0),
    )
    world = World(sc, 3)
    hover = AttitudeCommand(0, 0.0, 0.0, 0.0, sc.quadrotor.mass_kg * GRAVITY_MPS2)
    records = []
    for k in range(1, 41):
        records.extend(world.step(hover, k * NS // 20))
    baro = [r for r in records if isinstance(r, BaroPressure)]
    assert len(baro) == 80  # 40 Hz over 2 s
    truth = {r.stamp_ns: r for r in records if isinstance(r, QuadTruth)}
    errors = [altitude_from_pressure(b.pressure_pa) - truth[b.stamp_ns].T_E_Q.p[2] for b in baro if b.stamp_ns in truth]
    assert len(errors) == 80 and abs(np.mean(errors)) < 0.05 and np.std(errors) == pytest.approx(0.1, rel=0.25)
    # the baro stream has its own random stream: the other records are the same with it off
    off = dataclasses.replace(sc, baro=dataclasses.replace(sc.baro, enabled=False))
    w2 = World(off, 3)
    other = [r for k in range(1, 41) for r in w2.step(hover, k * NS // 20)]
    assert [type(r) for r in other] == [type(r) for r in records if not isinstance(r, BaroPressure)]
