"""The BFI relative filter (paper eq. 24) against seeded synthetic truth."""

import dataclasses
import math

import numpy as np
import pytest
from ekf_synthetic import SynthConfig, generate, quiet, run, truth_velocity_prior
from scipy.stats import chi2

from shipnav.config import EkfConfig, MissionConfig, Scenario
from shipnav.estimation.bfi import BfiRelativeFilter
from shipnav.estimation.ekf import EkfEstimator
from shipnav.frames import Transform
from shipnav.records import AttitudeCommand, ImuSample, TagDetections

NS = 1_000_000_000


def make_filter(scenario: Scenario, **ekf) -> BfiRelativeFilter:
    return BfiRelativeFilter.from_scenario(scenario, dataclasses.replace(scenario.estimator.ekf, **ekf))


def feed(bfi: BfiRelativeFilter, records, prior=None, stop_ns=None) -> None:
    for rec in records:
        if stop_ns is not None and getattr(rec, "stamp_ns", 0) > stop_ns:
            return
        if isinstance(rec, ImuSample):
            bfi.process_imu(rec.stamp_ns, rec.R_E_Q_reported, rec.gyro_Q_radps, rec.specific_force_Q_mps2, rec.attitude_cov)
        elif isinstance(rec, AttitudeCommand):
            bfi.process_thrust(rec.thrust_N)
        elif isinstance(rec, TagDetections) and rec.detections:
            bfi.process_detections(rec.stamp_ns, rec.detections, prior)


def prediction_errors(mode: str, **synth) -> tuple[float, float]:
    """Initialise on the one (noise-free) detection at 63 ms, then predict for 2.5 s: the
    largest position and velocity errors against the truth."""
    scenario = Scenario()
    run_ = generate(quiet(duration_s=2.6, occlusions_s=((0.1, 99.0),), **synth), scenario)
    bfi = make_filter(scenario, relative_prediction=mode)
    feed(bfi, run_.records, truth_velocity_prior(run_))
    assert bfi.initialised
    errs_p, errs_v = [], []
    for k in range(10, len(run_.t_ns), 10):
        x, _, _ = bfi.state_at(int(run_.t_ns[k])) if run_.t_ns[k] > bfi.stamp_ns else (None, None, None)
        if x is None:
            continue
        errs_p.append(np.linalg.norm(x[:3] - run_.p_Qp_M[k]))
        errs_v.append(np.linalg.norm(x[3:] - run_.v_Qp_M[k]))
    # and the state itself at the end of the feed
    k = len(run_.t_ns) - 1
    x_end = bfi.state_at(bfi.stamp_ns)[0]
    errs_p.append(np.linalg.norm(x_end[:3] - run_.p_Qp_M[k]))
    errs_v.append(np.linalg.norm(x_end[3:] - run_.v_Qp_M[k]))
    return max(errs_p), max(errs_v)


def test_accelerometer_prediction_follows_truth_with_rotation_and_moving_ship():
    # yawing at 8 deg/s plus a 20 deg wobble, ship at 2 m/s, quadrotor manoeuvring: 2.5 s of pure prediction
    ep, ev = prediction_errors("accelerometer", ship_v_E=(1.0, 2.0, 0.0), wind_E=(3.0, -4.0, 0.2))
    assert ep < 0.01
    assert ev < 0.01


def test_thrust_prediction_follows_truth_under_the_paper_assumptions():
    # paper eq. 10: still air, ship at rest (the drag term in -Pdot_r is then the quadrotor's airspeed)
    ep, ev = prediction_errors("thrust", ship_v_E=(0.0, 0.0, 0.0), wind_E=(0.0, 0.0, 0.0))
    assert ep < 0.01
    assert ev < 0.01


def test_thrust_prediction_is_biased_by_wind_the_accelerometer_is_not():
    ep_t, _ = prediction_errors("thrust", ship_v_E=(0.0, 2.0, 0.0), wind_E=(3.0, -4.0, 0.2))
    ep_a, _ = prediction_errors("accelerometer", ship_v_E=(0.0, 2.0, 0.0), wind_E=(3.0, -4.0, 0.2))
    assert ep_t > 1.0  # ~2 m/s^2 of unmodelled wind drag over 2.5 s
    assert ep_a < 0.01


