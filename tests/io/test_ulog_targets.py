"""PX4's target measurements in a ULog (``landing_target_pose``, ``irlock_report``): read as records in
ENU/FLU, written by ``convert`` and read back, counted (not fused) by ``estimate``.

The shared ULogs have none, so the log is written here, byte by byte, as the ULog format defines it
(file header, flag bits, formats, subscriptions, data)."""

from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np
import pytest

from shipnav.cli import main
from shipnav.frames import GRAVITY_MPS2
from shipnav.io.logs import open_log
from shipnav.io.mcap_log import read_records
from shipnav.records import TargetBearing, TargetPosition

_PACK = {"uint64_t": "Q", "float": "f", "bool": "?", "int32_t": "i", "uint8_t": "B"}


def _pack(field_type: str) -> str:
    """The struct code of a ULog field type (``float`` or an array ``float[3]``)."""
    base, _, n = field_type.partition("[")
    return _PACK[base] * (int(n[:-1]) if n else 1)


def _msg(kind: bytes, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), kind[0]) + payload


def write_ulog(path: Path, topics: dict[str, tuple[list[tuple[str, str]], list[tuple]]]) -> Path:
    """A ULog (version 1) with ``{name: ([(type, field), ...], [row, ...])}``; every topic's first field is ``timestamp``,
    an array field (``float[3]``) takes as many values of the row."""
    out = bytearray(b"ULog\x01\x12\x35" + bytes([1]) + struct.pack("<Q", 0))
    out += _msg(b"B", bytes(16) + bytes(24))  # flag bits: no compatibility flags, no appended data
    for name, (fields, _) in topics.items():
        out += _msg(b"F", f"{name}:{''.join(f'{t} {f};' for t, f in fields)}".encode())
    for msg_id, name in enumerate(topics):
        out += _msg(b"A", struct.pack("<BH", 0, msg_id) + name.encode())
    rows = sorted((row[0], msg_id, row) for msg_id, (_, (_, data)) in enumerate(topics.items()) for row in data)
    for _, msg_id, row in rows:
        fields = list(topics.values())[msg_id][0]
        out += _msg(b"D", struct.pack("<H", msg_id) + struct.pack("<" + "".join(_pack(t) for t, _ in fields), *row))
    path.write_bytes(bytes(out))
    return path


TARGET_FIELDS = [("uint64_t", "timestamp"), ("bool", "rel_pos_valid"), ("float", "x_rel"), ("float", "y_rel"), ("float", "z_rel")]
TARGET_FIELDS += [("float", "cov_x_rel"), ("float", "cov_y_rel")]
GPS_FIELDS = [("uint64_t", "timestamp"), ("int32_t", "lat"), ("int32_t", "lon"), ("int32_t", "alt"), ("float", "eph"), ("float", "epv")]
GPS_FIELDS += [("uint8_t", "fix_type")]
IRLOCK_FIELDS = [("uint64_t", "timestamp"), ("float", "pos_x"), ("float", "pos_y")]


@pytest.fixture
def target_ulog(tmp_path: Path) -> Path:
    # 2 m north, 1 m east and 5 m below the vehicle (NED), then one sample PX4 marks invalid
    target = [(1_000_000, True, 2.0, 1.0, 5.0, 0.04, 0.09), (1_100_000, False, 0.0, 0.0, 0.0, 0.0, 0.0)]
    # the beacon 0.1 rad forward and -0.2 rad to the left of the sensor axis (tangents)
    irlock = [(1_050_000, math.tan(0.1), math.tan(-0.2))]
    return write_ulog(tmp_path / "targets.ulg", {"landing_target_pose": (TARGET_FIELDS, target), "irlock_report": (IRLOCK_FIELDS, irlock)})


def test_targets_are_read_in_enu_and_flu(target_ulog: Path) -> None:
    with open_log(target_ulog) as log:
        records = list(log.records())
        assert log.dropped == {"landing_target_pose: samples without a valid relative position": 1}
    (pos,) = [r for r in records if isinstance(r, TargetPosition)]
    assert pos.stamp_ns == 1_000_000_000
    np.testing.assert_allclose(pos.p_rel_E_m, [1.0, 2.0, -5.0], atol=1e-6)  # east, north, up
    np.testing.assert_allclose(np.diag(pos.cov_m2)[:2], [0.09, 0.04], atol=1e-7)  # east's variance is PX4's y
    assert math.isnan(pos.cov_m2[2, 2])  # PX4 gives no vertical variance
    (bearing,) = [r for r in records if isinstance(r, TargetBearing)]
    u = bearing.u_Q
    assert np.linalg.norm(u) == pytest.approx(1.0) and u[2] < 0.0  # below the vehicle
    assert u[0] / -u[2] == pytest.approx(math.tan(0.1), abs=1e-6) and u[1] / -u[2] == pytest.approx(-math.tan(-0.2), abs=1e-6)


def test_convert_writes_them_and_the_mcap_reads_them_back(target_ulog: Path, tmp_path: Path) -> None:
    out = tmp_path / "t.mcap"
    assert main(["convert", str(target_ulog), "-o", str(out)]) == 0
    back = list(read_records(out))
    (pos,) = [r for r in back if isinstance(r, TargetPosition)]
    np.testing.assert_allclose(pos.p_rel_E_m, [1.0, 2.0, -5.0], atol=1e-6)
    np.testing.assert_allclose(np.diag(pos.cov_m2)[:2], [0.09, 0.04], atol=1e-7)
    (bearing,) = [r for r in back if isinstance(r, TargetBearing)]
    assert bearing.u_Q[2] < 0.0 and np.linalg.norm(bearing.u_Q) == pytest.approx(1.0)
    info = main(["info", str(out)])
    assert info == 0


@pytest.mark.slow
def test_estimate_counts_the_targets_it_does_not_fuse(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A vehicle at rest (IMU, attitude, GPS) with PX4's target estimate: the ekf runs on the IMU and GPS and says,
    as a warning and an ``input`` event, that the target positions were read and not used."""
    from shipnav.records import EstimatorEvent, NavEstimate

    us = 1_000_000
    imu = [(us + k * 10_000, 0.0, 0.0, 0.0, 0.0, 0.0, -GRAVITY_MPS2) for k in range(600)]  # FRD: gravity reads -z up
    att = [(us + k * 20_000, 1.0, 0.0, 0.0, 0.0) for k in range(300)]
    gps = [(us + k * 200_000, 434_000_000, -800_000_000, 100_000, 0.5, 0.8, 3) for k in range(30)]
    target = [(us + k * 100_000, True, 2.0, 1.0, 5.0, 0.04, 0.09) for k in range(60)]
    log = write_ulog(
        tmp_path / "rest.ulg",
        {
            "sensor_combined": ([("uint64_t", "timestamp"), ("float[3]", "gyro_rad"), ("float[3]", "accelerometer_m_s2")], imu),
            "vehicle_attitude": ([("uint64_t", "timestamp"), ("float[4]", "q")], att),
            "vehicle_gps_position": (GPS_FIELDS, gps),
            "landing_target_pose": (TARGET_FIELDS, target),
        },
    )
    out = tmp_path / "est.mcap"
    assert main(["estimate", str(log), "-e", "ekf", "-o", str(out), "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "60 TargetPosition records not used" in err
    records = list(read_records(out))
    assert len([r for r in records if isinstance(r, NavEstimate)]) > 50
    assert any(isinstance(r, EstimatorEvent) and "60 TargetPosition records not used" in r.detail for r in records)
