"""``fgo`` and ``fgo-batch`` on the synthetic trajectory of conftest.py: accuracy, latency, dropouts, faults."""

from __future__ import annotations

import functools
import math

import gtsam
import numpy as np
import pytest

from shipnav.estimation.base import create_estimator
from shipnav.estimation.graph.noise import GraphNoise, deck_point_M_m
from shipnav.estimation.graph.solver import FixedLagSolver, SmootherError
from shipnav.frames import relative_position_bfi
from shipnav.overrides import apply_override
from shipnav.records import ImuSample, TagDetections

from .conftest import make_run, synthetic_scenario


def _run_online(estimator, run, every_ns: int = 100_000_000):
    rows = []
    for rec in run.records:
        estimator.process(rec)
        if isinstance(rec, ImuSample) and rec.stamp_ns % every_ns == 50_000_000:
            e = estimator.estimate(rec.stamp_ns)
            if e is not None:
                rows.append(_errors(run, rec.stamp_ns / 1e9, e))
    return np.array(rows)


def _errors(run, t, e):
    Tq, Tm = run.quad_pose(t), run.ship_pose(t)
    err = e.p_Qp_M - relative_position_bfi(Tq, Tm.p)
    P = e.cov_relative[:3, :3]
    nees = float(err @ np.linalg.solve(P, err)) if P[0, 0] > 0 else math.nan
    return t, math.degrees(e.heading_bias_rad - run.heading_bias(t)), float(np.linalg.norm(err)), nees, float(e.relative_valid)


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


@pytest.fixture(scope="module")
def nominal(request):
    sc = synthetic_scenario()
    run = make_run(sc, seed=1, duration_s=30.0)
    est = create_estimator("fgo", sc)
    return sc, run, est, _run_online(est, run)


@pytest.mark.slow
def test_fgo_tracks_relative_position_and_heading_bias(nominal) -> None:
    rows = nominal[3]
    late = rows[rows[:, 0] > 20.0]
    assert _rms(late[:, 2]) < 0.08, "relative position RMS (m) after 20 s"
    assert _rms(late[:, 1]) < 1.0, "heading-bias error RMS (deg) after 20 s (docs/estimators.md 'fgo' target: <= 1 deg)"
    assert abs(rows[0, 1]) > 10.0  # it did start 20 deg off
    assert late[:, 4].all()  # relative estimate valid throughout tracking


@pytest.mark.slow
def test_fgo_with_the_heave_oscillator(nominal) -> None:
    """Another heave period (6 s, the synthetic deck's, against the default 7.5 s) tracks as well as the nominal graph."""
    sc, run, _, rows = nominal
    heave = _run_online(create_estimator("fgo", apply_override(sc, "estimator.fgo.deck_heave_period_s", 6.0)), run)
    late, nominal_late = heave[heave[:, 0] > 20.0], rows[rows[:, 0] > 20.0]
    assert _rms(late[:, 2]) < 0.08
    assert _rms(late[:, 2]) < 1.2 * _rms(nominal_late[:, 2])
    assert late[:, 4].all()


@pytest.mark.slow
def test_fgo_relative_nees_is_consistent(nominal) -> None:
    """Mean NEES of the 3-D relative position inside a generous band (correlated samples): not overconfident."""
    _, _, _, rows = nominal
    nees = rows[rows[:, 0] > 5.0, 3]
    assert np.isfinite(nees).all()
    assert 0.2 < float(np.mean(nees)) < 3.0 * 1.5


def test_fgo_updates_and_gate_events(nominal) -> None:
    _, _, est, _ = nominal
    events = est.drain_events()
    gate = [e for e in events if e.kind == "tag_gate"]
    assert len(gate) > 500 and all("accepted" in e.detail for e in gate)
    assert len(est.update_times_s) == pytest.approx(600, abs=40)  # one smoother update per keyframe (20 Hz over 30 s)


