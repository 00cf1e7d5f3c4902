"""The estimated wind in a log: exact round trip in /estimate/nav, the standard /estimate/wind view, compare's score."""

from __future__ import annotations

import types
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from shipnav.evaluation.compare import run_metrics
from shipnav.evaluation.series import load_series
from shipnav.frames import Transform
from shipnav.io.mcap_log import LogReader, LogWriter
from shipnav.io.ros_convert import _wind_fields
from shipnav.metrics_core import wind_rms
from shipnav.records import UNKNOWN_WIND_VAR, NavEstimate, QuadTruth, ShipTruth, WindTruth, records_equal

NS = 1_000_000_000


def _estimate(t_s: float, wind: np.ndarray | None) -> NavEstimate:
    extra = {} if wind is None else {"wind_E_mps": wind, "cov_wind": np.diag([0.04, 0.09, 0.25]) + 0.01 * np.eye(3)[::-1]}
    return NavEstimate(
        stamp_ns=round(t_s * NS),
        p_E_Q=np.array([1.0, 2.0, 10.0]),
        v_E_Q=np.zeros(3),
        yaw_rad=0.2,
        p_E_S=np.zeros(3),
        v_E_S=np.zeros(3),
        p_Qp_M=np.zeros(3),
        v_Qp_M=np.zeros(3),
        relative_valid=False,
        **extra,
    )


def _true_wind(t_s: float) -> np.ndarray:
    return np.array([3.0 + np.sin(0.2 * t_s), -4.0 + 0.5 * np.cos(0.1 * t_s), 0.1])


def _log(path: Path, offset: np.ndarray, early_offset: np.ndarray, n_s: int = 40) -> Path:
    """Truth at 10 Hz, estimates at 10 Hz whose wind is the truth plus ``offset`` (plus ``early_offset`` in the
    first 20 s, which the score leaves out); the first second has no wind estimate."""
    with LogWriter(path) as log:
        for k in range(n_s * 10):
            t = k / 10.0
            stamp = round(t * NS)
            log.write(QuadTruth(stamp, Transform(np.eye(3), np.array([1.0, 2.0, 10.0])), np.zeros(3), np.zeros(3)))
            log.write(ShipTruth(stamp, Transform(np.eye(3), np.zeros(3)), np.zeros(3)))
            log.write(WindTruth(stamp, _true_wind(t)))
            wind = None if t < 1.0 else _true_wind(t) + offset + (early_offset if t < 20.0 else 0.0)
            log.write(_estimate(t, wind))
    return path


def test_the_wind_round_trips_and_has_a_standard_view(tmp_path: Path) -> None:
    path = _log(tmp_path / "w.mcap", np.array([0.3, -0.4, 0.0]), np.zeros(3), n_s=3)
    written = [_estimate(k / 10.0, None if k < 10 else _true_wind(k / 10.0) + np.array([0.3, -0.4, 0.0])) for k in range(30)]
    with LogReader(path) as r:
        back = [rec for rec in r.records() if isinstance(rec, NavEstimate)]
    assert len(back) == len(written) and all(records_equal(a, b, atol=0.0) for a, b in zip(written, back, strict=True))
    assert back[0].cov_wind[0, 0] == UNKNOWN_WIND_VAR
    # /estimate/wind: a standard message, only while the wind is estimated, read by a stock ROS reader
    with AnyReader([path]) as reader:
        conns = [c for c in reader.connections if c.topic == "/estimate/wind"]
        assert [c.msgtype for c in conns] == ["geometry_msgs/msg/TwistWithCovarianceStamped"]
        msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=conns)]
    assert len(msgs) == 20
    m, e = msgs[0], written[10]
    assert m.header.frame_id == "enu"
    assert [m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.linear.z] == pytest.approx(e.wind_E_mps.tolist(), abs=0)
    cov = np.asarray(m.twist.covariance).reshape(6, 6)
    assert np.array_equal(cov[:3, :3], e.cov_wind) and not np.any(cov[3:, :]) and not np.any(cov[:, 3:])


def test_a_message_without_wind_reads_as_not_estimated() -> None:
    """A NavEstimate message of a log written before the wind fields: the record's defaults."""
    assert _wind_fields(types.SimpleNamespace()) == {}


def test_compare_scores_the_wind_after_20_s(tmp_path: Path) -> None:
    """Wind off by (0.3, -0.4) m/s after 20 s and by 5 m/s more before: compare's RMS is 0.3 and 0.4, the runner's
    function on the same samples gives the same; without /truth/wind the score is unavailable, not zero."""
    path = _log(tmp_path / "w.mcap", np.array([0.3, -0.4, 0.0]), np.array([5.0, 5.0, 0.0]))
    series = load_series(path)
    metrics, arrays = run_metrics(series, series.nav)
    assert metrics["wind_rms_mps"]["east"] == pytest.approx(0.3, abs=1e-9)
    assert metrics["wind_rms_mps"]["north"] == pytest.approx(0.4, abs=1e-9)
    assert metrics["overall"]["wind_east_mps"] == pytest.approx(0.3, abs=1e-9)
    assert metrics["nees"]["wind"]["dof"] == 2 and metrics["nees"]["wind"]["mean"] > 0.0
    t = arrays["t_s"]
    direct = wind_rms(t, arrays["wind_est_E_mps"], np.array([e.cov_wind for e in series.nav]), arrays["wind_true_E_mps"])
    assert direct == metrics["wind_rms_mps"]
    # the score starts 20 s after the first estimate, at 0 s here: the first 20 s (5 m/s off) are left out
    assert np.all(np.isnan(arrays["wind_east_mps"][t < 20.0])) and np.all(np.isfinite(arrays["wind_east_mps"][t >= 20.0]))
    # a log without the wind truth
    bare = tmp_path / "bare.mcap"
    with LogReader(path) as r, LogWriter(bare) as w:
        for rec in r.records():
            if not isinstance(rec, WindTruth):
                w.write(rec)
    series = load_series(bare)
    metrics, _ = run_metrics(series, series.nav)
    assert metrics["wind_rms_mps"]["east"] is None and metrics["unavailable"]["wind"].startswith("no /truth/wind")
