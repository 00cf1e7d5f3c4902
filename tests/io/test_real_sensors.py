"""Real sensors from bags (written here with rosbags): other rates, an IMU in its own frame, no orientation,
NO_FIX, duplicated / out-of-order stamps, gaps, a Unix-time clock: each used or counted, never a traceback."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from shipnav.cli import main
from shipnav.config import Scenario
from shipnav.io.logs import open_log
from shipnav.io.mcap_log import read_records
from shipnav.records import EstimatorEvent, GpsFix, ImuSample, NavEstimate

DATUM = Scenario().datum  # E's origin when a log records no scenario
S = 1_000_000_000
T0 = 1_700_000_000 * S  # the robot's clock runs at Unix time
IMU, FIX, TF, QS = "sensor_msgs/msg/Imu", "sensor_msgs/msg/NavSatFix", "tf2_msgs/msg/TFMessage", "geometry_msgs/msg/QuaternionStamped"


def _at_rest(bags, fmt: str, seconds: float, imu_hz: float, gps_hz: float, **imu_kw) -> list:
    store = bags.store(fmt)
    msgs = []
    n = int(seconds * imu_hz)
    every = max(1, round(imu_hz / gps_hz))
    for k in range(n):
        t = T0 + round(k * S / imu_hz)
        msgs.append(("/imu/data", IMU, t, bags.imu_msg(store, fmt, t, **imu_kw)))
        if k % every == 0:
            msgs.append(
                ("/gps/fix", FIX, t + 1000, bags.navsat_msg(store, fmt, t + 1000, lat=DATUM.lat_deg, lon=DATUM.lon_deg, alt=DATUM.alt_m))
            )
    return msgs


@pytest.mark.parametrize(("fmt", "imu_hz", "gps_hz"), [("ros1", 30.0, 2.5), ("rosbag2-sqlite3", 250.0, 10.0), ("rosbag2-mcap", 50.0, 5.0)])
def test_estimate_runs_at_other_rates_on_a_unix_clock(bags, tmp_path: Path, fmt, imu_hz, gps_hz, capsys) -> None:
    bag = bags.write_bag(bags.path(tmp_path, fmt), fmt, _at_rest(bags, fmt, 12.0, imu_hz, gps_hz, frame="base_link"))
    out = tmp_path / "est.mcap"
    assert main(["estimate", str(bag), "-e", "ekf", "-o", str(out), "--no-progress"]) == 0
    capsys.readouterr()
    ests = [r for r in read_records(out) if isinstance(r, NavEstimate)]
    assert len(ests) > 100 and ests[0].stamp_ns > T0  # 20 Hz, stamped on the bag's Unix clock
    assert all(np.all(np.isfinite(e.p_E_Q)) for e in ests)
    assert np.linalg.norm(ests[-1].p_E_Q) < 5.0 and np.linalg.norm(ests[-1].v_E_Q) < 1.0  # at rest, near the first fix


def test_imu_in_its_own_frame_is_rotated_by_tf_static(bags, tmp_path: Path) -> None:
    fmt = "ros1"
    store = bags.store(fmt)
    half = math.sqrt(0.5)
    # imu_link is base_link turned +90 deg about z: x_imu = y_base.
    msgs = [("/tf_static", TF, T0, bags.tf_static_msg(store, fmt, T0, "base_link", "imu_link", (0.0, 0.0, half, half)))]
    for k in range(10):
        t = T0 + (k + 1) * S // 100
        msgs.append(("/imu/data", IMU, t, bags.imu_msg(store, fmt, t, gyro=(0.1, 0.0, 0.0), accel=(1.0, 0.0, 9.8), frame="imu_link")))
    bag = bags.write_bag(bags.path(tmp_path, fmt), fmt, msgs)
    with open_log(bag) as log:
        imus = [r for r in log.records() if isinstance(r, ImuSample)]
        assert log.dropped == {}
    assert len(imus) == 10
    np.testing.assert_allclose(imus[0].gyro_Q_radps, [0.0, 0.1, 0.0], atol=1e-12)
    np.testing.assert_allclose(imus[0].specific_force_Q_mps2, [0.0, 1.0, 9.8], atol=1e-12)
    # The IMU reports its own frame's orientation (identity): base_link is turned -90 deg about z from it.
    np.testing.assert_allclose(imus[0].R_E_Q_reported @ np.array([0.0, 1.0, 0.0]), [1.0, 0.0, 0.0], atol=1e-12)


def _mounted_bag(bags, tmp_path: Path, fmt: str, name: str, rotated: bool) -> Path:
    """A bag at rest (IMU and GPS); with ``rotated`` the IMU is mounted turned +90 deg in yaw and the bag has no /tf_static."""
    store = bags.store(fmt)
    half = math.sqrt(0.5)
    gyro_B, accel_B = np.array([0.0, 0.1, 0.02]), np.array([0.0, 1.0, 9.8])
    R_B_I = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # Rz(+90 deg)
    gyro, accel, q = (R_B_I.T @ gyro_B, R_B_I.T @ accel_B, (0.0, 0.0, half, half)) if rotated else (gyro_B, accel_B, (0.0, 0.0, 0.0, 1.0))
    frame = "imu_link" if rotated else "base_link"
    msgs = []
    for k in range(200):
        t = T0 + (k + 1) * S // 50
        msgs.append(("/imu/data", IMU, t, bags.imu_msg(store, fmt, t, q_xyzw=q, gyro=tuple(gyro), accel=tuple(accel), frame=frame)))
        if k % 10 == 0:
            fix = bags.navsat_msg(store, fmt, t + 1000, lat=DATUM.lat_deg, lon=DATUM.lon_deg, alt=DATUM.alt_m)
            msgs.append(("/gps/fix", FIX, t + 1000, fix))
    return bags.write_bag(bags.path(tmp_path / name, fmt), fmt, msgs)


@pytest.mark.parametrize("fmt", ["ros1", "rosbag2-mcap"])
def test_imu_mounting_from_a_setting_gives_the_records_of_an_unrotated_bag(bags, tmp_path: Path, fmt) -> None:
    from shipnav.io.real_sensors import imu_rotation_from_rpy_deg

    (tmp_path / "plain").mkdir()
    (tmp_path / "turned").mkdir()
    with open_log(_mounted_bag(bags, tmp_path, fmt, "plain", rotated=False)) as log:
        plain = [r for r in log.records() if isinstance(r, ImuSample)]
    with open_log(_mounted_bag(bags, tmp_path, fmt, "turned", rotated=True)) as log:
        unset = [r for r in log.records() if isinstance(r, ImuSample)]
        turned = [r for r in log.records(imu_rotation=imu_rotation_from_rpy_deg("0,0,90")) if isinstance(r, ImuSample)]
        assert log.dropped == {}  # the setting is the mounting: nothing taken as base_link
    assert len(plain) == len(turned) == 200
    assert not np.allclose(unset[0].gyro_Q_radps, plain[0].gyro_Q_radps)  # without the setting the records differ
    for a, b in zip(plain, turned, strict=True):
        assert a.stamp_ns == b.stamp_ns
        np.testing.assert_allclose(b.gyro_Q_radps, a.gyro_Q_radps, atol=1e-12)
        np.testing.assert_allclose(b.specific_force_Q_mps2, a.specific_force_Q_mps2, atol=1e-12)
        np.testing.assert_allclose(b.R_E_Q_reported, a.R_E_Q_reported, atol=1e-12)


def test_estimate_imu_rpy_deg_gives_the_estimates_of_an_unrotated_bag(bags, tmp_path: Path, capsys) -> None:
    fmt = "ros1"
    (tmp_path / "plain").mkdir()
    (tmp_path / "turned").mkdir()
    plain, turned = _mounted_bag(bags, tmp_path, fmt, "plain", False), _mounted_bag(bags, tmp_path, fmt, "turned", True)
    assert main(["estimate", str(plain), "-e", "ekf", "-o", str(tmp_path / "a.mcap"), "--no-progress"]) == 0
    argv = ["estimate", str(turned), "-e", "ekf", "-o", str(tmp_path / "b.mcap"), "--no-progress", "--imu-rpy-deg", "0,0,90"]
    assert main(argv) == 0
    a = [r for r in read_records(tmp_path / "a.mcap") if isinstance(r, NavEstimate)]
    b = [r for r in read_records(tmp_path / "b.mcap") if isinstance(r, NavEstimate)]
    assert len(a) == len(b) > 50
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(y.p_E_Q, x.p_E_Q, atol=1e-9)
        np.testing.assert_allclose(y.v_E_Q, x.v_E_Q, atol=1e-9)
        assert y.yaw_rad == pytest.approx(x.yaw_rad, abs=1e-9)
    assert main(["estimate", str(turned), "-e", "ekf", "-o", str(tmp_path / "c.mcap"), "--imu-rpy-deg", "0,90"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert not (tmp_path / "c.mcap").exists()
    assert err[-1] == "shipnav estimate: error: --imu-rpy-deg: '0,90' is not three finite numbers R,P,Y in degrees (e.g. 0,0,90)"


def test_estimate_with_only_no_fix_gps_is_an_error_naming_the_dropped_fixes(bags, tmp_path: Path, capsys) -> None:
    fmt = "rosbag2-mcap"
    store = bags.store(fmt)
    msgs = []
    for k in range(100):
        t = T0 + (k + 1) * S // 50
        msgs.append(("/imu/data", IMU, t, bags.imu_msg(store, fmt, t, frame="base_link")))
        if k % 10 == 0:
            msgs.append(("/gps/fix", FIX, t + 1000, bags.navsat_msg(store, fmt, t + 1000, lat=DATUM.lat_deg, lon=DATUM.lon_deg, status=-1)))
    bag = bags.write_bag(bags.path(tmp_path, fmt), fmt, msgs)
    assert main(["estimate", str(bag), "-e", "ekf", "-o", str(tmp_path / "out.mcap"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == (
        f"shipnav estimate: error: {bag}: no GPS fix in the log (10 fixes without a fix on /gps/fix): the ekf needs GPS fixes to "
        "initialise its inertial estimate; nothing estimated from 100 measurements (map a GPS topic with --topic gps=TOPIC)"
    )
    assert not (tmp_path / "out.mcap").exists()


def test_imu_frame_without_a_transform_is_counted(bags, tmp_path: Path) -> None:
    fmt = "rosbag2-mcap"
    store = bags.store(fmt)
    msgs = [("/imu/data", IMU, T0 + k * S // 100, bags.imu_msg(store, fmt, T0 + k * S // 100, frame="imu_link")) for k in range(5)]
    with open_log(bags.write_bag(bags.path(tmp_path, fmt), fmt, msgs)) as log:
        assert len(list(log.records())) == 5
        assert log.dropped == {
            "IMU samples in frame 'imu_link' without a base_link transform in /tf_static (taken as base_link) on /imu/data": 5
        }


def test_imu_without_orientation_takes_the_attitude_topic_or_is_counted(bags, tmp_path: Path) -> None:
    fmt = "rosbag2-sqlite3"
    store = bags.store(fmt)
    T = store.types
    q = (0.0, 0.0, math.sin(0.25), math.cos(0.25))  # yaw 0.5 rad
    msgs = []
    for k in range(20):
        t = T0 + (k + 1) * S // 100
        msgs.append(("/imu/data", IMU, t, bags.imu_msg(store, fmt, t, no_orientation=True, frame="base_link")))
        if k >= 5:  # the attitude starts later than the IMU
            hdr = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=t // S, nanosec=t % S), frame_id="map")
            msgs.append(("/attitude", QS, t + 1, T[QS](header=hdr, quaternion=T["geometry_msgs/msg/Quaternion"](*q))))
    bag = bags.write_bag(bags.path(tmp_path, fmt), fmt, msgs)
    with open_log(bag) as log:
        imus = [r for r in log.records() if isinstance(r, ImuSample)]
        assert log.dropped == {"IMU samples without orientation (REP 145) and no attitude yet on /imu/data": 6}
    assert len(imus) == 14
    yaw = math.atan2(imus[0].R_E_Q_reported[1, 0], imus[0].R_E_Q_reported[0, 0])
    assert yaw == pytest.approx(0.5, abs=1e-12)
    with open_log(bag) as log:  # another topic as attitude, named by the topic map
        assert len([r for r in log.records(topic_map={"attitude": "/none"}) if isinstance(r, ImuSample)]) == 0
        assert sum(log.dropped.values()) == 20


def test_no_fix_duplicates_out_of_order_and_gaps_are_counted(bags, tmp_path: Path) -> None:
    fmt = "ros1"
    store = bags.store(fmt)
    msgs = []
    stamps = [T0 + k * S // 100 for k in range(100)]
    stamps[10] = stamps[9]  # a duplicate
    stamps[20], stamps[21] = stamps[21], stamps[20]  # swapped: one out of order
    stamps[60:] = [s + 2 * S for s in stamps[60:]]  # a 2 s gap
    for k, t in enumerate(stamps):
        msgs.append(("/imu/data", IMU, T0 + k * S // 100, bags.imu_msg(store, fmt, t, frame="base_link")))
    for k in range(6):
        t = T0 + k * S // 2
        msgs.append(("/gps/fix", FIX, t, bags.navsat_msg(store, fmt, t, status=-1 if k in (1, 2) else 0)))
    bag = bags.write_bag(bags.path(tmp_path, fmt), fmt, msgs)
    with open_log(bag) as log:
        records = list(log.records())
        dropped = dict(log.dropped)
    assert dropped == {
        "duplicate stamps on /imu/data": 1,
        "out-of-order stamps on /imu/data": 1,
        "gaps over 0.5 s on /imu/data (used)": 1,
        "GPS fixes without a fix (NO_FIX) on /gps/fix": 2,
        "stamps over 0.5 s behind another topic on /gps/fix (used)": 2,  # the IMU's stamps jumped 2 s ahead
    }
    assert len([r for r in records if isinstance(r, ImuSample)]) == 98
    assert len([r for r in records if isinstance(r, GpsFix)]) == 4


def test_estimate_reports_what_the_bag_lacked_in_its_events(bags, tmp_path: Path, capsys) -> None:
    fmt = "rosbag2-mcap"
    store = bags.store(fmt)
    msgs = _at_rest(bags, fmt, 10.0, 50.0, 5.0, frame="base_link")
    msgs += [("/gps/fix", FIX, T0 + 3 * S + 7, bags.navsat_msg(store, fmt, T0 + 3 * S + 7, status=-1))]
    msgs.sort(key=lambda m: m[2])
    bag = bags.write_bag(bags.path(tmp_path, fmt), fmt, msgs)
    out = tmp_path / "est.mcap"
    assert main(["estimate", str(bag), "-e", "fgo", "-o", str(out), "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "1 GPS fixes without a fix (NO_FIX) on /gps/fix" in err and "Traceback" not in err
    events = [r for r in read_records(out) if isinstance(r, EstimatorEvent) and r.kind == "input"]
    assert [e.detail for e in events] == [f"{bag}: 1 GPS fixes without a fix (NO_FIX) on /gps/fix"]


def _mavros_bag(bags, tmp_path: Path, fmt: str, rotated: bool) -> Path:
    """The bag of :func:`_mounted_bag` on MAVROS's topic names."""
    src = _mounted_bag(bags, tmp_path, fmt, "plain" if not rotated else "turned", rotated)
    names = {"/imu/data": "/mavros/imu/data", "/gps/fix": "/mavros/global_position/raw/fix"}
    store = bags.store(fmt)
    with open_log(src) as log:
        msgs = [(names[t], ty, ns, m) for t, ty, ns, _, m in log.messages()]
    return bags.write_bag(bags.path(tmp_path, fmt, "mavros" + ("_turned" if rotated else "")), fmt, msgs, store)