@pytest.mark.slow
def test_fgo_delayed_tags_inserted_at_exposure(scenario) -> None:
    """400 ms latency: inserting at exposure time beats pretending the detection is current."""
    run = make_run(scenario, seed=2, duration_s=20.0, tag_latency_s=0.4)
    rows = _run_online(create_estimator("fgo", scenario), run)
    rms_exposure = _rms(rows[rows[:, 0] > 10.0, 2])
    restamped = [TagDetections(r.arrival_ns, r.arrival_ns, r.detections) if isinstance(r, TagDetections) else r for r in run.records]
    run.records = restamped
    rows_arrival = _run_online(create_estimator("fgo", scenario), run)
    rms_arrival = _rms(rows_arrival[rows_arrival[:, 0] > 10.0, 2])
    assert rms_exposure < 0.15
    assert rms_exposure < 0.6 * rms_arrival


@pytest.mark.slow
def test_fgo_survives_false_tags_and_dropout(scenario) -> None:
    run = make_run(scenario, seed=3, duration_s=25.0, false_tag_prob=0.05, tag_dropouts_s=((14.0, 19.0),))
    est = create_estimator("fgo", scenario)
    rows = _run_online(est, run)
    events = est.drain_events()
    rejected = [e for e in events if e.kind == "tag_gate" and "rejected" in e.detail]
    assert len(rejected) >= 10  # ~5% of 500 frames are false
    dropout = rows[(rows[:, 0] > 14.0) & (rows[:, 0] < 19.0)]
    assert dropout[:, 2].max() < 1.5  # survived the dropout (the 25 cm figure: test_fgo_dropout_drift)
    assert _rms(rows[rows[:, 0] > 20.0, 2]) < 0.1  # back on track after it


@pytest.mark.slow
@pytest.mark.parametrize("seed", [3, 11])
def test_fgo_dropout_drift(scenario, seed: int) -> None:
    """The dropout target (docs/estimators.md "fgo"): 25 cm through 5 s, on the two hardest of seeds 3, 7 and 11 (0.20, 0.05, 0.18 m)."""
    assert _dropout_drift(scenario, seed) <= 0.25


@functools.cache
def _dropout_drift(scenario, seed: int) -> float:
    """Worst horizontal relative-position error through a 5 s tag dropout (14-19 s); cached, the runs are deterministic
    (seed 3 of the default graph is both a figure and the baseline of the old-model comparison)."""
    run = make_run(scenario, seed=seed, duration_s=20.0, tag_dropouts_s=((14.0, 19.0),))
    est = create_estimator("fgo", scenario)
    worst = 0.0
    for rec in run.records:
        est.process(rec)
        if isinstance(rec, ImuSample) and 14.0e9 < rec.stamp_ns <= 19.0e9 and rec.stamp_ns % 100_000_000 == 0:
            t = rec.stamp_ns / 1e9
            e = est.estimate(rec.stamp_ns)
            Tq, Tm = run.quad_pose(t), run.ship_pose(t)
            err = e.p_Qp_M - relative_position_bfi(Tq, Tm.p)
            worst = max(worst, float(np.hypot(err[0], err[1])))
    return worst


@pytest.mark.slow
def test_the_deck_model_is_what_holds_the_pad_through_a_dropout(scenario) -> None:
    """The graph before the deck model (motion prior on the pad itself, a mean-0 prior on the roll and pitch rates,
    softer PSDs, one attitude report per keyframe) drifted 0.67 m through the same dropout (seed 3), against 0.20 m."""
    old = scenario
    for key, value in (
        ("estimator.fgo.ship_prior_point_M_m", [0.0, 0.0, 0.0]),
        ("estimator.fgo.deck_tilt_periods_s", [0.0, 0.0]),
        ("estimator.fgo.ship_angular_accel_psd", [0.02, 0.02, 1e-4]),
        ("estimator.fgo.ship_linear_accel_psd", [0.002, 0.002, 0.1]),
        ("estimator.fgo.attitude_reports", "keyframe"),
    ):
        old = apply_override(old, key, value)
    assert _dropout_drift(old, 3) > 2.0 * _dropout_drift(scenario, 3)