def test_ignoring_the_rotation_would_fail():
    # the same check with the yaw change dropped from the prediction: proves the test can fail
    scenario = Scenario()
    run_ = generate(quiet(duration_s=2.6, occlusions_s=((0.1, 99.0),)), scenario)
    bfi = make_filter(scenario)
    records = [dataclasses.replace(r, gyro_Q_radps=np.zeros(3)) if isinstance(r, ImuSample) else r for r in run_.records]
    feed(bfi, records, truth_velocity_prior(run_))
    assert np.linalg.norm(bfi.state_at(bfi.stamp_ns)[0][:3] - run_.p_Qp_M[-1]) > 0.5


def rms_xy(trace, run_, after_s=1.0) -> float:
    sel = trace.valid & (run_.t_ns[trace.idx] > after_s * NS)
    e = trace.p_Qp_M[sel, :2] - run_.p_Qp_M[trace.idx[sel], :2]
    return float(np.sqrt((e**2).sum(1).mean()))


@pytest.fixture(scope="module")
def nominal():
    scenario = Scenario()
    run_ = generate(SynthConfig(duration_s=20.0, seed=3), scenario)
    est = EkfEstimator(scenario)
    return scenario, run_, est, run(est, run_, every=5)


@pytest.mark.slow
def test_relative_rms_with_3cm_tag_noise(nominal):
    _, run_, _, trace = nominal
    assert trace.valid.mean() > 0.98
    assert rms_xy(trace, run_) < 0.06  # 6 m altitude: ~0.045 m measured
    ez = trace.p_Qp_M[trace.valid, 2] - run_.p_Qp_M[trace.idx[trace.valid], 2]
    assert float(np.sqrt((ez**2).mean())) < 0.04


@pytest.mark.slow
def test_relative_rms_at_10m_in_wind():
    scenario = Scenario()
    run_ = generate(SynthConfig(duration_s=15.0, seed=4, altitude_m=10.0, wind_E=(3.0, -4.0, 0.2)), scenario)
    trace = run(EkfEstimator(scenario), run_, every=5)
    assert rms_xy(trace, run_) < 0.08  # roll/pitch noise (0.5 deg) is 9 cm at 10 m per frame


@pytest.mark.slow
def test_relative_estimate_unaffected_by_30deg_heading_bias():
    # the paper's claim: same seed, same noise, heading bias 0 vs 30 deg
    scenario = Scenario()
    rms = []
    for bias in (0.0, 30.0):
        run_ = generate(SynthConfig(duration_s=15.0, seed=5, heading_bias_deg=bias), scenario)
        rms.append(rms_xy(run(EkfEstimator(scenario), run_, every=5), run_))
    assert rms[0] < 0.06
    assert abs(rms[1] - rms[0]) < 0.003


@pytest.mark.slow
def test_nees_inside_chi2_band():
    # the truth pad wanders as white acceleration of the filter's own process noise, so that the
    # model matches; samples 1 s apart (the filter forgets in ~0.3 s) are close to independent
    scenario = Scenario()
    ekf = scenario.estimator.ekf
    psd = (ekf.relative_accel_noise_std_mps2**2, ekf.relative_accel_noise_std_mps2**2, ekf.relative_vertical_accel_noise_std_mps2**2)
    nees = []
    for seed in range(5):
        run_ = generate(SynthConfig(duration_s=16.0, seed=10 + seed, pad_accel_psd=psd), scenario)
        trace = run(EkfEstimator(scenario), run_, every=100)
        for i, k in enumerate(trace.idx):
            if run_.t_ns[k] < 2 * NS or not trace.valid[i]:
                continue
            e = np.concatenate([trace.p_Qp_M[i] - run_.p_Qp_M[k], trace.v_Qp_M[i] - run_.v_Qp_M[k]])
            nees.append(float(e @ np.linalg.solve(trace.cov_rel[i], e)))
    n = len(nees)
    lo, hi = chi2.ppf(0.005, 6 * n) / n, chi2.ppf(0.995, 6 * n) / n
    assert lo < np.mean(nees) < hi, (np.mean(nees), lo, hi, n)


