"""What keeps ``fgo`` fast without changing what it estimates."""

from __future__ import annotations

import gtsam
import numpy as np
from gtsam.symbol_shorthand import X

from shipnav.estimation.base import create_estimator
from shipnav.estimation.graph.solver import WILDFIRE_THRESHOLD, FixedLagSolver
from shipnav.records import ImuSample

from .conftest import make_run, synthetic_scenario


def test_custom_factors_see_the_smoothers_own_values_not_a_copy() -> None:
    """gtsam passes ISAM2's linearisation point to a CustomFactor's error function; the solver keeps a Python wrapper of
    it alive, so pybind11 hands over that object instead of copying the whole window at each call."""
    solver = FixedLagSolver(1.0, 1.0, 0.05, 10, 1.0)
    seen: list[bool] = []

    def error(this: gtsam.CustomFactor, values: gtsam.Values, H: list | None) -> np.ndarray:
        seen.append(values is solver.theta)
        T = values.atPose3(this.keys()[0])
        if H is not None:
            H[0] = np.eye(6)
        return gtsam.Pose3.Logmap(T)

    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    for k in range(3):
        graph.add(gtsam.CustomFactor(gtsam.noiseModel.Isotropic.Sigma(6, 0.1), [X(k)], error))
        values.insert(X(k), gtsam.Pose3(gtsam.Rot3.Ypr(0.01 * k, 0.0, 0.0), np.array([0.1, 0.2, 0.3])))
    solver.update(graph, values, {X(k): 0.1 * k for k in range(3)})
    assert seen and all(seen)
    assert solver.theta.size() == 3


def test_the_wind_observers_reading_is_the_estimates() -> None:
    """``velocity_estimate`` (what the wind observer reads at each of its updates) gives the numbers of ``nav_estimate``."""
    sc = synthetic_scenario()
    run = make_run(sc, seed=2, duration_s=4.0)
    est = create_estimator("fgo", sc)
    checked = 0
    for rec in run.records:
        est.process(rec)
        if isinstance(rec, ImuSample) and rec.stamp_ns % 50_000_000 == 0:
            light, full = est.builder.velocity_estimate(), est.builder.nav_estimate(rec.stamp_ns)
            assert (light is None) == (full is None)
            if light is None:
                continue
            v_E_Q, cov_v, yaw, heading_var, _accel_bias = light
            assert np.array_equal(v_E_Q, full.v_E_Q) and np.array_equal(cov_v, full.cov_quad[3:, 3:])
            assert yaw == full.yaw_rad and heading_var == full.heading_bias_var_rad2
            checked += int(heading_var > 0.0)
    assert checked > 20


def test_the_wildfire_threshold_leaves_the_latest_keyframe_exact() -> None:
    """With ISAM2's back-substitution cut at ``WILDFIRE_THRESHOLD`` the latest keyframe is the full solution's (it is
    re-eliminated at every update), and the window's older keyframes lag it by no more than about the threshold."""
    sc = synthetic_scenario()
    run = make_run(sc, seed=2, duration_s=6.0)
    est = create_estimator("fgo", sc)
    worst_latest, worst_older = 0.0, 0.0
    for rec in run.records:
        est.process(rec)
        b = est.builder
        if isinstance(rec, ImuSample) and b.initialized and b.k_latest % 10 == 0 and b.estimate_values.exists(X(b.k_latest)):
            best = b.solver.smoother.getISAM2().calculateBestEstimate()
            for k in range(b.k_latest, max(b.k_latest - 20, -1), -1):
                if not best.exists(X(k)):
                    break
                d = float(np.max(np.abs(gtsam.Pose3.Logmap(best.atPose3(X(k)).between(b.estimate_values.atPose3(X(k)))))))
                if k == b.k_latest:
                    worst_latest = max(worst_latest, d)
                else:
                    worst_older = max(worst_older, d)
    assert worst_latest < 1e-9
    assert worst_older < 5 * WILDFIRE_THRESHOLD
