"""``shipnav convert`` and the topic-map presets: ROS 1 and rosbag2 bags, a PX4 uXRCE-DDS bag (px4_msgs from its own schemas)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys import get_types_from_msg

from shipnav.cli import build_parser, main
from shipnav.errors import ConfigError
from shipnav.frames import GRAVITY_MPS2
from shipnav.io.logs import open_log
from shipnav.io.mcap_log import log_info
from shipnav.io.topic_maps import PRESETS, load_topic_map
from shipnav.records import GpsFix, ImuSample

S = 1_000_000_000
PX4 = {
    "px4_msgs/msg/SensorCombined": "uint64 timestamp\nfloat32[3] gyro_rad\nuint32 gyro_integral_dt\nfloat32[3] accelerometer_m_s2\n",
    "px4_msgs/msg/VehicleAttitude": "uint64 timestamp\nuint64 timestamp_sample\nfloat32[4] q\n",
    "px4_msgs/msg/SensorGps": (
        "uint64 timestamp\nfloat64 latitude_deg\nfloat64 longitude_deg\nfloat64 altitude_msl_m\nfloat32 eph\nfloat32 epv\nuint8 fix_type\n"
    ),
}


def test_presets_are_shipped_and_listed() -> None:
    assert {"mavros", "px4-dds"} <= set(PRESETS)
    assert load_topic_map("mavros")["imu"] == "/mavros/imu/data"
    assert load_topic_map("px4-dds") == {
        "imu": "/fmu/out/sensor_combined",
        "gps": "/fmu/out/vehicle_gps_position",
        "attitude": "/fmu/out/vehicle_attitude",
        "baro": "/fmu/out/vehicle_air_data",
    }
    assert load_topic_map("mavros")["baro"] == "/mavros/imu/static_pressure"
    with pytest.raises(ConfigError, match=r"topic map 'nope': no such file, and not a preset \(mavros, px4-dds\)"):
        load_topic_map("nope")
    helps = build_parser()._subparsers._group_actions[0].choices
    for cmd in ("estimate", "convert"):
        assert "mavros, px4-dds" in helps[cmd].format_help().replace("\n", " ").replace("  ", " ")


def _px4_bag(bags, tmp_path: Path) -> Path:
    store = bags.store("rosbag2-mcap")
    types: dict = {}
    for name, text in PX4.items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    T = store.types
    yaw_ned = 0.3  # heading 0.3 rad east of North
    q = (math.cos(yaw_ned / 2), 0.0, 0.0, math.sin(yaw_ned / 2))  # w, x, y, z: NED/FRD
    msgs = []
    for k in range(100):
        t = 1_000 * S + k * S // 100
        if k % 2 == 0:
            msgs.append(
                (
                    "/fmu/out/vehicle_attitude",
                    "px4_msgs/msg/VehicleAttitude",
                    t,
                    T["px4_msgs/msg/VehicleAttitude"](t // 1000, t // 1000, np.array(q, dtype=np.float32)),
                )
            )
        gyro = np.array([0.1, 0.2, 0.3], dtype=np.float32)
        acc = np.array([0.0, 0.0, -GRAVITY_MPS2], dtype=np.float32)  # FRD: gravity reads up = -z
        msgs.append(
            ("/fmu/out/sensor_combined", "px4_msgs/msg/SensorCombined", t + 1, T["px4_msgs/msg/SensorCombined"](t // 1000, gyro, 4000, acc))
        )
        if k % 10 == 5:
            fix = 3 if k != 15 else 1
            msgs.append(
                (
                    "/fmu/out/vehicle_gps_position",
                    "px4_msgs/msg/SensorGps",
                    t + 2,
                    T["px4_msgs/msg/SensorGps"](t // 1000, 43.5, -80.5, 120.0, 1.5, 2.5, fix),
                )
            )
    msgs.sort(key=lambda m: m[2])
    return bags.write_bag(tmp_path / "px4", "rosbag2-mcap", msgs, store)


def test_px4_dds_bag_through_the_preset(bags, tmp_path: Path) -> None:
    bag = _px4_bag(bags, tmp_path)
    with open_log(bag) as log:
        records = list(log.records(topic_map=load_topic_map("px4-dds")))
        assert log.dropped == {"GPS fixes without a fix (NO_FIX) on /fmu/out/vehicle_gps_position": 1}
    imus = [r for r in records if isinstance(r, ImuSample)]
    fixes = [r for r in records if isinstance(r, GpsFix)]
    assert (len(imus), len(fixes)) == (100, 9)
    np.testing.assert_allclose(imus[0].gyro_Q_radps, [0.1, -0.2, -0.3], rtol=1e-6)  # FRD -> FLU
    np.testing.assert_allclose(imus[0].specific_force_Q_mps2, [0.0, 0.0, GRAVITY_MPS2], rtol=1e-6)
    yaw_enu = math.atan2(imus[0].R_E_Q_reported[1, 0], imus[0].R_E_Q_reported[0, 0])
    assert yaw_enu == pytest.approx(math.pi / 2 - 0.3, abs=1e-6)  # NED yaw 0.3 = ENU yaw pi/2 - 0.3
    assert fixes[0].lat_deg == 43.5 and fixes[0].cov_enu_m2[0, 0] == pytest.approx(2.25)


def test_convert_px4_bag_copies_its_own_types_and_writes_standard_ones(bags, tmp_path: Path, capsys) -> None:
    bag = _px4_bag(bags, tmp_path)
    out = tmp_path / "out.mcap"
    assert main(["convert", str(bag), "-o", str(out), "--topic-map", "px4-dds"]) == 0
    assert "1 GPS fixes without a fix" in capsys.readouterr().err
    info = log_info(out)
    types = {n: (t.msgtype, t.count) for n, t in info.topics.items()}
    assert types["/fmu/out/sensor_combined"] == ("px4_msgs/msg/SensorCombined", 100)
    assert types["/imu/data"] == ("sensor_msgs/msg/Imu", 100)
    assert types["/gps/fix"] == ("sensor_msgs/msg/NavSatFix", 9)
    assert info.metadata["shipnav/run"]["input_complete"] == "true"
    with open_log(out) as again:
        assert next(again.records(topics=["/imu/data"])).specific_force_Q_mps2[2] == pytest.approx(GRAVITY_MPS2, rel=1e-6)


@pytest.mark.parametrize("fmt", ["ros1", "rosbag2-sqlite3"])
def test_convert_a_ros_bag_to_ros2_mcap_that_evo_reads(bags, tmp_path: Path, fmt: str, capsys) -> None:
    store = bags.store(fmt)
    msgs = [
        ("/imu/data", "sensor_msgs/msg/Imu", 5 * S + k * S // 50, bags.imu_msg(store, fmt, 5 * S + k * S // 50, frame="base_link"))
        for k in range(50)
    ]
    bag = bags.write_bag(bags.path(tmp_path, fmt), fmt, msgs)
    out = tmp_path / "out.mcap"
    assert main(["convert", str(bag), "-o", str(out)]) == 0
    assert "50 messages copied" in capsys.readouterr().out
    from rosbags.highlevel import AnyReader  # what evo's bag2 reader uses

    with AnyReader([out]) as reader:
        conns = [c for c in reader.connections if c.topic == "/imu/data"]
        first = reader.deserialize(next(reader.messages(conns))[2], "sensor_msgs/msg/Imu")
        assert not hasattr(first.header, "seq")  # the ROS 2 Header: a ROS 1 bag's seq is gone
        assert sum(1 for _ in reader.messages(conns)) == 50