@pytest.mark.slow
@pytest.mark.parametrize(("offset_s", "latencies"), [(0.0, (0.0, 0.3)), (0.013, (0.02, 0.45))])
def test_latency_replay_matches_the_prompt_filter(offset_s, latencies):
    # late detections applied at their exposure time end in the same state as prompt ones. Off the
    # IMU grid (offset 13 ms) a zero-latency frame would use the held roll/pitch of the previous
    # sample rather than the interpolated one, so there the prompt run is 20 ms late.
    scenario = Scenario()
    finals = []
    for latency in latencies:
        cfg = SynthConfig(duration_s=6.0, seed=6, latency_s=latency, exposure_offset_s=offset_s, occlusions_s=((5.4, 99.0),))
        run_ = generate(cfg, scenario)
        bfi = make_filter(scenario)
        feed(bfi, run_.records, truth_velocity_prior(run_))
        finals.append((bfi.x.copy(), bfi.P.copy()))
    (x0, P0), (x1, P1) = finals
    assert np.abs(x0 - x1).max() < 1e-6
    assert np.abs(P0 - P1).max() < 1e-9


@pytest.mark.slow
def test_latency_is_handled_better_than_applying_at_arrival():
    scenario = Scenario()
    run_ = generate(SynthConfig(duration_s=15.0, seed=7, latency_s=0.5), scenario)
    rms_replay = rms_xy(run(EkfEstimator(scenario), run_, every=5), run_)
    naive = dataclasses.replace(
        run_, records=[dataclasses.replace(r, stamp_ns=r.arrival_ns) if isinstance(r, TagDetections) else r for r in run_.records]
    )
    rms_naive = rms_xy(run(EkfEstimator(scenario), naive, every=5), run_)
    assert rms_replay < 0.15  # 0.5 s of prediction on top of every measurement
    assert rms_naive > 1.5 * rms_replay


@pytest.mark.slow
def test_foreign_tag_ids_are_dropped_and_both_pad_tags_fused():
    scenario = Scenario()
    run_ = generate(SynthConfig(duration_s=10.0, seed=8, foreign_tag_every=2), scenario)
    est = EkfEstimator(scenario)
    trace = run(est, run_, every=5)
    events = est.drain_events()
    dropped = [e for e in events if e.kind == "tag_dropped"]
    assert len(dropped) >= 90 and all("id 7" in e.detail for e in dropped)
    assert not [e for e in events if e.kind == "gate_reject"]
    assert rms_xy(trace, run_) < 0.06


def test_gate_rejects_a_20_sigma_tag_outlier(nominal):
    scenario, run_, _, _ = nominal
    bfi = make_filter(scenario)
    frames = [r for r in run_.records if isinstance(r, TagDetections)]
    cut = frames[150].arrival_ns
    feed(bfi, run_.records, stop_ns=cut - 1)
    x_before, P_before, _ = bfi.state_at(bfi.stamp_ns)
    sigma = math.sqrt(float(np.linalg.eigvalsh(P_before[:3, :3] + np.eye(3) * 0.03**2).max()) + (6.0 * math.radians(0.5)) ** 2)
    shift = Transform(np.eye(3), np.array([20.0 * sigma, 0.0, 0.0]))
    bad = frames[150]
    bad_dets = tuple(dataclasses.replace(d, T_C_M=shift @ d.T_C_M) for d in bad.detections)
    accepted = bfi.process_detections(bad.stamp_ns, bad_dets)
    assert accepted == 0
    assert sum(e.kind == "gate_reject" for e in bfi.events) == len(bad_dets)
    assert np.linalg.norm(bfi.state_at(bfi.stamp_ns)[0][:3] - x_before[:3]) < 0.05  # only the prediction moved it
    assert bfi.process_detections(bad.stamp_ns + 1, bad.detections) == len(bad.detections)  # the true frame passes


def _with_ekf(scenario: Scenario, **ekf) -> Scenario:
    return dataclasses.replace(
        scenario, estimator=dataclasses.replace(scenario.estimator, ekf=dataclasses.replace(scenario.estimator.ekf, **ekf))
    )


