"""Records <-> ROS 2 messages: topics, types, frames, and the conversions both ways.

Frames on the wire (ROS names for the paper's frames): ``enu`` is E, ``base_link`` is Q,
``bfi`` is Qp (the paper's Q'), ``camera`` is C, ``pad`` is M; ``gps`` and
``ship_gps`` are the receivers' antennas. Stamps: ``header.stamp`` is the record's
``stamp_ns`` and equals the MCAP log time; for tag detections the MCAP publish time is
the arrival time. Sim stamps (ns since run start) appear as small ROS times.

Round trips record -> message -> record are exact to the precision of each field:
float64 fields are exact; rotations pass through a unit quaternion (exact to ~1e-16);
the tag's ``decision_margin`` is a float32 in apriltag_msgs and keeps float32 precision.
Derived views (``/estimate/quad``, ``/estimate/ship``, ``/estimate/relative``, ``/estimate/wind``, ``/tf``,
``/tf_static``) are written for ROS tools and are not turned back into records.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from typing import Any

import numpy as np

from shipnav.errors import LogError
from shipnav.frames import R_enu_flu_from_ned_frd, R_from_q_wxyz, Transform, flu_from_frd, rot_z
from shipnav.io.cdr_fast import CDR_LE_HEADER, cdr_string, cdr_struct, imu_packer, imu_unpacker
from shipnav.io.ros_types import typestore
from shipnav.records import (
    NS_PER_S,
    UNKNOWN_WIND_VAR,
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
    Record,
    SensorBiasTruth,
    ShipTruth,
    TagDetection,
    TagDetections,
    TargetBearing,
    TargetPosition,
    WindTruth,
)

__all__ = [
    "DERIVED_TOPICS",
    "FRAME_BASE",
    "FRAME_BFI",
    "FRAME_CAMERA",
    "FRAME_ENU",
    "FRAME_PAD",
    "ROLE_TOPICS",
    "ROLE_TYPES",
    "Encoded",
    "decode_imu_cdr",
    "decode_message",
    "encode_record",
    "encode_static_tf",
    "ns_from_time",
    "resolve_roles",
]

FRAME_ENU = "enu"
FRAME_BASE = "base_link"
FRAME_BFI = "bfi"
FRAME_CAMERA = "camera"
FRAME_PAD = "pad"
FRAME_GPS = "gps"
FRAME_SHIP_GPS = "ship_gps"
FRAME_BARO = "baro"

#: role -> default topic of the records the reader turns back into records.
ROLE_TOPICS: dict[str, str] = {
    "imu": "/imu/data",
    "gps": "/gps/fix",
    "ship_gps": "/ship/gps/fix",
    "gps_vel": "/gps/vel",
    "ship_gps_vel": "/ship/gps/vel",
    "baro": "/baro/pressure",
    "tag": "/camera/tag_detections",
    "image": "/camera/image/compressed",
    "camera_info": "/camera/camera_info",
    "target": "/target/position",
    "target_bearing": "/target/bearing",
    "quad_truth": "/truth/quad",
    "ship_truth": "/truth/ship",
    "wind_truth": "/truth/wind",
    "bias_truth": "/truth/biases",
    "estimate": "/estimate/nav",
    "attitude_cmd": "/control/attitude_cmd",
    "phase": "/mission/phase",
    "events": "/estimator/events",
    "attitude": "/attitude",
}

#: role -> message types accepted on its topic (the first is what shipnav writes).
ROLE_TYPES: dict[str, tuple[str, ...]] = {
    "imu": ("sensor_msgs/msg/Imu", "px4_msgs/msg/SensorCombined"),
    "gps": ("sensor_msgs/msg/NavSatFix", "px4_msgs/msg/SensorGps", "px4_msgs/msg/VehicleGpsPosition"),
    "ship_gps": ("sensor_msgs/msg/NavSatFix", "px4_msgs/msg/SensorGps", "px4_msgs/msg/VehicleGpsPosition"),
    "gps_vel": ("geometry_msgs/msg/TwistWithCovarianceStamped", "geometry_msgs/msg/TwistStamped"),
    "ship_gps_vel": ("geometry_msgs/msg/TwistWithCovarianceStamped",),
    "baro": ("sensor_msgs/msg/FluidPressure", "px4_msgs/msg/VehicleAirData", "px4_msgs/msg/SensorBaro"),
    "tag": ("shipnav_msgs/msg/TagDetectionArray", "apriltag_msgs/msg/AprilTagDetectionArray"),
    "image": ("sensor_msgs/msg/CompressedImage",),
    "camera_info": ("sensor_msgs/msg/CameraInfo",),
    "target": ("geometry_msgs/msg/PointStamped", "geometry_msgs/msg/PoseWithCovarianceStamped"),
    "target_bearing": ("geometry_msgs/msg/Vector3Stamped",),
    "quad_truth": ("nav_msgs/msg/Odometry",),
    "ship_truth": ("nav_msgs/msg/Odometry",),
    "wind_truth": ("geometry_msgs/msg/Vector3Stamped",),
    "bias_truth": ("shipnav_msgs/msg/SensorBiases",),
    "estimate": ("shipnav_msgs/msg/NavEstimate",),
    "attitude_cmd": ("shipnav_msgs/msg/AttitudeCommand",),
    "phase": ("std_msgs/msg/String",),
    "events": ("rcl_interfaces/msg/Log",),
    "attitude": ("px4_msgs/msg/VehicleAttitude", "geometry_msgs/msg/QuaternionStamped", "sensor_msgs/msg/Imu", "nav_msgs/msg/Odometry"),
}

#: topics written for ROS tools only (never read back): topic -> type.
DERIVED_TOPICS: dict[str, str] = {
    "/estimate/quad": "nav_msgs/msg/Odometry",
    "/estimate/ship": "nav_msgs/msg/Odometry",
    "/estimate/relative": "geometry_msgs/msg/PoseWithCovarianceStamped",
    "/estimate/wind": "geometry_msgs/msg/TwistWithCovarianceStamped",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
}

#: One message ready for the log: (topic, msgtype, log_time_ns, publish_time_ns, CDR bytes).
Encoded = tuple[str, str, int, int, bytes | memoryview]

_TS = typestore()
_T = _TS.types
_Time = _T["builtin_interfaces/msg/Time"]
_Header = _T["std_msgs/msg/Header"]
_serialize = _TS.serialize_cdr
_LOG_INFO = 20
_NAVSAT_STATUS_FIX = 0
_NAVSAT_SERVICE_GPS = 1
_COVARIANCE_TYPE_KNOWN = 3


# ----------------------------------------------------------------------------- helpers


_MAX_STAMP_NS = 2**31 * NS_PER_S - 1  # builtin_interfaces/Time.sec is an int32


def _check_stamp(stamp_ns: int, what: str) -> int:
    stamp = int(stamp_ns)
    if stamp < 0:
        raise LogError(f"{what}: stamp_ns must be >= 0 (MCAP log times are unsigned), got {stamp_ns!r}")
    if stamp > _MAX_STAMP_NS:
        raise LogError(f"{what}: stamp_ns must be < 2**31 s (ROS 2 time has int32 seconds), got {stamp_ns!r}")
    return stamp


def _time(stamp_ns: int) -> Any:
    sec, nanosec = divmod(stamp_ns, NS_PER_S)
    return _Time(sec=sec, nanosec=nanosec)


def _header(stamp_ns: int, frame_id: str) -> Any:
    return _Header(stamp=_time(stamp_ns), frame_id=frame_id)


def ns_from_time(t: Any) -> int:
    """ROS ``builtin_interfaces/Time`` -> integer nanoseconds."""
    return int(t.sec) * NS_PER_S + int(t.nanosec)


def _q_xyzw(R: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w), w >= 0, of a rotation matrix (Shepperd's method, pure floats for speed)."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = R.tolist()
    tr = m00 + m11 + m22
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        w, x, y, z = 0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        w, x, y, z = (m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        w, x, y, z = (m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        w, x, y, z = (m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if w < 0.0:
        n = -n
    return x / n, y / n, z / n, w / n


def _R(q: Any) -> np.ndarray:
    return R_from_q_wxyz(np.array([q.w, q.x, q.y, q.z], dtype=float))


def _xyz(v: Any) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=float)


def _transform_of(pose: Any) -> Transform:
    return Transform(_R(pose.orientation), _xyz(pose.position))


_ZERO3 = (0.0, 0.0, 0.0)
_ZERO18 = (0.0,) * 18
_ZERO36 = (0.0,) * 36


def _cov6_values(pos: np.ndarray) -> list[float]:
    """:func:`_cov6` as the 36 floats of a packed message."""
    (a, b, c), (d, e, f), (g, h, i) = np.asarray(pos, dtype=float).reshape(3, 3).tolist()
    return [a, b, c, 0.0, 0.0, 0.0, d, e, f, 0.0, 0.0, 0.0, g, h, i, 0.0, 0.0, 0.0, *_ZERO18]


_F64 = np.dtype(np.float64)


def _values(a: Any, n: int) -> list[float]:
    """An array's ``n`` entries, row-major, as Python floats."""
    if type(a) is np.ndarray and a.dtype is _F64 and a.size == n:  # what records hold: skip the conversion
        return a.ravel().tolist()
    return np.asarray(a, dtype=float).reshape(n).tolist()


