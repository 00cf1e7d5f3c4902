"""PX4 ULog reading (shipnav.io.ulog): records from both shared ULogs, fields by name, info, bad and truncated files."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from shipnav.cli import main
from shipnav.errors import LogError
from shipnav.frames import geodetic_to_enu, yaw_from_R
from shipnav.io.ulog import REFERENCE_TOPIC_MAP, UlogReader, _Series, is_ulog, ulog_info
from shipnav.records import GpsFix, GpsVelocity, ImuSample, NavEstimate, QuadTruth

SHARED_PX4 = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "px4"
EVENTS = SHARED_PX4 / "sample_px4_events.ulg"
TAGGED = SHARED_PX4 / "sample_logging_tagged_and_default_params.ulg"
BOTH = [pytest.param(EVENTS, id="events"), pytest.param(TAGGED, id="tagged")]

needs_data = pytest.mark.skipif(not (EVENTS.is_file() and TAGGED.is_file()), reason=f"the shared PX4 ULogs are absent ({SHARED_PX4})")
pytestmark = needs_data

_CACHE: dict[tuple[Path, str], tuple[UlogReader, list]] = {}


def _read(path: Path, which: str = "default") -> tuple[UlogReader, list]:
    """One reader and its records per log and topic map (parsing a ULog takes ~0.3 s)."""
    key = (path, which)
    if key not in _CACHE:
        reader = UlogReader(path)
        records = list(reader.records(topic_map=REFERENCE_TOPIC_MAP if which == "reference" else None))
        _CACHE[key] = (reader, records)
    return _CACHE[key]


def _of(records: list, kind: type) -> list:
    return [r for r in records if isinstance(r, kind)]


# ----------------------------------------------------------------------------- records


@pytest.mark.parametrize("path", BOTH)
def test_imu_records_at_rest_read_gravity_up_and_face_north(path):
    reader, records = _read(path)
    imu = _of(records, ImuSample)
    n_logged = reader.topics()["sensor_combined"].count
    dropped = reader.dropped.get("sensor_combined: samples outside the attitude report", 0)
    assert len(imu) == n_logged - dropped and len(imu) > 1800
    first = imu[:100]  # on the ground, before take-off
    f = np.mean([r.specific_force_Q_mps2 for r in first], axis=0)
    assert 9.6 < f[2] < 10.0 and abs(f[0]) < 0.3 and abs(f[1]) < 0.3  # FLU: specific force up
    for r in first[:5]:
        assert np.allclose(r.R_E_Q_reported @ r.R_E_Q_reported.T, np.eye(3), atol=1e-9)
        assert abs(math.degrees(yaw_from_R(r.R_E_Q_reported)) - 90.0) < 2.0  # SITL vehicles face North: ENU yaw 90 deg
    dt = np.diff([r.stamp_ns for r in imu])
    assert np.median(dt) == 4_000_000 and dt.min() > 0  # sensor_combined at 250 Hz (the tagged log skips every third or so: 8 ms)


@pytest.mark.parametrize("path", BOTH)
def test_gps_records_only_3d_fixes_with_their_accuracy(path):
    reader, records = _read(path)
    fixes, vels = _of(records, GpsFix), _of(records, GpsVelocity)
    logged = reader.topics()["vehicle_gps_position"].count
    no_fix = reader.dropped["vehicle_gps_position: fixes without a 3D fix (fix_type < 3)"]
    assert no_fix == 160 and len(fixes) == logged - no_fix
    for r in fixes:
        assert abs(r.lat_deg - 47.39774) < 1e-4 and abs(r.lon_deg - 8.54559) < 1e-4 and abs(r.alt_m - 488.0) < 3.0
        assert 0.0 < r.cov_enu_m2[0, 0] == r.cov_enu_m2[1, 1] < r.cov_enu_m2[2, 2] < 10.0  # eph^2, eph^2, epv^2
    assert math.isclose(fixes[0].cov_enu_m2[0, 0], 2.97**2, rel_tol=1e-5)  # eph of the first 3D fix
    assert len(vels) == len(fixes)
    assert all(np.linalg.norm(v.v_E_mps) < 3.0 and math.isclose(v.cov_m2ps2[0, 0], 0.25**2, rel_tol=1e-5) for v in vels)


def test_gps_velocity_is_enu():
    """During the climb of the events flight the GPS velocity's up component is positive (PX4 logs vel_d < 0)."""
    _, records = _read(EVENTS)
    t0 = 1_710_773_350e9
    vels = _of(records, GpsVelocity)
    climb = [v.v_E_mps[2] for v in vels if t0 + 19.5e9 < v.stamp_ns < t0 + 21.5e9]
    descent = [v.v_E_mps[2] for v in vels if t0 + 23.0e9 < v.stamp_ns < t0 + 25.0e9]
    assert max(climb) > 0.9 and min(descent) < -0.7  # vel_d: -1.05 m/s at 20.6 s, +0.79 m/s at 24.1 s