@pytest.mark.slow
def test_fgo_survives_gps_outage(scenario) -> None:
    run = make_run(scenario, seed=4, duration_s=40.0, gps_outage_s=(5.0, 35.0))
    rows = _run_online(create_estimator("fgo", scenario), run)
    assert _rms(rows[rows[:, 0] > 10.0, 2]) < 0.1


@pytest.mark.slow
def test_fgo_resets_on_smoother_failure(scenario, monkeypatch) -> None:
    run = make_run(scenario, seed=5, duration_s=12.0)
    est = create_estimator("fgo", scenario)
    solver_cls = type(est.builder.solver)
    original = solver_cls.update
    calls = {"n": 0}

    def failing(self, *args):
        calls["n"] += 1
        if calls["n"] == 40:
            raise SmootherError("indeterminant linear system (injected)")
        return original(self, *args)

    monkeypatch.setattr(solver_cls, "update", failing)
    rows = _run_online(est, run)
    resets = [e for e in est.drain_events() if e.kind == "reset" and e.source == "fgo"]  # the smoother's, not the wind observer's
    assert len(resets) == 1 and "injected" in resets[0].detail
    assert rows[-1, 0] > 11.0  # the run went on
    assert _rms(rows[rows[:, 0] > 9.0, 2]) < 0.15


def test_smoother_error_quotes_the_first_line_of_gtsam_s_message() -> None:
    """gtsam's exception messages start with a newline: the reset event must not read 'smoother failure ()'."""

    class Failing:
        def update(self, *args):
            raise RuntimeError("\nIndeterminate linear system detected while working near variable\n8646911284551352320 (Symbol: x0).")

    solver = FixedLagSolver(3.0, 1.0, 0.05, 10, 1.0)
    solver.smoother = Failing()
    with pytest.raises(SmootherError, match=r"^Indeterminate linear system detected while working near variable$"):
        solver.update(gtsam.NonlinearFactorGraph(), gtsam.Values(), {})


@pytest.mark.slow
def test_fgo_without_tags_runs_gps_imu_only(scenario) -> None:
    run = make_run(scenario, seed=6, duration_s=10.0, with_tags=False)
    est = create_estimator("fgo", scenario)
    for rec in run.records:
        est.process(rec)
    e = est.estimate(run.records[-1].stamp_ns)
    assert e is not None and not e.relative_valid
    assert np.linalg.norm(e.p_E_Q - run.quad_pose(10.0).p) < 15.0  # GPS-level (biased) position


@pytest.mark.slow
def test_fgo_batch_beats_online(scenario, nominal) -> None:
    sc, run, _, rows = nominal
    batch = create_estimator("fgo-batch", sc)
    for rec in run.records:
        batch.process(rec)
    batch.solve()
    brows = np.array([_errors(run, t, batch.estimate(round(t * 1e9))) for t in np.arange(20.05, 29.9, 0.1)])
    online = rows[rows[:, 0] > 20.0]
    assert _rms(brows[:, 2]) < 0.7 * _rms(online[:, 2])
    assert _rms(brows[:, 1]) < 1.0


@pytest.mark.slow
@pytest.mark.parametrize(("reports", "ratio"), [("all", 1.0 / math.sqrt(5.0)), ("keyframe", 1.0)])
def test_fgo_attitude_reports(scenario, monkeypatch, reports: str, ratio: float) -> None:
    """One attitude factor per keyframe: from the 5 reports of its 100 Hz interval at std / sqrt(5) (``"all"``), or
    from the report at the keyframe (``"keyframe"``); the graph tracks either way."""
    from shipnav.estimation.graph import attitude

    sc = apply_override(scenario, "estimator.fgo.attitude_reports", reports)
    sigmas = []
    wrapped = attitude.heading_attitude_factor

    def recording(pose_key, heading_key, R_rep, noise):
        sigmas.append(noise.sigmas())
        return wrapped(pose_key, heading_key, R_rep, noise)

    monkeypatch.setattr(attitude, "heading_attitude_factor", recording)
    rows = _run_online(create_estimator("fgo", sc), make_run(sc, seed=1, duration_s=30.0))
    measured = np.array(sigmas[1:]) / GraphNoise.from_scenario(sc).attitude_sigmas
    np.testing.assert_allclose(measured, ratio)  # every keyframe after the first (one report at start)
    late = rows[rows[:, 0] > 20.0]
    assert _rms(late[:, 2]) < 0.08 and late[:, 4].all()