def _pose_values(T: Transform) -> tuple[float, ...]:
    """``geometry_msgs/Pose`` fields of ``T``: position (x, y, z), orientation (x, y, z, w)."""
    return (*T.p.tolist(), *_q_xyzw(T.R))


def _split_colon(text: str) -> tuple[str, str]:
    head, sep, tail = text.partition(": ")
    return (head, tail) if sep else (text, "")


# ----------------------------------------------------------------------------- record -> messages


def _enc_imu(r: ImuSample, topic: str | None) -> list[Encoded]:
    stamp = _check_stamp(r.stamp_ns, "ImuSample")
    sec, nanosec = divmod(stamp, NS_PER_S)
    packer, frame = imu_packer(FRAME_BASE)
    data = packer.pack(
        CDR_LE_HEADER,
        sec,
        nanosec,
        len(frame) + 1,
        frame,
        *_q_xyzw(r.R_E_Q_reported),
        *r.attitude_cov.ravel().tolist(),
        *r.gyro_Q_radps.tolist(),
        *r.gyro_cov.ravel().tolist(),
        *r.specific_force_Q_mps2.tolist(),
        *r.accel_cov.ravel().tolist(),
    )
    return [(topic or ROLE_TOPICS["imu"], "sensor_msgs/msg/Imu", stamp, stamp, data)]


_NAVSAT = "sensor_msgs/msg/NavSatFix"


def _enc_gps_fix(r: GpsFix, topic: str | None) -> list[Encoded]:
    stamp = _check_stamp(r.stamp_ns, "GpsFix")
    quad = r.source is GpsSource.QUAD
    frame = FRAME_GPS if quad else FRAME_SHIP_GPS
    sec, nanosec = divmod(stamp, NS_PER_S)
    data = cdr_struct(_NAVSAT, (frame,)).pack(
        CDR_LE_HEADER,
        sec,
        nanosec,
        cdr_string(frame),
        _NAVSAT_STATUS_FIX,
        _NAVSAT_SERVICE_GPS,
        float(r.lat_deg),
        float(r.lon_deg),
        float(r.alt_m),
        *_values(r.cov_enu_m2, 9),
        _COVARIANCE_TYPE_KNOWN,
    )
    default = ROLE_TOPICS["gps" if quad else "ship_gps"]
    return [(topic or default, _NAVSAT, stamp, stamp, data)]


def _enc_gps_vel(r: GpsVelocity, topic: str | None) -> list[Encoded]:
    stamp = _check_stamp(r.stamp_ns, "GpsVelocity")
    msgtype = "geometry_msgs/msg/TwistWithCovarianceStamped"
    sec, nanosec = divmod(stamp, NS_PER_S)
    data = cdr_struct(msgtype, (FRAME_ENU,)).pack(
        CDR_LE_HEADER, sec, nanosec, cdr_string(FRAME_ENU), *_values(r.v_E_mps, 3), *_ZERO3, *_cov6_values(r.cov_m2ps2)
    )
    default = ROLE_TOPICS["gps_vel" if r.source is GpsSource.QUAD else "ship_gps_vel"]
    return [(topic or default, msgtype, stamp, stamp, data)]