@pytest.mark.slow
def test_tag_loss_marks_invalid_keeps_propagating_and_reinitialises():
    # the timings below assume a 1 s timeout; the coast-std rule is tested on its own below
    scenario = _with_ekf(Scenario(mission=MissionConfig(tag_loss_timeout_s=1.0)), max_coast_std_m=100.0)
    run_ = generate(SynthConfig(duration_s=12.0, seed=9, occlusions_s=((4.0, 7.0),)), scenario)
    est = EkfEstimator(scenario)
    trace = run(est, run_, every=5)
    t = run_.t_ns[trace.idx] / NS
    assert trace.valid[(t > 1.0) & (t < 4.9)].all()
    assert not trace.valid[(t > 5.1) & (t < 7.0)].any()
    span = scenario.estimator.ekf.min_tag_span_s
    assert not trace.valid[(t > 7.0) & (t < 7.0 + span - 0.06)].any()  # re-initialised, not yet tracked long enough
    assert trace.valid[(t > 7.1 + span)].all()
    coasting = (t > 5.1) & (t < 7.0)
    assert np.isfinite(trace.p_Qp_M[coasting]).all()
    assert (trace.cov_rel[coasting][:, 0, 0] > trace.cov_rel[(t > 1.0) & (t < 4.0)][:, 0, 0].max()).all()
    inits = [e for e in est.drain_events() if e.kind == "init"]
    assert len(inits) == 2 and 7.0 <= inits[1].stamp_ns / NS < 7.1


@pytest.mark.slow
def test_a_coast_is_invalid_once_its_position_std_exceeds_max_coast_std():
    scenario = Scenario()  # tag_loss_timeout_s 2 s: the std rule ends the coast first
    limit = scenario.estimator.ekf.max_coast_std_m
    run_ = generate(SynthConfig(duration_s=9.0, seed=9, occlusions_s=((4.0, 9.0),)), scenario)
    trace = run(EkfEstimator(scenario), run_, every=2)
    t = run_.t_ns[trace.idx] / NS
    std = np.sqrt(np.maximum(np.maximum(trace.cov_rel[:, 0, 0], trace.cov_rel[:, 1, 1]), trace.cov_rel[:, 2, 2]))
    coasting = t > 4.0
    np.testing.assert_array_equal(trace.valid[coasting], std[coasting] <= limit)
    ends = t[coasting & ~trace.valid].min()
    assert 4.1 < ends < 4.0 + scenario.mission.tag_loss_timeout_s - 0.2


def test_a_glimpse_of_the_tag_never_makes_the_relative_estimate_valid():
    """A few frames leave the velocity from the inertial filters (the heading bias rotates it): not usable."""
    scenario = Scenario()
    span = scenario.estimator.ekf.min_tag_span_s
    run_ = generate(SynthConfig(duration_s=8.0, seed=9, occlusions_s=((0.0, 3.0), (3.0 + span - 0.1, 8.0))), scenario)
    est = EkfEstimator(scenario)
    trace = run(est, run_, every=2)
    assert not trace.valid.any()
    assert any(e.kind == "init" for e in est.drain_events())  # it did see the tag


def test_detection_outside_the_history_is_dropped(nominal):
    scenario, run_, _, _ = nominal
    bfi = make_filter(scenario, history_s=0.5)
    frames = [r for r in run_.records if isinstance(r, TagDetections)]
    feed(bfi, run_.records, stop_ns=frames[100].arrival_ns)
    old = frames[60]
    assert bfi.process_detections(old.stamp_ns, old.detections) == 0
    assert bfi.events[-1].kind == "tag_dropped"


def test_config_refuses_unknown_prediction_mode():
    from shipnav.errors import ConfigError

    with pytest.raises(ConfigError, match="relative_prediction"):
        EkfConfig(relative_prediction="magic")


