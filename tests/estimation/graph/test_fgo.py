"""``fgo`` and ``fgo-batch`` on the synthetic trajectory of conftest.py: accuracy, latency, dropouts, faults."""

from __future__ import annotations

import math

import gtsam
import numpy as np
import pytest

from shipnav.estimation.base import create_estimator
from shipnav.estimation.graph.model import FixedLagSolver, SmootherError
from shipnav.frames import relative_position_bfi
from shipnav.records import ImuSample, TagDetections

from .conftest import make_run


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
    from shipnav.config import Scenario

    sc = Scenario()
    run = make_run(sc, seed=1, duration_s=30.0)
    est = create_estimator("fgo", sc)
    return sc, run, est, _run_online(est, run)


def test_fgo_tracks_relative_position_and_heading_bias(nominal) -> None:
    rows = nominal[3]
    late = rows[rows[:, 0] > 20.0]
    assert _rms(late[:, 2]) < 0.08, "relative position RMS (m) after 20 s"
    assert _rms(late[:, 1]) < 1.0, "heading-bias error RMS (deg) after 20 s (issue 5 figure: <= 1 deg)"
    assert abs(rows[0, 1]) > 10.0  # it did start 20 deg off
    assert late[:, 4].all()  # relative estimate valid throughout tracking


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


@pytest.mark.xfail(
    strict=True,
    reason=(
        "figure not reached: 0.67 m worst horizontal drift through the 5 s dropout (seed 3; 0.62-0.74 m on seeds"
        " 3/7/11; ekf 0.25/0.82/1.85 m). Not the GPS: with its noise raised to 5 m in the estimator the drift is 0.79 m."
        " It is dead reckoning: the relative velocity is 0.1-0.15 m/s off when the tags go (the pad sways with the"
        " deck's roll 5 m above the axis, which the constant-twist pad model follows late), and the extrapolation"
        " cannot know the sway either. With the motion prior on a deck point 5 m below the pad: 0.27-0.52 m"
        " (test_deck_point_below_the_pad_drifts_less_through_a_dropout)"
    ),
)
def test_fgo_dropout_drift(pad_dropout_drift) -> None:
    assert pad_dropout_drift <= 0.25


def _dropout_drift(scenario, seed: int) -> float:
    """Worst horizontal relative-position error through a 5 s tag dropout (14-19 s)."""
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


@pytest.fixture(scope="module")
def pad_dropout_drift() -> float:
    """The default graph's dropout drift on seed 3 (the figure, and the baseline of the deck-point test)."""
    from shipnav.config import Scenario

    return _dropout_drift(Scenario(), 3)


def test_deck_point_below_the_pad_drifts_less_through_a_dropout(scenario, pad_dropout_drift) -> None:
    """The motion prior on a deck point 5 m below the pad turns the pad's sway into a rotation: less dropout drift
    (measured 0.52 against 0.67 m on seed 3) and the same tracking."""
    from shipnav.evaluation.sweep import apply_override

    below = apply_override(scenario, "estimator.fgo.ship_prior_point_M_m", [0.0, 0.0, -5.0])
    below = apply_override(below, "estimator.fgo.ship_angular_accel_psd", [0.0005, 0.0005, 0.0001])
    under = _dropout_drift(below, 3)
    assert under < 0.6 and under < pad_dropout_drift - 0.1
    rows = _run_online(create_estimator("fgo", below), make_run(below, seed=1, duration_s=30.0))
    late = rows[rows[:, 0] > 20.0]
    assert _rms(late[:, 2]) < 0.08 and _rms(late[:, 1]) < 1.0


def test_fgo_survives_gps_outage(scenario) -> None:
    run = make_run(scenario, seed=4, duration_s=40.0, gps_outage_s=(5.0, 35.0))
    rows = _run_online(create_estimator("fgo", scenario), run)
    assert _rms(rows[rows[:, 0] > 10.0, 2]) < 0.1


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
    resets = [e for e in est.drain_events() if e.kind == "reset"]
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


def test_fgo_without_tags_runs_gps_imu_only(scenario) -> None:
    run = make_run(scenario, seed=6, duration_s=10.0, with_tags=False)
    est = create_estimator("fgo", scenario)
    for rec in run.records:
        est.process(rec)
    e = est.estimate(run.records[-1].stamp_ns)
    assert e is not None and not e.relative_valid
    assert np.linalg.norm(e.p_E_Q - run.quad_pose(10.0).p) < 15.0  # GPS-level (biased) position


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


def test_fgo_can_average_every_attitude_report(scenario, monkeypatch) -> None:
    """``attitude_reports = "all"``: one attitude factor per keyframe from the 5 reports of its 100 Hz interval
    (std / sqrt(5)), and the graph still tracks."""
    from shipnav.estimation.graph import model
    from shipnav.evaluation.sweep import apply_override

    every = apply_override(scenario, "estimator.fgo.attitude_reports", "all")
    sigmas = []
    wrapped = model.heading_attitude_factor

    def recording(pose_key, heading_key, R_rep, noise):
        sigmas.append(noise.sigmas())
        return wrapped(pose_key, heading_key, R_rep, noise)

    monkeypatch.setattr(model, "heading_attitude_factor", recording)
    rows = _run_online(create_estimator("fgo", every), make_run(every, seed=1, duration_s=30.0))
    ratio = np.array(sigmas[1:]) / model.GraphNoise.from_scenario(every).attitude_sigmas
    np.testing.assert_allclose(ratio, 1.0 / math.sqrt(5.0))  # every keyframe after the first (one report at start)
    late = rows[rows[:, 0] > 20.0]
    assert _rms(late[:, 2]) < 0.08 and late[:, 4].all()