_FLUID = "sensor_msgs/msg/FluidPressure"


def _enc_baro(r: BaroPressure, topic: str | None) -> list[Encoded]:
    stamp = _check_stamp(r.stamp_ns, "BaroPressure")
    sec, nanosec = divmod(stamp, NS_PER_S)
    data = cdr_struct(_FLUID, (FRAME_BARO,)).pack(
        CDR_LE_HEADER, sec, nanosec, cdr_string(FRAME_BARO), float(r.pressure_pa), float(r.variance_pa2)
    )
    return [(topic or ROLE_TOPICS["baro"], _FLUID, stamp, stamp, data)]


def _apriltag_detection_values(d: TagDetection) -> list[Any]:
    """``apriltag_msgs/AprilTagDetection`` fields of ``d`` (goodness 0) for :func:`cdr_struct`."""
    return [
        cdr_string(d.family),
        int(d.tag_id),
        int(d.hamming),
        0.0,
        float(d.decision_margin),
        *_values(d.center_px, 2),
        *_values(d.corners_px, 8),
        *_values(d.homography, 9),
    ]


_TAGS = "shipnav_msgs/msg/TagDetectionArray"


def _enc_tags(r: TagDetections, topic: str | None) -> list[Encoded]:
    stamp = _check_stamp(r.stamp_ns, "TagDetections")
    arrival = _check_stamp(r.arrival_ns, "TagDetections arrival")
    n = len(r.detections)
    layout = cdr_struct(_TAGS, (FRAME_CAMERA, *(d.family for d in r.detections)), (n, n, n))
    identity = Transform.identity()
    fields: list[Any] = [CDR_LE_HEADER, *divmod(stamp, NS_PER_S), cdr_string(FRAME_CAMERA), *divmod(arrival, NS_PER_S), n]
    for d in r.detections:
        fields += _apriltag_detection_values(d)
    fields.append(n)
    for d in r.detections:
        fields += _pose_values(d.T_C_M if d.T_C_M is not None else identity)
    fields.append(n)
    fields += [d.T_C_M is not None for d in r.detections]
    return [(topic or ROLE_TOPICS["tag"], _TAGS, stamp, arrival, layout.pack(*fields))]


def _enc_image(r: CameraImage, topic: str | None) -> list[Encoded]:
    stamp = _check_stamp(r.stamp_ns, "CameraImage")
    msgtype = "sensor_msgs/msg/CompressedImage"
    msg = _T[msgtype](header=_header(stamp, FRAME_CAMERA), format=r.format, data=np.frombuffer(r.data, dtype=np.uint8))
    return [(topic or ROLE_TOPICS["image"], msgtype, stamp, stamp, _serialize(msg, msgtype))]


def _enc_camera_info(r: CameraInfo, topic: str | None) -> list[Encoded]:
    stamp = _check_stamp(r.stamp_ns, "CameraInfo")
    msgtype = "sensor_msgs/msg/CameraInfo"
    K = np.asarray(r.K, dtype=float).reshape(3, 3)
    msg = _T[msgtype](
        header=_header(stamp, FRAME_CAMERA),
        height=int(r.height),
        width=int(r.width),
        distortion_model=r.distortion_model,
        d=np.array(r.D, dtype=np.float64).ravel(),
        k=K.reshape(9).copy(),
        r=np.eye(3).reshape(9),
        p=np.hstack([K, np.zeros((3, 1))]).reshape(12),
        binning_x=0,
        binning_y=0,
        roi=_T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False),
    )
    return [(topic or ROLE_TOPICS["camera_info"], msgtype, stamp, stamp, _serialize(msg, msgtype))]


def _enc_target(r: TargetPosition, topic: str | None) -> list[Encoded]:
    """``geometry_msgs/PoseWithCovarianceStamped`` (frame ``enu``, the position relative to the vehicle;
    the orientation is not measured: identity, with variance -1 as REP 145 marks what is not given)."""
    stamp = _check_stamp(r.stamp_ns, "TargetPosition")
    msgtype = "geometry_msgs/msg/PoseWithCovarianceStamped"
    cov = np.zeros((6, 6))
    cov[:3, :3] = np.asarray(r.cov_m2, dtype=float).reshape(3, 3)
    cov[3, 3] = cov[4, 4] = cov[5, 5] = -1.0
    T = _T
    pose = T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](*np.asarray(r.p_rel_E_m, dtype=float)),
        orientation=T["geometry_msgs/msg/Quaternion"](0.0, 0.0, 0.0, 1.0),
    )
    msg = T[msgtype](header=_header(stamp, FRAME_ENU), pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=cov.ravel()))
    return [(topic or ROLE_TOPICS["target"], msgtype, stamp, stamp, _serialize(msg, msgtype))]


def _enc_target_bearing(r: TargetBearing, topic: str | None) -> list[Encoded]:
    stamp = _check_stamp(r.stamp_ns, "TargetBearing")
    msgtype = "geometry_msgs/msg/Vector3Stamped"
    sec, nanosec = divmod(stamp, NS_PER_S)
    data = cdr_struct(msgtype, (FRAME_BASE,)).pack(CDR_LE_HEADER, sec, nanosec, cdr_string(FRAME_BASE), *_values(r.u_Q, 3))
    return [(topic or ROLE_TOPICS["target_bearing"], msgtype, stamp, stamp, data)]


_ODOM = "nav_msgs/msg/Odometry"


def _odometry(
    stamp: int,
    child: str,
    T_E_X: Transform,
    v_X: np.ndarray,
    omega_X: np.ndarray,
    pose_cov: np.ndarray | None = None,
    twist_cov: np.ndarray | None = None,
) -> bytes:
    """CDR of a nav_msgs/Odometry enu -> child: pose ``T_E_X``; twist in the child frame, as ROS defines it."""
    sec, nanosec = divmod(stamp, NS_PER_S)
    return cdr_struct(_ODOM, (FRAME_ENU, child)).pack(
        CDR_LE_HEADER,
        sec,
        nanosec,
        cdr_string(FRAME_ENU),
        cdr_string(child),
        *_pose_values(T_E_X),
        *(_ZERO36 if pose_cov is None else _cov6_values(pose_cov)),
        *_values(v_X, 3),
        *_values(omega_X, 3),
        *(_ZERO36 if twist_cov is None else _cov6_values(twist_cov)),
    )


