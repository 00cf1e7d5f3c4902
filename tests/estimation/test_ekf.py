"""The ``ekf`` estimator as the controller and the offline tools see it."""

import itertools
import math

import numpy as np
from ekf_synthetic import SynthConfig, generate, run

from shipnav.config import Scenario
from shipnav.estimation.base import Estimator, create_estimator, known_estimators
from shipnav.estimation.ekf import EkfEstimator
from shipnav.records import GpsFix, ImuSample, QuadTruth

NS = 1_000_000_000


def test_registered_and_protocol():
    assert "ekf" in known_estimators()
    est = create_estimator("ekf", Scenario())
    assert isinstance(est, EkfEstimator) and isinstance(est, Estimator)
    assert est.name == "ekf" and est.uses_truth is False


def test_none_before_the_first_gps_fix_then_reported_yaw_and_honest_heading_variance():
    scenario = Scenario()
    run_ = generate(SynthConfig(duration_s=3.0, seed=31, heading_bias_deg=30.0), scenario)
    est = EkfEstimator(scenario)
    first_fix = next(i for i, r in enumerate(run_.records) if isinstance(r, GpsFix))
    for rec in run_.records[:first_fix]:
        est.process(rec)
    assert est.estimate(0) is None
    nav = None
    for rec in run_.records[first_fix:]:
        est.process(rec)
        if isinstance(rec, ImuSample):
            nav = est.estimate(rec.stamp_ns)
    assert nav is not None and nav.relative_valid and nav.inertial_valid
    true_yaw = run_.yaw[-1]
    assert abs(math.remainder(nav.yaw_rad - true_yaw - math.radians(30.0), 2 * math.pi)) < math.radians(4.0)
    assert nav.heading_bias_rad == 0.0
    assert math.isclose(nav.heading_bias_var_rad2, math.radians(30.0) ** 2)


def test_truth_records_are_ignored():
    scenario = Scenario()
    run_ = generate(SynthConfig(duration_s=4.0, seed=32), scenario)
    a, b = EkfEstimator(scenario), EkfEstimator(scenario)
    ta = run(a, run_, every=20, feed_truth=True)
    tb = run(b, run_, every=20, feed_truth=False)
    assert any(isinstance(r, QuadTruth) for r in run_.records)
    assert np.array_equal(ta.p_Qp_M, tb.p_Qp_M) and np.array_equal(ta.p_E_Q, tb.p_E_Q)


def test_estimate_does_not_mutate_the_filter():
    scenario = Scenario()
    run_ = generate(SynthConfig(duration_s=6.0, seed=33, latency_s=0.2), scenario)
    a, b = EkfEstimator(scenario), EkfEstimator(scenario)
    for rec in run_.records:
        a.process(rec)
        b.process(rec)
        if isinstance(rec, ImuSample):
            ahead = a.estimate(rec.stamp_ns + 70_000_000)  # ask a's future, twice
            again = a.estimate(rec.stamp_ns + 70_000_000)
            if ahead is not None:
                assert np.array_equal(ahead.p_Qp_M, again.p_Qp_M) and np.array_equal(ahead.p_E_Q, again.p_E_Q)
    na, nb = a.estimate(run_.t_ns[-1]), b.estimate(run_.t_ns[-1])
    assert np.array_equal(na.p_Qp_M, nb.p_Qp_M) and np.array_equal(na.cov_relative, nb.cov_relative)
    assert np.array_equal(na.p_E_Q, nb.p_E_Q) and np.array_equal(na.p_E_S, nb.p_E_S)


def test_estimate_propagates_between_samples():
    # the estimate 200 ms after the last sample is the prediction, closer to the truth then than the stale state
    scenario = Scenario()
    run_ = generate(SynthConfig(duration_s=8.0, seed=34), scenario)
    est = EkfEstimator(scenario)
    errs_now, errs_stale = [], []
    for rec in run_.records:
        est.process(rec)
        if isinstance(rec, ImuSample) and 2 * NS < rec.stamp_ns < 7 * NS and rec.stamp_ns % (100 * 1_000_000) == 0:
            k = int(np.searchsorted(run_.t_ns, rec.stamp_ns)) + 20
            ahead = est.estimate(int(run_.t_ns[k]))
            errs_now.append(np.linalg.norm(ahead.p_Qp_M - run_.p_Qp_M[k]))
            errs_stale.append(np.linalg.norm(est.estimate(rec.stamp_ns).p_Qp_M - run_.p_Qp_M[k]))
    # measured: 0.089 m propagated, 0.242 m stale
    assert np.mean(errs_now) < 0.12
    assert np.mean(errs_stale) > 2.0 * np.mean(errs_now)


def test_drain_events_returns_then_clears():
    scenario = Scenario()
    run_ = generate(SynthConfig(duration_s=2.0, seed=35, foreign_tag_every=4), scenario)
    est = EkfEstimator(scenario)
    run(est, run_, every=50)
    events = est.drain_events()
    assert {e.kind for e in events} >= {"init", "tag_dropped"}
    assert all(a.stamp_ns <= b.stamp_ns for a, b in itertools.pairwise(events))
    assert est.drain_events() == []
