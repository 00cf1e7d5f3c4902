"""The ``truth`` oracle."""

import math

import numpy as np
from ekf_synthetic import SynthConfig, generate

from shipnav.config import MissionConfig, Scenario
from shipnav.estimation.base import create_estimator
from shipnav.estimation.truth import TruthEstimator
from shipnav.records import ImuSample, QuadTruth, SensorBiasTruth, ShipTruth, TagDetections

NS = 1_000_000_000


def feed_all(est, run_):
    out = []
    for rec in run_.records:
        est.process(rec)
        if isinstance(rec, ImuSample):
            nav = est.estimate(rec.stamp_ns)
            if nav is not None:
                out.append((rec.stamp_ns, nav))
    return out


def test_registered_and_reads_truth():
    est = create_estimator("truth", Scenario())
    assert isinstance(est, TruthEstimator) and est.uses_truth is True
    assert est.estimate(0) is None


def test_exact_relative_state_in_bfi_of_the_true_yaw():
    scenario = Scenario()
    run_ = generate(SynthConfig(duration_s=4.0, seed=41, heading_bias_deg=25.0, ship_v_E=(1.0, 2.0, 0.0)), scenario)
    est = TruthEstimator(scenario)
    # QuadTruth/ShipTruth of a tick come after its ImuSample: estimate after each truth pair instead
    k = 0
    for rec in run_.records:
        est.process(rec)
        if isinstance(rec, ShipTruth):
            nav = est.estimate(rec.stamp_ns)
            assert np.allclose(nav.p_Qp_M, run_.p_Qp_M[k], atol=1e-9)
            assert np.allclose(nav.v_Qp_M, run_.v_Qp_M[k], atol=1e-9)
            assert np.allclose(nav.p_E_Q, run_.p_E_Q[k], atol=1e-9)
            assert math.isclose(nav.yaw_rad, run_.yaw[k], abs_tol=1e-12)
            k += 1
    assert k == len(run_.t_ns)
    nav = est.estimate(int(run_.t_ns[-1]))
    bias = [r for r in run_.records if isinstance(r, SensorBiasTruth)][-1]
    assert math.isclose(nav.heading_bias_rad, math.radians(25.0))
    assert np.array_equal(nav.gps_bias_quad_E_m, bias.gps_bias_quad_E_m)
    ship = [r for r in run_.records if isinstance(r, ShipTruth)][-1]
    quad = [r for r in run_.records if isinstance(r, QuadTruth)][-1]
    c, s = math.cos(run_.yaw[-1]), math.sin(run_.yaw[-1])
    R_Qp_E = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    assert np.allclose(nav.R_Qp_M, R_Qp_E @ ship.T_E_M.R)
    assert np.allclose(quad.T_E_Q.p, nav.p_E_Q)


def test_extrapolates_at_constant_velocity_between_truth_records():
    scenario = Scenario()
    run_ = generate(SynthConfig(duration_s=1.0, seed=42), scenario)
    est = TruthEstimator(scenario)
    feed_all(est, run_)
    last = [r for r in run_.records if isinstance(r, QuadTruth)][-1]
    nav = est.estimate(last.stamp_ns + 20_000_000)
    assert np.allclose(nav.p_E_Q, last.T_E_Q.p + 0.02 * last.v_E_Q)


def test_relative_valid_follows_detection_arrival_and_tag_loss_timeout():
    scenario = Scenario(mission=MissionConfig(tag_loss_timeout_s=1.0))  # the timings below assume 1 s
    run_ = generate(SynthConfig(duration_s=8.0, seed=43, latency_s=0.3, occlusions_s=((3.0, 5.0),)), scenario)
    out = feed_all(TruthEstimator(scenario), run_)
    t = np.array([s for s, _ in out]) / NS
    valid = np.array([nav.relative_valid for _, nav in out])
    first_arrival = next(r.arrival_ns for r in run_.records if isinstance(r, TagDetections)) / NS
    assert not valid[t < first_arrival - 1e-6].any()
    assert valid[(t >= first_arrival) & (t < 4.2)].all()  # last frame before 3.0 arrives at ~3.26
    assert not valid[(t > 4.3) & (t < 5.3)].any()
    assert valid[t > 5.4].all()