_TF = "tf2_msgs/msg/TFMessage"


def _tf_message(stamp: int, parent: str, child: str, T_parent_child: Transform) -> bytes:
    """CDR of a tf2_msgs/TFMessage holding the one transform ``parent -> child``."""
    sec, nanosec = divmod(stamp, NS_PER_S)
    return cdr_struct(_TF, (parent, child), (1,)).pack(
        CDR_LE_HEADER, 1, sec, nanosec, cdr_string(parent), cdr_string(child), *_pose_values(T_parent_child)
    )


def _enc_quad_truth(r: QuadTruth, topic: str | None) -> list[Encoded]:
    stamp = _check_stamp(r.stamp_ns, "QuadTruth")
    R_E_Q = r.T_E_Q.R
    odom = _odometry(stamp, FRAME_BASE, r.T_E_Q, R_E_Q.T @ r.v_E_Q, r.omega_Q_radps)
    tf = _tf_message(stamp, FRAME_ENU, FRAME_BASE, r.T_E_Q)
    return [(topic or ROLE_TOPICS["quad_truth"], _ODOM, stamp, stamp, odom), ("/tf", _TF, stamp, stamp, tf)]


def _enc_ship_truth(r: ShipTruth, topic: str | None) -> list[Encoded]:
    stamp = _check_stamp(r.stamp_ns, "ShipTruth")
    odom = _odometry(stamp, FRAME_PAD, r.T_E_M, r.T_E_M.R.T @ r.v_E_M, r.omega_M_radps)
    tf = _tf_message(stamp, FRAME_ENU, FRAME_PAD, r.T_E_M)
    return [(topic or ROLE_TOPICS["ship_truth"], _ODOM, stamp, stamp, odom), ("/tf", _TF, stamp, stamp, tf)]


def _enc_wind(r: WindTruth, topic: str | None) -> list[Encoded]:
    stamp = _check_stamp(r.stamp_ns, "WindTruth")
    msgtype = "geometry_msgs/msg/Vector3Stamped"
    sec, nanosec = divmod(stamp, NS_PER_S)
    data = cdr_struct(msgtype, (FRAME_ENU,)).pack(CDR_LE_HEADER, sec, nanosec, cdr_string(FRAME_ENU), *_values(r.wind_E_mps, 3))
    return [(topic or ROLE_TOPICS["wind_truth"], msgtype, stamp, stamp, data)]


def _enc_biases(r: SensorBiasTruth, topic: str | None) -> list[Encoded]:
    stamp = _check_stamp(r.stamp_ns, "SensorBiasTruth")
    msgtype = "shipnav_msgs/msg/SensorBiases"
    sec, nanosec = divmod(stamp, NS_PER_S)
    data = cdr_struct(msgtype, ("",)).pack(
        CDR_LE_HEADER,
        sec,
        nanosec,
        cdr_string(""),
        float(r.heading_bias_rad),
        *_values(r.gps_bias_quad_E_m, 3),
        *_values(r.gps_bias_ship_E_m, 3),
        *_values(r.gyro_bias_Q_radps, 3),
        *_values(r.accel_bias_Q_mps2, 3),
    )
    return [(topic or ROLE_TOPICS["bias_truth"], msgtype, stamp, stamp, data)]


def _enc_estimate(r: NavEstimate, topic: str | None) -> list[Encoded]:
    """``/estimate/nav`` (exact) plus the standard views.

    Views: ``/estimate/quad`` (Odometry enu -> base_link; the estimate has yaw only, so
    the orientation is ``Rz(yaw)`` and the twist is ``Rz(yaw)^T v_E_Q``),
    ``/estimate/ship`` (Odometry enu -> pad, ``R_E_M = Rz(yaw) R_Qp_M``), and, while
    ``relative_valid``, ``/estimate/relative`` (PoseWithCovarianceStamped in ``bfi``:
    the pad pose ``(p_Qp_M, R_Qp_M)``), and, while the wind is estimated (its variance below
    ``UNKNOWN_WIND_VAR / 10``), ``/estimate/wind`` (TwistWithCovarianceStamped in ``enu``: linear =
    the wind, its covariance in the linear block). Covariances: position blocks in the pose
    covariance, velocity blocks rotated into the child frame in the twist covariance.
    """
    stamp = _check_stamp(r.stamp_ns, "NavEstimate")
    msgtype = "shipnav_msgs/msg/NavEstimate"
    sec, nanosec = divmod(stamp, NS_PER_S)
    data = cdr_struct(msgtype, (FRAME_ENU,)).pack(
        CDR_LE_HEADER,
        sec,
        nanosec,
        cdr_string(FRAME_ENU),
        *_values(r.p_E_Q, 3),
        *_values(r.v_E_Q, 3),
        float(r.yaw_rad),
        *_values(r.p_E_S, 3),
        *_values(r.v_E_S, 3),
        *_values(r.p_Qp_M, 3),
        *_values(r.v_Qp_M, 3),
        *_values(r.R_Qp_M, 9),
        bool(r.relative_valid),
        bool(r.inertial_valid),
        float(r.heading_bias_rad),
        float(r.heading_bias_var_rad2),
        *_values(r.gps_bias_quad_E_m, 3),
        *_values(r.gps_bias_ship_E_m, 3),
        *_values(r.cov_quad, 36),
        *_values(r.cov_ship, 36),
        *_values(r.cov_relative, 36),
        *_values(r.wind_E_mps, 3),
        *_values(r.cov_wind, 9),
        bool(r.deck_model),
        float(r.v_deck_mps),
        float(r.a_deck_mps2),
        *_values(r.omega_Qp_M, 3),
        *_values(r.alpha_Qp_M, 3),
        *_values(r.cov_deck, 9),
    )
    out: list[Encoded] = [(topic or ROLE_TOPICS["estimate"], msgtype, stamp, stamp, data)]
    R_E_Qp = rot_z(float(r.yaw_rad))
    cov_quad = np.asarray(r.cov_quad, dtype=float).reshape(6, 6)
    quad = _odometry(
        stamp,
        FRAME_BASE,
        Transform(R_E_Qp, np.asarray(r.p_E_Q, dtype=float)),
        R_E_Qp.T @ r.v_E_Q,
        np.zeros(3),
        pose_cov=cov_quad[:3, :3],
        twist_cov=R_E_Qp.T @ cov_quad[3:, 3:] @ R_E_Qp,
    )
    R_Qp_M = np.asarray(r.R_Qp_M, dtype=float).reshape(3, 3)
    R_E_M = R_E_Qp @ R_Qp_M
    cov_ship = np.asarray(r.cov_ship, dtype=float).reshape(6, 6)
    ship = _odometry(
        stamp,
        FRAME_PAD,
        Transform(R_E_M, np.asarray(r.p_E_S, dtype=float)),
        R_E_M.T @ r.v_E_S,
        np.zeros(3),
        pose_cov=cov_ship[:3, :3],
        twist_cov=R_E_M.T @ cov_ship[3:, 3:] @ R_E_M,
    )
    out.append(("/estimate/quad", _ODOM, stamp, stamp, quad))
    out.append(("/estimate/ship", _ODOM, stamp, stamp, ship))
    if r.relative_valid:
        rel_type = "geometry_msgs/msg/PoseWithCovarianceStamped"
        cov_rel = np.asarray(r.cov_relative, dtype=float).reshape(6, 6)
        rel = cdr_struct(rel_type, (FRAME_BFI,)).pack(
            CDR_LE_HEADER,
            sec,
            nanosec,
            cdr_string(FRAME_BFI),
            *_pose_values(Transform(R_Qp_M, np.asarray(r.p_Qp_M, dtype=float))),
            *_cov6_values(cov_rel[:3, :3]),
        )
        out.append(("/estimate/relative", rel_type, stamp, stamp, rel))
    cov_wind = np.asarray(r.cov_wind, dtype=float).reshape(3, 3)
    if max(cov_wind[0, 0], cov_wind[1, 1]) < UNKNOWN_WIND_VAR / 10.0:
        wind_type = "geometry_msgs/msg/TwistWithCovarianceStamped"
        wind = cdr_struct(wind_type, (FRAME_ENU,)).pack(
            CDR_LE_HEADER, sec, nanosec, cdr_string(FRAME_ENU), *_values(r.wind_E_mps, 3), *_ZERO3, *_cov6_values(cov_wind)
        )
        out.append(("/estimate/wind", wind_type, stamp, stamp, wind))
    return out