def test_field_formats_of_the_two_logs_give_the_same_place():
    """vehicle_gps_position is int32 lat/lon (1e-7 deg) and alt (mm) in one log, double degrees and metres in the other."""
    assert UlogReader(TAGGED)._series["vehicle_gps_position"].types["lat"] == "int32_t"
    assert UlogReader(EVENTS)._series["vehicle_gps_position"].types["latitude_deg"] == "double"
    a, b = _of(_read(TAGGED)[1], GpsFix)[0], _of(_read(EVENTS)[1], GpsFix)[0]
    d = geodetic_to_enu(a.lat_deg, a.lon_deg, a.alt_m, _read(EVENTS)[0].datum) - geodetic_to_enu(
        b.lat_deg, b.lon_deg, b.alt_m, _read(EVENTS)[0].datum
    )
    assert np.linalg.norm(d) < 1.0


def test_scaled_takes_the_unit_from_the_logged_type(tmp_path):
    s_int = _Series("gps", 0, {"timestamp": np.array([1]), "lat": np.array([473977419], dtype=np.int32)}, {"lat": "int32_t"})
    s_dbl = _Series("gps", 0, {"timestamp": np.array([1]), "lat": np.array([47.3977419])}, {"lat": "double"})
    fields = (("latitude_deg", 1.0), ("lat", 1e-7))
    assert math.isclose(s_int.scaled(tmp_path, fields, "latitude")[0], 47.3977419, abs_tol=1e-9)
    assert math.isclose(s_dbl.scaled(tmp_path, fields, "latitude")[0], 47.3977419, abs_tol=1e-12)
    with pytest.raises(LogError, match=r"topic gps has no longitude field \(longitude_deg or lon\); fields: timestamp, lat"):
        s_int.scaled(tmp_path, (("longitude_deg", 1.0), ("lon", 1e-7)), "longitude")


def test_sensor_gps_and_vehicle_imu_by_topic_map():
    reader = UlogReader(TAGGED)
    records = list(reader.records(topic_map={"gps": "sensor_gps", "imu": "/vehicle_imu/1"}))
    fixes = _of(records, GpsFix)
    assert fixes and len(fixes) < 11 and all(abs(r.lat_deg - 47.39774) < 1e-4 for r in fixes)  # sensor_gps logged at 1 Hz
    imu = _of(records, ImuSample)
    assert len(imu) <= 22 and 9.6 < np.mean([r.specific_force_Q_mps2[2] for r in imu]) < 10.0  # delta_velocity / dt
    with pytest.raises(LogError, match=r"topic vehicle_imu/7 \(mapped to imu\) is not in the log"):
        list(reader.records(topic_map={"imu": "vehicle_imu/7"}))
    with pytest.raises(LogError, match=r"unknown ULog role 'lidar' \(mapped to sensor_combined\)"):
        list(reader.records(topic_map={"lidar": "sensor_combined"}))
    with pytest.raises(LogError, match=r"topic vehicle_attitude \(mapped to gps\) has no field latitude_deg or lat"):
        reader.check_topic_map({"gps": "/vehicle_attitude"})


def test_simulator_truth_in_E():
    reader, records = _read(TAGGED)
    truth = _of(records, QuadTruth)
    assert len(truth) == reader.topics()["vehicle_local_position_groundtruth"].count == 540
    p = np.array([r.T_E_Q.p for r in truth])
    assert np.abs(p[:, :2]).max() < 0.2  # at rest beside the datum
    # the simulator's truth has its origin at 0 m while its GPS and EKF2 are at 488 m: the reader keeps the logged altitude
    assert abs(p[:, 2].mean() + reader.datum.alt_m) < 0.1
    assert all(abs(math.degrees(yaw_from_R(r.T_E_Q.R)) - 90.0) < 1.0 for r in truth)
    assert np.abs([r.omega_Q_radps for r in truth]).max() < 0.05