def _coasts_over_a_heaving_deck(**ekf) -> tuple[float, float]:
    """Four 1.5 s tag outages 2 m over a deck heaving 1.2 m at about 7.5 s (narrow band, as a ship's pad at sea state 4):
    the mean NEES of the reported relative height, and its RMS error, 0.3 s into each outage and after."""
    nees, errs = [], []
    occ = tuple((t, t + 1.5) for t in (6.0, 12.0, 18.0, 24.0))
    for seed in range(3):
        scenario = Scenario()
        cfg = dataclasses.replace(scenario.estimator.ekf, **ekf)
        scenario = dataclasses.replace(scenario, estimator=dataclasses.replace(scenario.estimator, ekf=cfg))
        run_ = generate(SynthConfig(duration_s=27.0, seed=20 + seed, altitude_m=2.0, deck_heave_m=1.2, occlusions_s=occ), scenario)
        trace = run(EkfEstimator(scenario), run_, every=10)
        t = run_.t_ns[trace.idx] / NS
        for i, k in enumerate(trace.idx):
            if any(a + 0.3 <= t[i] <= b for a, b in occ):
                e = trace.p_Qp_M[i, 2] - run_.p_Qp_M[k, 2]
                nees.append(e * e / trace.cov_rel[i, 2, 2])
                errs.append(e)
    return float(np.mean(nees)), float(np.sqrt(np.mean(np.square(errs))))


@pytest.mark.slow
def test_a_coast_over_a_heaving_deck_reports_its_height_std_honestly():
    # with the heave oscillator the coasting height is no more confident than its errors (mean NEES at most 1, the
    # chi-square mean of 1 dof) and closer to the truth; with the deck's acceleration as white noise alone (no model) the
    # same coasts are overconfident: the test can fail
    nees, rms = _coasts_over_a_heaving_deck()
    nees_white, rms_white = _coasts_over_a_heaving_deck(deck_heave_period_s=0.0)
    assert 0.1 < nees <= 1.0, nees
    assert nees_white > 3.0, nees_white
    assert rms < 0.75 * rms_white, (rms, rms_white)


@pytest.mark.slow
def test_the_deck_motion_follows_a_heaving_rolling_deck():
    # 20 s of tags over the heaving (1.2 m), rolling (2 deg at 9 s) and pitching (1 deg at 5 s) deck: the deck's vertical
    # velocity and the pad's tilt from the oscillators
    scenario = Scenario()
    cfg = SynthConfig(duration_s=20.0, seed=31, altitude_m=2.0, deck_heave_m=1.2)
    run_ = generate(cfg, scenario)
    bfi = make_filter(scenario)
    errs_v, errs_tilt, errs_rate, rates = [], [], [], []
    k_next = 1000  # from 10 s on, every 0.5 s
    for rec in run_.records:
        feed(bfi, [rec], truth_velocity_prior(run_))
        if isinstance(rec, ImuSample) and rec.stamp_ns >= run_.t_ns[k_next] and bfi.initialised:
            k = k_next
            t = run_.t_ns[k] / NS
            deck = bfi.deck_at(rec.stamp_ns)
            _, _, R_Qp_M = bfi.state_at(rec.stamp_ns)
            errs_v.append(deck.v_z_mps - run_.v_E_M[k, 2])
            roll = math.radians(cfg.deck_roll_deg) * math.sin(2 * math.pi * t / 9.0)
            roll_rate = math.radians(cfg.deck_roll_deg) * 2 * math.pi / 9.0 * math.cos(2 * math.pi * t / 9.0)
            errs_tilt.append(math.degrees(math.asin(-float(R_Qp_M[2, 0]))) - math.degrees(roll))  # roll about the pad's y axis
            omega_M = R_Qp_M.T @ deck.omega_Qp
            errs_rate.append(math.degrees(omega_M[1] - roll_rate))
            rates.append(math.degrees(roll_rate))
            k_next = min(k + 50, len(run_.t_ns) - 1)
            if k_next == k:
                break
    assert len(errs_v) >= 15
    assert np.sqrt(np.mean(np.square(errs_v))) < 0.15  # the deck heaves at up to 0.8 m/s
    assert np.sqrt(np.mean(np.square(errs_tilt))) < 0.5
    # the roll rate (1.4 deg/s at most) from tilts measured to 1.1 deg: a quarter better than taking it for 0, no more
    assert np.sqrt(np.mean(np.square(errs_rate))) < 0.75 * np.sqrt(np.mean(np.square(rates)))