def _enc_attitude_cmd(r: AttitudeCommand, topic: str | None) -> list[Encoded]:
    stamp = _check_stamp(r.stamp_ns, "AttitudeCommand")
    msgtype = "shipnav_msgs/msg/AttitudeCommand"
    sec, nanosec = divmod(stamp, NS_PER_S)
    data = cdr_struct(msgtype, (FRAME_BASE,)).pack(
        CDR_LE_HEADER,
        sec,
        nanosec,
        cdr_string(FRAME_BASE),
        float(r.roll_rad),
        float(r.pitch_rad),
        float(r.yaw_rate_radps),
        float(r.thrust_N),
    )
    return [(topic or ROLE_TOPICS["attitude_cmd"], msgtype, stamp, stamp, data)]


def _enc_phase(r: MissionPhase, topic: str | None) -> list[Encoded]:
    stamp = _check_stamp(r.stamp_ns, "MissionPhase")
    msgtype = "std_msgs/msg/String"
    text = f"{r.phase.value}: {r.detail}" if r.detail else r.phase.value
    return [(topic or ROLE_TOPICS["phase"], msgtype, stamp, stamp, _serialize(_T[msgtype](data=text), msgtype))]


def _enc_event(r: EstimatorEvent, topic: str | None) -> list[Encoded]:
    stamp = _check_stamp(r.stamp_ns, "EstimatorEvent")
    if ": " in r.kind or not r.kind:
        raise LogError(f"EstimatorEvent: kind must be a non-empty word without ': ', got {r.kind!r}")
    msgtype = "rcl_interfaces/msg/Log"
    msg = _T[msgtype](
        stamp=_time(stamp),
        level=_LOG_INFO,
        name=r.source,
        msg=f"{r.kind}: {r.detail}" if r.detail else r.kind,
        file="",
        function="",
        line=0,
    )
    return [(topic or ROLE_TOPICS["events"], msgtype, stamp, stamp, _serialize(msg, msgtype))]


_ENCODERS: dict[type, Callable[[Any, str | None], list[Encoded]]] = {
    ImuSample: _enc_imu,
    GpsFix: _enc_gps_fix,
    GpsVelocity: _enc_gps_vel,
    BaroPressure: _enc_baro,
    TagDetections: _enc_tags,
    CameraImage: _enc_image,
    CameraInfo: _enc_camera_info,
    TargetPosition: _enc_target,
    TargetBearing: _enc_target_bearing,
    QuadTruth: _enc_quad_truth,
    ShipTruth: _enc_ship_truth,
    WindTruth: _enc_wind,
    SensorBiasTruth: _enc_biases,
    NavEstimate: _enc_estimate,
    AttitudeCommand: _enc_attitude_cmd,
    MissionPhase: _enc_phase,
    EstimatorEvent: _enc_event,
}


def encode_record(record: Record, topic: str | None = None) -> list[Encoded]:
    """The messages that log ``record``: its own topic (``topic`` overrides the default) and any derived views."""
    encoder = _ENCODERS.get(type(record))
    if encoder is None:
        raise LogError(f"cannot log a {type(record).__name__}: not a shipnav record type")
    return encoder(record, topic)


def encode_static_tf(stamp_ns: int, T_Q_C: Transform) -> Encoded:
    """``/tf_static``: the camera mounting ``base_link -> camera``."""
    stamp = _check_stamp(stamp_ns, "static tf")
    return ("/tf_static", _TF, stamp, stamp, _tf_message(stamp, FRAME_BASE, FRAME_CAMERA, T_Q_C))


# ----------------------------------------------------------------------------- messages -> record