def test_the_deck_point_is_derived_from_the_pad_offset(scenario) -> None:
    """Unset, P is the point of the roll axis below the pad: (-x, 0, -z) for the believed pad offset (x, y, z)."""
    assert deck_point_M_m(scenario) == pytest.approx([0.0, 0.0, -5.0])
    off_centre = apply_override(scenario, "estimator.fgo.pad_offset_M_m", [2.0, -20.0, 7.0])
    assert deck_point_M_m(off_centre) == pytest.approx([-2.0, 0.0, -7.0])
    at_pad = apply_override(off_centre, "estimator.fgo.ship_prior_point_M_m", [0.0, 0.0, 0.0])
    assert deck_point_M_m(at_pad) == pytest.approx([0.0, 0.0, 0.0])


def test_the_imu_bias_walks_are_parameters(scenario) -> None:
    """The bias random walks of the graph come from [estimator.fgo] (accel, then gyro), per sqrt(s)."""
    np.testing.assert_allclose(GraphNoise.from_scenario(scenario).bias_walk_sigmas, [1e-4] * 3 + [1e-5] * 3)
    sc = apply_override(scenario, "estimator.fgo.accel_bias_walk_std_mps2", 2e-3)
    sc = apply_override(sc, "estimator.fgo.gyro_bias_walk_std_radps", 3e-4)
    np.testing.assert_allclose(GraphNoise.from_scenario(sc).bias_walk_sigmas, [2e-3] * 3 + [3e-4] * 3)


def test_smoother_estimate_reads_what_calculate_estimate_returns() -> None:
    """The per-variable view of the solver's estimate equals the whole-window copy, bit for bit."""
    from gtsam.symbol_shorthand import B, V, X, Y

    solver = FixedLagSolver(1.0, 1.0, 0.05, 10, 1.0)
    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    pose = gtsam.Pose3(gtsam.Rot3.Ypr(0.3, 0.1, -0.2), np.array([1.0, 2.0, 3.0]))
    for k in range(3):
        graph.add(gtsam.PriorFactorPose3(X(k), pose, gtsam.noiseModel.Isotropic.Sigma(6, 0.1)))
        graph.add(gtsam.PriorFactorVector(V(k), np.array([0.1, 0.2, 0.3 * k]), gtsam.noiseModel.Isotropic.Sigma(3, 0.1)))
        graph.add(gtsam.PriorFactorConstantBias(B(k), gtsam.imuBias.ConstantBias(), gtsam.noiseModel.Isotropic.Sigma(6, 0.1)))
        graph.add(gtsam.PriorFactorDouble(Y(k), 0.01 * k, gtsam.noiseModel.Isotropic.Sigma(1, 0.1)))
        values.insert(X(k), pose.retract(np.full(6, 0.01 * (k + 1))))
        values.insert(V(k), np.zeros(3))
        values.insert(B(k), gtsam.imuBias.ConstantBias(np.full(3, 0.01), np.zeros(3)))
        values.insert(Y(k), 0.0)
    view = solver.update(graph, values, {key: 0.0 for key in values.keys()})  # noqa: SIM118 (gtsam.Values)
    full = solver.smoother.calculateEstimate()
    for k in range(3):
        assert np.array_equal(view.atPose3(X(k)).matrix(), full.atPose3(X(k)).matrix())
        assert np.array_equal(view.atVector(V(k)), full.atVector(V(k)))
        assert np.array_equal(view.atConstantBias(B(k)).vector(), full.atConstantBias(B(k)).vector())
        assert view.atDouble(Y(k)) == full.atDouble(Y(k))
    assert view.exists(X(2)) and not view.exists(X(3))
