"""The barometer in the graph (estimation.graph.baro): the factor, bad readings, and a GPS outage held by the baro."""

from __future__ import annotations

import dataclasses
import math

import gtsam
import numpy as np
import pytest
from ekf_synthetic import SynthConfig, generate, run
from gtsam.symbol_shorthand import A, X

from shipnav.atmosphere import pressure_from_altitude
from shipnav.config import Scenario
from shipnav.estimation.base import create_estimator
from shipnav.estimation.graph.baro import baro_factor
from shipnav.estimation.graph.builder import GraphBuilder
from shipnav.records import BaroPressure, GpsFix, GpsSource, ImuSample

NS = 1_000_000_000


def test_the_factor_is_height_plus_offset_minus_reading_with_its_jacobians() -> None:
    pose = gtsam.Pose3(gtsam.Rot3.Rz(0.7) * gtsam.Rot3.Ry(0.3) * gtsam.Rot3.Rx(-0.2), np.array([3.0, -4.0, 12.5]))
    f = baro_factor(X(0), A(0), 11.8, 0.25)
    values = gtsam.Values()
    values.insert(X(0), pose)
    values.insert(A(0), 0.6)
    assert f.unwhitenedError(values)[0] == pytest.approx(12.5 + 0.6 - 11.8, abs=1e-9)
    assert f.error(values) == pytest.approx(0.5 * (1.3 / 0.25) ** 2, rel=1e-9)
    # Jacobians against central differences (pose perturbed on the right, as gtsam does)
    jac = f.linearize(values)
    J, _ = jac.jacobian()  # columns in the order of the factor's keys: the pose (6), the offset (1)
    assert list(jac.keys()) == [X(0), A(0)]
    H_pose, H_a = J[:, :6], J[:, 6:]
    h = 1e-6
    numeric = np.zeros(6)
    for i in range(6):
        d = np.zeros(6)
        d[i] = h
        up, down = gtsam.Values(values), gtsam.Values(values)
        up.update(X(0), pose.retract(d))
        down.update(X(0), pose.retract(-d))
        numeric[i] = (f.unwhitenedError(up)[0] - f.unwhitenedError(down)[0]) / (2 * h)
    np.testing.assert_allclose(H_pose.ravel() * 0.25, numeric, atol=1e-6)  # linearize() whitens by 1 / sigma
    assert H_a.ravel()[0] * 0.25 == pytest.approx(1.0)
    np.testing.assert_allclose(numeric[3:], pose.rotation().matrix()[2], atol=1e-6)  # d p_z / d t_body = row z of R


def test_a_nan_or_negative_pressure_is_counted_not_used() -> None:
    builder = GraphBuilder(Scenario(), "fgo")
    builder.process(BaroPressure(0, math.nan))
    builder.process(BaroPressure(1, 0.0))
    builder.process(BaroPressure(2, 101000.0))
    kinds = [(e.kind, e.detail) for e in builder.events]
    assert [k for k, _ in kinds] == ["input", "input"] and "(2 so far)" in kinds[1][1]
    assert len(builder.baro.waiting) == 1


def _with_baro(run_, scenario: Scenario, outage_s: tuple[float, float], baro: bool, offset_m: float = 1.3) -> list:
    """The run's records without quadrotor GPS in ``outage_s`` and (``baro``) with 25 Hz baro readings ``offset_m`` high."""
    rng = np.random.default_rng(5)
    out = []
    for r in run_.records:
        if isinstance(r, GpsFix) and r.source is GpsSource.QUAD and outage_s[0] * NS <= r.stamp_ns < outage_s[1] * NS:
            continue
        out.append(r)
        if baro and isinstance(r, ImuSample) and round(r.stamp_ns / 1e7) % 4 == 0:
            z = run_.p_E_Q[round(r.stamp_ns / 1e7), 2]
            out.append(BaroPressure(r.stamp_ns, pressure_from_altitude(scenario.datum.alt_m + z + offset_m + 0.2 * rng.standard_normal())))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("estimator", ["fgo", "ekf"])
def test_the_baro_holds_the_height_through_a_25_s_gps_outage(estimator: str) -> None:
    scenario = Scenario()
    cfg = SynthConfig(duration_s=40.0, seed=3, accel_bias_std=0.05, gps_bias_std=(1.0, 1.0), occlusions_s=((0.0, 1000.0),))
    run_ = generate(cfg, scenario)
    drift = {}
    for baro in (True, False):
        trace = run(
            create_estimator(estimator, scenario), dataclasses.replace(run_, records=_with_baro(run_, scenario, (15.0, 40.0), baro)), 10
        )
        t = run_.t_ns[trace.idx] / NS
        e = trace.p_E_Q[:, 2] - run_.p_E_Q[trace.idx, 2]
        e15 = e[np.argmin(np.abs(t - 15.0))]
        drift[baro] = float(np.abs(e[t >= 15.0] - e15).max())
    assert drift[True] < 0.6  # measured 0.25 m (fgo), 0.30 m (ekf)
    assert drift[False] > 5.0  # measured 13.0 m (fgo), 10.2 m (ekf): the IMU alone


@pytest.mark.slow
def test_fgo_batch_solves_with_the_baro_offset_chain() -> None:
    scenario = Scenario()
    cfg = SynthConfig(duration_s=12.0, seed=3, gps_bias_std=(1.0, 1.0), occlusions_s=((0.0, 1000.0),))
    run_ = generate(cfg, scenario)
    est = create_estimator("fgo-batch", scenario)
    for r in _with_baro(run_, scenario, (6.0, 12.0), True):
        est.process(r)
    e = est.estimate(run_.t_ns[-1])
    assert e is not None and abs(e.p_E_Q[2] - run_.p_E_Q[-1, 2]) < 1.5
    assert not [ev for ev in est.drain_events() if ev.kind == "batch_failure"]