def _arr(a: Any, shape: tuple[int, ...]) -> np.ndarray:
    return np.array(a, dtype=float).reshape(shape)


def _dec_imu(m: Any, log_ns: int, pub_ns: int) -> ImuSample:
    return ImuSample(
        stamp_ns=ns_from_time(m.header.stamp),
        gyro_Q_radps=_xyz(m.angular_velocity),
        specific_force_Q_mps2=_xyz(m.linear_acceleration),
        R_E_Q_reported=_R(m.orientation),
        gyro_cov=_arr(m.angular_velocity_covariance, (3, 3)),
        accel_cov=_arr(m.linear_acceleration_covariance, (3, 3)),
        attitude_cov=_arr(m.orientation_covariance, (3, 3)),
    )


_HEADER_HEAD = struct.Struct("<iII")  # sec, nanosec, frame_id length (with NUL), after the 4-byte encapsulation


def decode_imu_cdr(data: bytes) -> ImuSample | None:
    """Fast path of :func:`decode_message` for a little-endian CDR ``sensor_msgs/msg/Imu`` (None if big-endian).

    Same result as deserialising and decoding (to ~1e-16 in the rotation); the caller
    must know the message uses the standard Imu definition.
    """
    if data[1] != 1:
        return None
    sec, nanosec, n = _HEADER_HEAD.unpack_from(data, 4)
    v = imu_unpacker(n - 1).unpack_from(data)
    x, y, z, w = v[0:4]
    s = 2.0 / (x * x + y * y + z * z + w * w)
    a = np.array(v[4:])
    R = np.array(
        [
            [1.0 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)],
            [s * (x * y + w * z), 1.0 - s * (x * x + z * z), s * (y * z - w * x)],
            [s * (x * z - w * y), s * (y * z + w * x), 1.0 - s * (x * x + y * y)],
        ]
    )
    return ImuSample(
        stamp_ns=sec * NS_PER_S + nanosec,
        gyro_Q_radps=a[9:12],
        specific_force_Q_mps2=a[21:24],
        R_E_Q_reported=R,
        gyro_cov=a[12:21].reshape(3, 3),
        accel_cov=a[24:33].reshape(3, 3),
        attitude_cov=a[0:9].reshape(3, 3),
    )


def _dec_gps_fix(source: GpsSource) -> Callable[[Any, int, int], GpsFix]:
    def dec(m: Any, log_ns: int, pub_ns: int) -> GpsFix:
        return GpsFix(
            stamp_ns=ns_from_time(m.header.stamp),
            source=source,
            lat_deg=float(m.latitude),
            lon_deg=float(m.longitude),
            alt_m=float(m.altitude),
            cov_enu_m2=_arr(m.position_covariance, (3, 3)),
        )

    return dec


def _dec_gps_vel(source: GpsSource) -> Callable[[Any, int, int], GpsVelocity]:
    def dec(m: Any, log_ns: int, pub_ns: int) -> GpsVelocity:
        if not hasattr(m.twist, "covariance"):  # geometry_msgs/TwistStamped (MAVROS raw/gps_vel, ENU): no covariance
            return GpsVelocity(stamp_ns=ns_from_time(m.header.stamp), source=source, v_E_mps=_xyz(m.twist.linear))
        cov = _arr(m.twist.covariance, (6, 6))
        stamp = ns_from_time(m.header.stamp)
        return GpsVelocity(stamp_ns=stamp, source=source, v_E_mps=_xyz(m.twist.twist.linear), cov_m2ps2=cov[:3, :3].copy())

    return dec


def _dec_baro(m: Any, log_ns: int, pub_ns: int) -> BaroPressure:
    return BaroPressure(stamp_ns=ns_from_time(m.header.stamp), pressure_pa=float(m.fluid_pressure), variance_pa2=float(m.variance))


def _points(value: Any, n: int) -> np.ndarray:
    """apriltag_msgs points: ``Point`` messages (x, y), or a flat float64 array (older apriltag_msgs)."""
    if isinstance(value, np.ndarray):
        return value.astype(float).reshape(n, 2)
    if hasattr(value, "x"):
        value = [value]
    return np.array([[p.x, p.y] for p in value], dtype=float).reshape(n, 2)


def _tag_detection(d: Any, T_C_M: Transform | None) -> TagDetection:
    return TagDetection(
        family=str(d.family),
        tag_id=int(d.id),
        corners_px=_points(d.corners, 4),
        decision_margin=float(d.decision_margin),
        hamming=int(d.hamming),
        T_C_M=T_C_M,
        center_px=_points(d.centre, 1).reshape(2),
        homography=_arr(d.homography, (3, 3)),
    )


def _dec_tags(m: Any, log_ns: int, pub_ns: int) -> TagDetections:
    stamp = ns_from_time(m.header.stamp)
    if hasattr(m, "has_pose"):  # shipnav_msgs/TagDetectionArray
        dets = tuple(
            _tag_detection(d, _transform_of(p) if bool(h) else None) for d, p, h in zip(m.detections, m.poses, m.has_pose, strict=True)
        )
        return TagDetections(stamp_ns=stamp, arrival_ns=ns_from_time(m.arrival), detections=dets)
    # apriltag_msgs/AprilTagDetectionArray: no pose; it arrived when the recorder logged it.
    return TagDetections(stamp_ns=stamp, arrival_ns=log_ns, detections=tuple(_tag_detection(d, None) for d in m.detections))


def _dec_image(m: Any, log_ns: int, pub_ns: int) -> CameraImage:
    return CameraImage(stamp_ns=ns_from_time(m.header.stamp), format=str(m.format), data=bytes(np.asarray(m.data, dtype=np.uint8)))


def _dec_camera_info(m: Any, log_ns: int, pub_ns: int) -> CameraInfo:
    return CameraInfo(
        stamp_ns=ns_from_time(m.header.stamp),
        width=int(m.width),
        height=int(m.height),
        K=_arr(m.k, (3, 3)),
        D=np.array(m.d, dtype=float),
        distortion_model=str(m.distortion_model),
    )