@pytest.mark.parametrize("path", BOTH)
def test_ekf2_reference_track(path):
    reader, records = _read(path, "reference")
    ref = _of(records, QuadTruth)
    lp = reader.topics()["vehicle_local_position"].count
    before_origin = reader.dropped["vehicle_local_position: samples before a global origin (ref_lat/ref_lon)"]
    assert len(ref) == lp - before_origin - reader.dropped.get("vehicle_local_position: samples outside the attitude topic", 0)
    assert len(ref) > 100
    up = np.array([r.T_E_Q.p[2] for r in ref])
    if path == EVENTS:  # take-off to 2.5 m and back
        assert 2.0 < up.max() < 2.6 and abs(up[-1]) < 0.3
    else:
        assert np.abs(up).max() < 0.1


def test_datum_is_ekf2_origin():
    d = _read(EVENTS)[0].datum
    assert (round(d.lat_deg, 7), round(d.lon_deg, 7)) == (47.3977418, 8.5455939) and abs(d.alt_m - 487.957) < 1e-3
    assert _read(EVENTS)[0].datum_overrides[0] == ("datum.lat_deg", d.lat_deg)


# ----------------------------------------------------------------------------- info


def test_info_topics_instances_rates_messages_parameters():
    info = ulog_info(TAGGED)
    assert info.instances["vehicle_imu/2"] == 2 and "vehicle_imu" in info.topics and info.instances["vehicle_imu"] == 0
    sc = info.topics["sensor_combined"]
    assert sc.count == 2028 and math.isclose(sc.rate_hz, 188.24, abs_tol=0.01) and sc.msgtype == "sensor_combined"
    assert info.duration_ns == 11_052_000_000 - 280_000_000
    assert len(info.logged_messages) == 7 and info.logged_messages[0][2] == "[px4] Startup script returned successfully"
    assert sum(text.startswith("[tag 1] ") for _, _, text in info.logged_messages) == 3  # the tagged log messages
    assert len(info.parameters) == 696 and not info.truncated
    d = ulog_info(EVENTS).to_dict()
    assert d["format"] == "ulog" and math.isclose(d["duration_s"], 31.136) and len(d["logged_messages"]) == 18
    assert d["logged_messages"][8]["text"] == "[commander] Ready for takeoff!"  # colour codes removed
    telemetry_3 = next(t for t in d["topics"] if t["name"] == "telemetry_status/3")
    assert telemetry_3["instance"] == 3 and telemetry_3["type"] == "telemetry_status"


def test_info_command(capsys):
    assert main(["info", str(EVENTS)]) == 0
    out = capsys.readouterr().out
    assert "sensor_combined" in out and "Log messages: 18" in out and "Parameters:   875" in out and "Datum:        lat 47.3977418" in out
    assert main(["info", "--json", str(TAGGED)]) == 0
    assert json.loads(capsys.readouterr().out)["topics"][0]["name"] == "actuator_armed"


# ----------------------------------------------------------------------------- bad and truncated files


