"""Shared fixtures of the log tests: one or more records of every type, and the sample bags."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from shipnav.frames import GRAVITY_MPS2, Transform, so3_exp
from shipnav.records import (
    AttitudeCommand,
    BaroPressure,
    CameraImage,
    CameraInfo,
    EstimatorEvent,
    GpsFix,
    GpsSource,
    GpsVelocity,
    ImuSample,
    MissionPhase,
    NavEstimate,
    Phase,
    QuadTruth,
    SensorBiasTruth,
    ShipTruth,
    TagDetection,
    TagDetections,
    TargetBearing,
    TargetPosition,
    WindTruth,
)

SHARED_ROS2 = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "ros2"
MS = 1_000_000


def _spd(rng: np.random.Generator, n: int) -> np.ndarray:
    A = rng.normal(size=(n, n))
    return A @ A.T


def make_records(seed: int = 0, seconds: float = 3.0) -> list:
    """Every record type, at staggered stamps over ``seconds`` (IMU at 100 Hz), in write order."""
    rng = np.random.default_rng(seed)

    def rot() -> np.ndarray:
        return so3_exp(rng.normal(size=3))

    out: list = []
    n_imu = int(seconds * 100)
    for k in range(n_imu):
        t = k * 10 * MS
        out.append(ImuSample(t, rng.normal(size=3), rng.normal(size=3), rot(), _spd(rng, 3), _spd(rng, 3), _spd(rng, 3)))
        if k % 10 == 3:
            out.append(QuadTruth(t + 1, Transform(rot(), rng.normal(size=3) * 10), rng.normal(size=3) * 5, rng.normal(size=3)))
            out.append(ShipTruth(t + 2, Transform(rot(), rng.normal(size=3) * 100), rng.normal(size=3) * 5, rng.normal(size=3) * 0.1))
            out.append(WindTruth(t + 3, rng.normal(size=3) * 4))
        if k % 20 == 5:
            valid = bool(k % 40 == 5)
            out.append(
                NavEstimate(
                    t + 4,
                    rng.normal(size=3),
                    rng.normal(size=3),
                    float(rng.uniform(-3, 3)),
                    rng.normal(size=3),
                    rng.normal(size=3),
                    rng.normal(size=3),
                    rng.normal(size=3),
                    valid,
                    heading_bias_rad=float(rng.normal()),
                    gps_bias_quad_E_m=rng.normal(size=3),
                    gps_bias_ship_E_m=rng.normal(size=3),
                    cov_quad=_spd(rng, 6),
                    cov_ship=_spd(rng, 6),
                    cov_relative=_spd(rng, 6),
                    heading_bias_var_rad2=float(rng.uniform(0, 1)),
                    R_Qp_M=rot(),
                    inertial_valid=not valid,
                    deck_model=valid,
                    v_deck_mps=float(rng.normal()),
                    a_deck_mps2=float(rng.normal()),
                    omega_Qp_M=rng.normal(size=3),
                    alpha_Qp_M=rng.normal(size=3),
                    cov_deck=_spd(rng, 3),
                )
            )
            out.append(AttitudeCommand(t + 5, *rng.normal(size=3).tolist(), float(rng.uniform(5, 20))))
        if k % 20 == 7:
            out.append(
                GpsFix(t + 6, GpsSource.QUAD, 43.0 + rng.normal() * 1e-3, -80.0 + rng.normal() * 1e-3, 100 * rng.random(), _spd(rng, 3))
            )
            out.append(GpsFix(t + 7, GpsSource.SHIP, 43.0 + rng.normal() * 1e-3, -80.0 + rng.normal() * 1e-3, rng.normal(), _spd(rng, 3)))
            out.append(GpsVelocity(t + 8, GpsSource.QUAD, rng.normal(size=3), _spd(rng, 3)))
            out.append(GpsVelocity(t + 9, GpsSource.SHIP, rng.normal(size=3), _spd(rng, 3)))
            out.append(BaroPressure(t + 16, float(rng.uniform(90000.0, 102000.0)), float(rng.uniform(0.0, 10.0))))
            out.append(TargetPosition(t + 17, rng.normal(size=3), _spd(rng, 3)))
            u = rng.normal(size=3)
            out.append(TargetBearing(t + 18, u / np.linalg.norm(u)))
            out.append(
                SensorBiasTruth(t + 10, float(rng.normal()), rng.normal(size=3), rng.normal(size=3), rng.normal(size=3), rng.normal(size=3))
            )
        if k % 5 == 1 and k > 10:
            # Detections are written when they arrive, 25 ms after exposure: out of log-time order.
            dets = tuple(
                TagDetection(
                    family="tag16h5",
                    tag_id=int(i),
                    corners_px=rng.uniform(0, 400, size=(4, 2)),
                    decision_margin=float(np.float32(rng.uniform(0, 100))),  # float32 field
                    hamming=int(i % 2),
                    T_C_M=Transform(rot(), rng.normal(size=3)) if i != 1 else None,
                    center_px=rng.uniform(0, 400, size=2),
                    homography=rng.normal(size=(3, 3)),
                )
                for i in range(k % 3)
            )
            out.append(TagDetections(t - 25 * MS, t, dets))
        if k % 50 == 0:
            out.append(CameraImage(t + 11, "png", bytes(rng.integers(0, 256, size=int(rng.integers(0, 500)), dtype=np.uint8))))
            out.append(CameraInfo(t + 12, 376, 240, np.array([[300.0, 0, 187.5], [0, 300.0, 119.5], [0, 0, 1]]), rng.normal(size=5) * 0.01))
        if k == 30:
            out.append(MissionPhase(t + 13, Phase.ACQUIRE))
        if k == 60:
            out.append(MissionPhase(t + 13, Phase.DESCEND, "altitude 2.0 m: slow"))
            out.append(EstimatorEvent(t + 14, "fgo", "gate", "tag 0 rejected: chi2 = 40.1"))
            out.append(EstimatorEvent(t + 15, "ekf", "reset"))
    return out


@pytest.fixture
def records() -> list:
    return make_records()


@pytest.fixture
def shared_ros2() -> Path:
    if not SHARED_ROS2.is_dir():
        pytest.skip(f"sample ROS 2 bags not found at {SHARED_ROS2.resolve()} (../shared/data/ros2 from the repository root)")
    return SHARED_ROS2.resolve()


# ----------------------------------------------------------------------------- small bags written with rosbags' writers

BAG_FORMATS = ("ros1", "rosbag2-sqlite3", "rosbag2-mcap")


def bag_store(fmt: str):
    """The typestore a bag of ``fmt`` is written with (ROS 1 Noetic or ROS 2 Humble)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    if fmt != "ros1":
        return get_typestore(Stores.ROS2_HUMBLE)
    store = get_typestore(Stores.ROS1_NOETIC)
    if "tf2_msgs/msg/TFMessage" not in store.types:
        store.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms\n", "tf2_msgs/msg/TFMessage"))
    return store