def _dec_target(m: Any, log_ns: int, pub_ns: int) -> TargetPosition:
    """A PointStamped (no covariance: NaN) or a PoseWithCovarianceStamped (its position block) of the target relative to the vehicle."""
    if hasattr(m, "point"):
        return TargetPosition(ns_from_time(m.header.stamp), _xyz(m.point), np.diag([math.nan] * 3))
    return TargetPosition(ns_from_time(m.header.stamp), _xyz(m.pose.pose.position), _arr(m.pose.covariance, (6, 6))[:3, :3].copy())


def _dec_target_bearing(m: Any, log_ns: int, pub_ns: int) -> TargetBearing:
    u = _xyz(m.vector)
    norm = float(np.linalg.norm(u))
    return TargetBearing(ns_from_time(m.header.stamp), u / norm if norm > 0.0 else u)


def _dec_quad_truth(m: Any, log_ns: int, pub_ns: int) -> QuadTruth:
    T_E_Q = _transform_of(m.pose.pose)
    return QuadTruth(
        stamp_ns=ns_from_time(m.header.stamp),
        T_E_Q=T_E_Q,
        v_E_Q=T_E_Q.R @ _xyz(m.twist.twist.linear),
        omega_Q_radps=_xyz(m.twist.twist.angular),
    )


def _dec_ship_truth(m: Any, log_ns: int, pub_ns: int) -> ShipTruth:
    T_E_M = _transform_of(m.pose.pose)
    return ShipTruth(
        stamp_ns=ns_from_time(m.header.stamp),
        T_E_M=T_E_M,
        v_E_M=T_E_M.R @ _xyz(m.twist.twist.linear),
        omega_M_radps=_xyz(m.twist.twist.angular),
    )


def _dec_wind(m: Any, log_ns: int, pub_ns: int) -> WindTruth:
    return WindTruth(stamp_ns=ns_from_time(m.header.stamp), wind_E_mps=_xyz(m.vector))


def _dec_biases(m: Any, log_ns: int, pub_ns: int) -> SensorBiasTruth:
    return SensorBiasTruth(
        stamp_ns=ns_from_time(m.header.stamp),
        heading_bias_rad=float(m.heading_bias_rad),
        gps_bias_quad_E_m=_xyz(m.gps_bias_quad_enu_m),
        gps_bias_ship_E_m=_xyz(m.gps_bias_ship_enu_m),
        gyro_bias_Q_radps=_xyz(m.gyro_bias_radps),
        accel_bias_Q_mps2=_xyz(m.accel_bias_mps2),
    )


def _dec_estimate(m: Any, log_ns: int, pub_ns: int) -> NavEstimate:
    return NavEstimate(
        stamp_ns=ns_from_time(m.header.stamp),
        p_E_Q=_xyz(m.quad_position_enu_m),
        v_E_Q=_xyz(m.quad_velocity_enu_mps),
        yaw_rad=float(m.yaw_rad),
        p_E_S=_xyz(m.ship_position_enu_m),
        v_E_S=_xyz(m.ship_velocity_enu_mps),
        p_Qp_M=_xyz(m.pad_position_bfi_m),
        v_Qp_M=_xyz(m.pad_velocity_bfi_mps),
        relative_valid=bool(m.relative_valid),
        heading_bias_rad=float(m.heading_bias_rad),
        gps_bias_quad_E_m=_xyz(m.gps_bias_quad_enu_m),
        gps_bias_ship_E_m=_xyz(m.gps_bias_ship_enu_m),
        cov_quad=_arr(m.cov_quad, (6, 6)),
        cov_ship=_arr(m.cov_ship, (6, 6)),
        cov_relative=_arr(m.cov_relative, (6, 6)),
        heading_bias_var_rad2=float(m.heading_bias_var_rad2),
        R_Qp_M=_arr(m.pad_rotation_bfi, (3, 3)),
        inertial_valid=bool(m.inertial_valid),
        **_wind_fields(m),
        **_deck_fields(m),
    )


def _wind_fields(m: Any) -> dict[str, np.ndarray]:
    """The wind of a NavEstimate message; a log written before the message had it gives the defaults (not estimated)."""
    if not hasattr(m, "wind_enu_mps"):
        return {}
    return {"wind_E_mps": _xyz(m.wind_enu_mps), "cov_wind": _arr(m.cov_wind, (3, 3))}


def _deck_fields(m: Any) -> dict[str, Any]:
    """The deck fields of a NavEstimate message; none in a log written before they existed (the record's defaults)."""
    if not hasattr(m, "deck_model"):
        return {}
    return {
        "deck_model": bool(m.deck_model),
        "v_deck_mps": float(m.deck_vertical_velocity_mps),
        "a_deck_mps2": float(m.deck_vertical_acceleration_mps2),
        "omega_Qp_M": _xyz(m.pad_angular_velocity_bfi_radps),
        "alpha_Qp_M": _xyz(m.pad_angular_acceleration_bfi_radps2),
        "cov_deck": _arr(m.cov_deck, (3, 3)),
    }


def _dec_attitude_cmd(m: Any, log_ns: int, pub_ns: int) -> AttitudeCommand:
    return AttitudeCommand(
        stamp_ns=ns_from_time(m.header.stamp),
        roll_rad=float(m.roll_rad),
        pitch_rad=float(m.pitch_rad),
        yaw_rate_radps=float(m.yaw_rate_radps),
        thrust_N=float(m.thrust_n),
    )


_PHASES = {p.value: p for p in Phase}


def _dec_phase(m: Any, log_ns: int, pub_ns: int) -> MissionPhase:
    name, detail = _split_colon(str(m.data))
    phase = _PHASES.get(name)
    if phase is None:
        raise LogError(f"unknown mission phase {name!r}; expected one of {', '.join(_PHASES)}")
    return MissionPhase(stamp_ns=log_ns, phase=phase, detail=detail)


def _dec_event(m: Any, log_ns: int, pub_ns: int) -> EstimatorEvent:
    kind, detail = _split_colon(str(m.msg))
    return EstimatorEvent(stamp_ns=ns_from_time(m.stamp), source=str(m.name), kind=kind, detail=detail)


# px4_msgs (PX4's uXRCE-DDS bridge, /fmu/out/...): no header; a message is stamped at its log time. NED/FRD
# become ENU/FLU through shipnav.frames only.
_NO_ATTITUDE = np.full((3, 3), np.nan)


