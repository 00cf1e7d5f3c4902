"""Reference tracks from logs (shipnav.io.reference): EKF2 from a PX4 ULog, an Odometry topic from an MCAP log."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from shipnav.errors import LogError
from shipnav.frames import GRAVITY_MPS2, Transform
from shipnav.io.mcap_log import LogWriter
from shipnav.io.reference import reference_track
from shipnav.records import QuadTruth

EVENTS = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "px4" / "sample_px4_events.ulg"


@pytest.mark.skipif(not EVENTS.is_file(), reason=f"the shared PX4 ULog is absent ({EVENTS})")
def test_ekf2_reference_from_a_ulog():
    track = reference_track(EVENTS, "ekf2")
    assert len(track) == 215 and all(isinstance(r, QuadTruth) for r in track)  # 313 logged, 98 before EKF2's global origin
    up = np.array([r.T_E_Q.p[2] for r in track])
    assert 2.0 < up.max() < 2.6
    assert len(reference_track(EVENTS, "/vehicle_global_position")) == 109
    with pytest.raises(LogError, match="no reference topic /odom; topics found: actuator_armed, "):
        reference_track(EVENTS, "/odom")


def test_odometry_reference_from_an_mcap(tmp_path):
    log = tmp_path / "run.mcap"
    with LogWriter(log) as w:
        for k in range(5):
            T = Transform.from_euler_zyx(0.0, 0.0, 0.1 * k, np.array([k, 2.0 * k, 1.0]))
            w.write(QuadTruth(k * 100_000_000, T, np.ones(3), np.zeros(3)))
    track = reference_track(log, "/truth/quad")
    assert [r.stamp_ns for r in track] == [k * 100_000_000 for k in range(5)]
    assert np.allclose(track[3].T_E_Q.p, [3.0, 6.0, 1.0]) and np.allclose(track[3].v_E_Q, 1.0)


@pytest.mark.skipif(not EVENTS.is_file(), reason=f"the shared PX4 ULog is absent ({EVENTS})")
def test_check_reference_names_the_topic_and_the_types_expected():
    from shipnav.io.reference import check_reference

    assert check_reference(EVENTS, "ekf2") == "vehicle_local_position"
    with pytest.raises(LogError, match=r"reference topic sensor_combined has type sensor_combined; expected vehicle_local_position or "):
        check_reference(EVENTS, "sensor_combined")
    with pytest.raises(LogError, match=r"no reference topic /odom \(expected a topic of type vehicle_local_position or "):
        check_reference(EVENTS, "/odom")


def test_check_reference_of_a_ros_log_wants_odometry(tmp_path):
    from shipnav.io.reference import check_reference
    from shipnav.records import ImuSample

    log = tmp_path / "run.mcap"
    with LogWriter(log) as w:
        w.write(QuadTruth(0, Transform.from_euler_zyx(0.0, 0.0, 0.0, np.zeros(3)), np.zeros(3), np.zeros(3)))
        w.write(ImuSample(0, np.zeros(3), np.array([0.0, 0.0, GRAVITY_MPS2]), np.eye(3)))
    assert check_reference(log, "/truth/quad") == "/truth/quad"
    with pytest.raises(
        LogError,
        match=r"reference topic /imu/data has type sensor_msgs/msg/Imu; expected nav_msgs/msg/Odometry or sensor_msgs/msg/NavSatFix$",
    ):
        check_reference(log, "/imu/data")