def _stamp(store, t_ns: int):
    return store.types["builtin_interfaces/msg/Time"](sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def _header(store, fmt: str, t_ns: int, frame: str):
    Header = store.types["std_msgs/msg/Header"]
    if fmt == "ros1":
        return Header(seq=0, stamp=_stamp(store, t_ns), frame_id=frame)
    return Header(stamp=_stamp(store, t_ns), frame_id=frame)


def imu_msg(
    store,
    fmt: str,
    t_ns: int,
    *,
    q_xyzw=(0.0, 0.0, 0.0, 1.0),
    gyro=(0.0, 0.0, 0.0),
    accel=(0.0, 0.0, GRAVITY_MPS2),
    no_orientation=False,
    frame="imu_link",
):
    """A ``sensor_msgs/Imu``; ``no_orientation`` marks it as REP 145 says (``orientation_covariance[0] = -1``)."""
    T = store.types
    ocov = np.zeros(9)
    ocov[0] = -1.0 if no_orientation else 1e-4
    return T["sensor_msgs/msg/Imu"](
        header=_header(store, fmt, t_ns, frame),
        orientation=T["geometry_msgs/msg/Quaternion"](*((0.0, 0.0, 0.0, 0.0) if no_orientation else q_xyzw)),
        orientation_covariance=ocov,
        angular_velocity=T["geometry_msgs/msg/Vector3"](*gyro),
        angular_velocity_covariance=np.eye(3).ravel() * 1e-6,
        linear_acceleration=T["geometry_msgs/msg/Vector3"](*accel),
        linear_acceleration_covariance=np.eye(3).ravel() * 1e-4,
    )


def navsat_msg(store, fmt: str, t_ns: int, *, lat=43.0, lon=-80.0, alt=100.0, status=0, frame="gps"):
    """A ``sensor_msgs/NavSatFix`` (``status`` -1 is NO_FIX)."""
    T = store.types
    return T["sensor_msgs/msg/NavSatFix"](
        header=_header(store, fmt, t_ns, frame),
        status=T["sensor_msgs/msg/NavSatStatus"](status=status, service=1),
        latitude=lat,
        longitude=lon,
        altitude=alt,
        position_covariance=np.diag([4.0, 4.0, 9.0]).ravel(),
        position_covariance_type=2,
    )


def tf_static_msg(store, fmt: str, t_ns: int, parent: str, child: str, q_xyzw, xyz=(0.0, 0.0, 0.0)):
    """A ``tf2_msgs/TFMessage`` with one transform ``parent -> child``."""
    T = store.types
    tf = T["geometry_msgs/msg/TransformStamped"](
        header=_header(store, fmt, t_ns, parent),
        child_frame_id=child,
        transform=T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](*xyz), rotation=T["geometry_msgs/msg/Quaternion"](*q_xyzw)
        ),
    )
    return T["tf2_msgs/msg/TFMessage"](transforms=[tf])


def write_bag(path: Path, fmt: str, messages: list, store=None) -> Path:
    """Write ``[(topic, msgtype, log_time_ns, msg), ...]`` as a ROS 1 bag or a rosbag2 directory (sqlite3 or mcap)."""
    store = store or bag_store(fmt)
    if fmt == "ros1":
        from rosbags.rosbag1 import Writer as Writer1

        writer = Writer1(path)
    else:
        from rosbags.rosbag2 import StoragePlugin
        from rosbags.rosbag2 import Writer as Writer2

        plugin = StoragePlugin.SQLITE3 if fmt == "rosbag2-sqlite3" else StoragePlugin.MCAP
        writer = Writer2(path, version=9, storage_plugin=plugin)
    conns: dict[str, object] = {}
    with writer:
        for topic, msgtype, t_ns, msg in messages:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=store)
            data = store.serialize_ros1(msg, msgtype) if fmt == "ros1" else store.serialize_cdr(msg, msgtype)
            writer.write(conns[topic], t_ns, data)
    return path


def bag_path(tmp_path: Path, fmt: str, name: str = "bag") -> Path:
    return tmp_path / (f"{name}.bag" if fmt == "ros1" else name)


@pytest.fixture
def bags():
    """The bag helpers above (``bags.write_bag``, ``bags.imu_msg``...), for tests in this folder."""
    import types

    return types.SimpleNamespace(
        FORMATS=BAG_FORMATS,
        store=bag_store,
        imu_msg=imu_msg,
        navsat_msg=navsat_msg,
        tf_static_msg=tf_static_msg,
        write_bag=write_bag,
        path=bag_path,
    )