def _dec_px4_imu(m: Any, log_ns: int, pub_ns: int) -> ImuSample:
    """``px4_msgs/SensorCombined``: rates and specific force in FLU; the attitude comes from the ``attitude`` role."""
    return ImuSample(
        stamp_ns=log_ns,
        gyro_Q_radps=flu_from_frd(np.asarray(m.gyro_rad, dtype=float)),
        specific_force_Q_mps2=flu_from_frd(np.asarray(m.accelerometer_m_s2, dtype=float)),
        R_E_Q_reported=_NO_ATTITUDE,
    )


def _px4_latlonalt(m: Any) -> tuple[float, float, float]:
    if hasattr(m, "latitude_deg"):  # px4_msgs since PX4 1.15
        return float(m.latitude_deg), float(m.longitude_deg), float(m.altitude_msl_m)
    return float(m.lat) * 1e-7, float(m.lon) * 1e-7, float(m.alt) * 1e-3  # int32 1e-7 deg, mm


def _dec_px4_gps(source: GpsSource) -> Callable[[Any, int, int], GpsFix]:
    def dec(m: Any, log_ns: int, pub_ns: int) -> GpsFix:
        lat, lon, alt = _px4_latlonalt(m)
        eph, epv = float(m.eph), float(m.epv)
        return GpsFix(stamp_ns=log_ns, source=source, lat_deg=lat, lon_deg=lon, alt_m=alt, cov_enu_m2=np.diag([eph**2, eph**2, epv**2]))

    return dec


def _dec_px4_baro(m: Any, log_ns: int, pub_ns: int) -> BaroPressure:
    """``px4_msgs/VehicleAirData`` (``baro_pressure_pa``) or ``px4_msgs/SensorBaro`` (``pressure``), Pa; variance unknown (0)."""
    pressure = m.baro_pressure_pa if hasattr(m, "baro_pressure_pa") else m.pressure
    return BaroPressure(stamp_ns=log_ns, pressure_pa=float(pressure))


def attitude_of(msgtype: str, m: Any) -> np.ndarray | None:
    """``R_E_Q`` from a message of the ``attitude`` role; None where it holds no orientation (REP 145)."""
    if msgtype == "px4_msgs/msg/VehicleAttitude":
        w, x, y, z = (float(v) for v in m.q)
        return R_enu_flu_from_ned_frd(R_from_q_wxyz(np.array([w, x, y, z])))
    if msgtype == "sensor_msgs/msg/Imu":
        return None if float(m.orientation_covariance[0]) == -1.0 else _R(m.orientation)
    if msgtype == "nav_msgs/msg/Odometry":
        return _R(m.pose.pose.orientation)
    return _R(m.quaternion)  # geometry_msgs/QuaternionStamped


def decode_role(role: str, msgtype: str, msg: Any, log_time_ns: int, publish_time_ns: int) -> Record:
    """:func:`decode_message` for any type the role takes (:data:`ROLE_TYPES`), px4_msgs included."""
    if msgtype.startswith("px4_msgs/"):
        if role == "imu":
            return _dec_px4_imu(msg, log_time_ns, publish_time_ns)
        if role in ("gps", "ship_gps"):
            return _dec_px4_gps(GpsSource.QUAD if role == "gps" else GpsSource.SHIP)(msg, log_time_ns, publish_time_ns)
        if role == "baro":
            return _dec_px4_baro(msg, log_time_ns, publish_time_ns)
    return _DECODERS[role](msg, log_time_ns, publish_time_ns)


_DECODERS: dict[str, Callable[[Any, int, int], Record]] = {
    "imu": _dec_imu,
    "gps": _dec_gps_fix(GpsSource.QUAD),
    "ship_gps": _dec_gps_fix(GpsSource.SHIP),
    "gps_vel": _dec_gps_vel(GpsSource.QUAD),
    "ship_gps_vel": _dec_gps_vel(GpsSource.SHIP),
    "baro": _dec_baro,
    "tag": _dec_tags,
    "image": _dec_image,
    "camera_info": _dec_camera_info,
    "target": _dec_target,
    "target_bearing": _dec_target_bearing,
    "quad_truth": _dec_quad_truth,
    "ship_truth": _dec_ship_truth,
    "wind_truth": _dec_wind,
    "bias_truth": _dec_biases,
    "estimate": _dec_estimate,
    "attitude_cmd": _dec_attitude_cmd,
    "phase": _dec_phase,
    "events": _dec_event,
}


def resolve_roles(
    present: dict[str, str], topics: Any = None, topic_map: dict[str, str] | None = None, where: str = "log"
) -> dict[str, str]:
    """``{topic: role}`` of the roles to read, from :data:`ROLE_TOPICS` with ``topic_map`` (role -> topic) on top.

    ``present`` maps the log's topics to their types; ``topics`` (names) restricts the
    result. A mapped topic of a type the role does not take is a :class:`LogError` naming
    ``where``, the topic, its type and the types expected.
    """
    roles = dict(ROLE_TOPICS)
    for role, topic in (topic_map or {}).items():
        if role not in roles:
            raise LogError(f"topic_map: unknown role {role!r}; known roles: {', '.join(ROLE_TOPICS)}")
        roles[role] = topic
    by_topic = {topic: role for role, topic in roles.items()}
    wanted = set(by_topic) if topics is None else set(topics) & set(by_topic)
    out = {}
    wanted.discard(roles["attitude"])  # read beside the IMU (io.real_sensors), not a record of its own
    for topic in sorted(wanted & set(present)):
        accepted = ROLE_TYPES[by_topic[topic]]
        if present[topic] not in accepted:
            raise LogError(f"{where}: topic {topic} ({by_topic[topic]}) has type {present[topic]}, expected {' or '.join(accepted)}")
        out[topic] = by_topic[topic]
    return out


def decode_message(role: str, msg: Any, log_time_ns: int, publish_time_ns: int) -> Record:
    """The record of a deserialised message on the topic of ``role`` (see :data:`ROLE_TOPICS`).

    The record's ``stamp_ns`` is the message's header stamp (``std_msgs/String`` has
    none: its log time is used).
    """
    return _DECODERS[role](msg, log_time_ns, publish_time_ns)