def test_truncated_ulog_is_read_as_far_as_it_goes(tmp_path, capsys):
    cut = tmp_path / "cut.ulg"
    cut.write_bytes(EVENTS.read_bytes()[:600_000])
    reader = UlogReader(cut)
    assert reader.truncated and "runs past the end of the file (600000 bytes)" in reader.problems[0]
    imu = _of(list(reader.records()), ImuSample)
    assert 0 < len(imu) < reader.topics()["sensor_combined"].count + 1 < 7783
    assert main(["info", str(cut)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"shipnav info: error: truncated log: {cut}: truncated")


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"", "not a PX4 ULog file (0 bytes, shorter than the 16-byte header)"),
        (b"hello, this is not a ULog at all", "not a PX4 ULog file (bad magic)"),
    ],
)
def test_bad_ulog_one_line_exit_2(tmp_path, capsys, content, message):
    bad = tmp_path / "bad.ulg"
    bad.write_bytes(content)
    assert is_ulog(bad)
    assert main(["info", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"shipnav info: error: {bad}: {message}"]


def test_header_only_ulog_has_no_records(tmp_path):
    head = tmp_path / "head.ulg"
    head.write_bytes(EVENTS.read_bytes()[:16])
    reader = UlogReader(head)
    assert reader.topics() == {} and list(reader.records()) == [] and reader.datum is None


# ----------------------------------------------------------------------------- estimators on the flight


@pytest.mark.slow
def test_ekf_on_the_px4_flight_within_1m_of_ekf2(tmp_path, capsys):
    """``shipnav estimate`` on the ULog (a role mapped as a ROS topic name), then the estimate against EKF2's track."""
    from shipnav.io.mcap_log import read_records

    out = tmp_path / "ekf.mcap"
    assert main(["estimate", str(EVENTS), "-e", "ekf", "-o", str(out), "--no-progress", "--topic", "gps=/vehicle_gps_position"]) == 0
    # 9244 = 8621 IMU and GPS records + 623 barometer readings (vehicle_air_data)
    assert "ekf: 439 estimates from 9244 measurements" in capsys.readouterr().out
    bad = tmp_path / "bad.mcap"
    assert main(["estimate", str(EVENTS), "-e", "ekf", "-o", str(bad), "--no-progress", "--topic", "imu=/vehicle_gps_position"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "topic vehicle_gps_position (mapped to imu) has no field gyro_rad[0] or delta_angle[0]" in err[0]
    assert not bad.exists()
    est = _of(read_records(out), NavEstimate)
    ref = _of(_read(EVENTS, "reference")[1], QuadTruth)
    tr = np.array([r.stamp_ns for r in ref]) * 1e-9
    pr = np.array([r.T_E_Q.p for r in ref])
    te = np.array([e.stamp_ns for e in est]) * 1e-9
    m = (te >= tr[0]) & (te <= tr[-1])
    pe = np.array([e.p_E_Q for e in est])[m]
    d = pe[:, :2] - np.stack([np.interp(te[m], tr, pr[:, k]) for k in range(2)], axis=1)
    h_rms = float(np.sqrt(np.mean(np.sum(d**2, axis=1))))
    assert m.sum() > 400 and h_rms < 0.05  # measured 0.011 m (analysis/real_logs_px4.py)


def test_topic_lookup_takes_ros_style_names():
    topics = _read(TAGGED)[0].topics()
    assert "/vehicle_imu/1" in topics and topics["/vehicle_imu/0"] is topics["vehicle_imu"] and "/vehicle_imu/9" not in topics


def test_ekf2_global_and_local_tracks_agree():
    """vehicle_global_position (lat/lon/alt) and vehicle_local_position (NED around ref_*) are the same EKF2 track in E."""
    reader = UlogReader(EVENTS)
    glob = _of(list(reader.records(topic_map={"quad_truth": "/vehicle_global_position"})), QuadTruth)
    loc = _of(_read(EVENTS, "reference")[1], QuadTruth)
    tg, pg = np.array([r.stamp_ns for r in glob]), np.array([r.T_E_Q.p for r in glob])
    tl, pl = np.array([r.stamp_ns for r in loc]), np.array([r.T_E_Q.p for r in loc])
    m = (tg >= tl[0]) & (tg <= tl[-1])
    assert len(glob) == 109 and m.sum() > 100
    d = pg[m] - np.stack([np.interp(tg[m], tl, pl[:, k]) for k in range(3)], axis=1)
    assert np.abs(d).max() < 0.01  # measured 1e-4 m
    assert max(r.v_E_Q[2] for r in glob) > 0.5  # velocity from the positions: the climb


def test_messages_stamped_zero_are_counted_but_do_not_start_the_topic():
    topics = _read(EVENTS)[0].topics()
    assert topics["transponder_report"].count == 1 and topics["transponder_report"].first_ns is None  # its one message is stamped 0
    rtl = topics["rtl_time_estimate"]
    assert rtl.count == 23 and rtl.first_ns > 1_710_773_350e9 and 0.5 < rtl.rate_hz < 2.0


def test_conforms_to_the_reader_interface():
    """The members every log reader offers (shipnav.io.log_source, where that module exists)."""
    log_source = pytest.importorskip("shipnav.io.log_source")
    reader = UlogReader(EVENTS)
    assert isinstance(reader, log_source.LogSource) and reader.format == "ulog"
    status = log_source.read_status(reader)
    assert not status.damaged and 31.0 < status.read_s < 31.5


@needs_data
def test_imu_rpy_deg_is_refused_on_a_ulog(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out.mcap"
    assert main(["estimate", str(EVENTS), "-e", "ekf", "-o", str(out), "--no-progress", "--imu-rpy-deg", "0,0,90"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"shipnav estimate: error: {EVENTS}: --imu-rpy-deg is for ROS logs; a ULog's IMU is in PX4's body frame"]
    assert not out.exists()