@pytest.mark.slow
def test_compare_and_convert_take_the_topic_map_and_the_imu_mounting(bags, tmp_path: Path, capsys) -> None:
    """A MAVROS bag with its IMU turned 90 deg in its own frame (no /tf_static) goes through compare against a
    GPS reference and through convert, with the same options as estimate."""
    import json

    fmt = "ros1"
    (tmp_path / "plain").mkdir()
    (tmp_path / "turned").mkdir()
    bag = _mavros_bag(bags, tmp_path, fmt, rotated=True)
    ref = "/mavros/global_position/raw/fix"
    base = ["compare", str(bag), "-e", "ekf", "--no-plots", "--workers", "1", "--reference", ref]
    assert main([*base, "--out", str(tmp_path / "bare")]) == 2  # without the map the estimator has no IMU: no run ok
    bare = json.loads((tmp_path / "bare" / "metrics.json").read_text())["logs"][0]["runs"]["ekf"]
    assert bare["status"] == "error" and "/imu/data" in bare["error"]
    argv = [*base, "--out", str(tmp_path / "o"), "--topic-map", "mavros", "--imu-rpy-deg", "0,0,90"]
    assert main(argv) == 0
    capsys.readouterr()
    run = json.loads((tmp_path / "o" / "metrics.json").read_text())["logs"][0]["runs"]["ekf"]
    assert run["status"] == "ok", run
    assert run["overall"]["quad_horizontal_m"] < 1.0  # at rest on the fixes it is measured against
    out = tmp_path / "c.mcap"
    assert main(["convert", str(bag), "-o", str(out), "--topic-map", "mavros", "--imu-rpy-deg", "0,0,90"]) == 0
    with open_log(_mounted_bag(bags, tmp_path, fmt, "plain", rotated=False)) as log:
        plain = [r for r in log.records() if isinstance(r, ImuSample)]
    converted = [r for r in read_records(out) if isinstance(r, ImuSample)]
    assert len(converted) == len(plain) == 200
    for a, b in zip(plain, converted, strict=True):
        np.testing.assert_allclose(b.gyro_Q_radps, a.gyro_Q_radps, atol=1e-9)
        np.testing.assert_allclose(b.specific_force_Q_mps2, a.specific_force_Q_mps2, atol=1e-9)
