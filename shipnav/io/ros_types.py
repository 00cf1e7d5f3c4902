"""ROS 2 message types of shipnav logs: the custom definitions and the typestore.

Standard messages come from rosbags' ROS 2 Humble store. Two packages are added:

- ``apriltag_msgs`` (christianrauch/apriltag_msgs, ROS 2): ``Point``,
  ``AprilTagDetection``, ``AprilTagDetectionArray``, as published by apriltag_ros;
- ``shipnav_msgs``: only where no standard message fits: ``TagDetectionArray`` (apriltag
  detections plus their camera-frame poses ``T_C_M`` and arrival time), ``NavEstimate``
  (the estimator's full state: heading bias, GPS biases, BFI relative state),
  ``SensorBiases`` (truth biases) and ``AttitudeCommand``.

Schemas are written as rosbag2 writes them (``ros2msg``: the type's own definition
followed by every dependency, each after a line of 80 ``=`` and ``MSG: pkg/Name``),
see :func:`schema_text`.
"""

from __future__ import annotations

import functools

from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

__all__ = ["CUSTOM_DEFINITIONS", "schema_text", "types_from_definition", "typestore"]

#: msgtype -> ``.msg`` text of the types shipnav adds to the ROS 2 Humble store.
CUSTOM_DEFINITIONS: dict[str, str] = {
    "apriltag_msgs/msg/Point": """\
float64 x
float64 y
""",
    "apriltag_msgs/msg/AprilTagDetection": """\
string family
int32 id
int32 hamming
float32 goodness
float32 decision_margin
apriltag_msgs/Point centre
apriltag_msgs/Point[4] corners
float64[9] homography
""",
    "apriltag_msgs/msg/AprilTagDetectionArray": """\
std_msgs/Header header
apriltag_msgs/AprilTagDetection[] detections
""",
    "shipnav_msgs/msg/TagDetectionArray": """\
# AprilTag detections of one camera frame.
# header.stamp: exposure time; header.frame_id: the camera frame.
std_msgs/Header header
# When the detections reached the estimator (>= header.stamp).
builtin_interfaces/Time arrival
apriltag_msgs/AprilTagDetection[] detections
# poses[i]: T_C_M of detections[i] (tag frame in the camera frame), valid if has_pose[i].
geometry_msgs/Pose[] poses
bool[] has_pose
""",
    "shipnav_msgs/msg/NavEstimate": """\
# The estimator's state (shipnav.records.NavEstimate), header.frame_id "enu".
std_msgs/Header header
geometry_msgs/Vector3 quad_position_enu_m
geometry_msgs/Vector3 quad_velocity_enu_mps
# Estimated true yaw (reported yaw minus heading bias).
float64 yaw_rad
geometry_msgs/Vector3 ship_position_enu_m
geometry_msgs/Vector3 ship_velocity_enu_mps
# Pad position and velocity in the body-fixed inertial frame (BFI, the paper's Q').
geometry_msgs/Vector3 pad_position_bfi_m
geometry_msgs/Vector3 pad_velocity_bfi_mps
# Pad attitude R_Qp_M, row-major 3x3.
float64[9] pad_rotation_bfi
bool relative_valid
bool inertial_valid
float64 heading_bias_rad
float64 heading_bias_var_rad2
geometry_msgs/Vector3 gps_bias_quad_enu_m
geometry_msgs/Vector3 gps_bias_ship_enu_m
# Row-major 6x6 covariances, position then velocity.
float64[36] cov_quad
float64[36] cov_ship
float64[36] cov_relative
# Estimated wind (air velocity) in enu and its row-major 3x3 covariance (diagonal 1e6: not estimated).
geometry_msgs/Vector3 wind_enu_mps
float64[9] cov_wind
# The deck's motion from the estimator's deck model (deck_model false: not estimated, all zero).
bool deck_model
# The pad's vertical velocity (up) and its vertical acceleration as the deck model predicts it.
float64 deck_vertical_velocity_mps
float64 deck_vertical_acceleration_mps2
# The pad's angular velocity and angular acceleration resolved in the BFI.
geometry_msgs/Vector3 pad_angular_velocity_bfi_radps
geometry_msgs/Vector3 pad_angular_acceleration_bfi_radps2
# Row-major 3x3 covariance of [deck_vertical_velocity_mps, pad_angular_velocity_bfi_radps x, y].
float64[9] cov_deck
""",
    "shipnav_msgs/msg/SensorBiases": """\
# True sensor biases (simulation ground truth).
std_msgs/Header header
float64 heading_bias_rad
geometry_msgs/Vector3 gps_bias_quad_enu_m
geometry_msgs/Vector3 gps_bias_ship_enu_m
geometry_msgs/Vector3 gyro_bias_radps
geometry_msgs/Vector3 accel_bias_mps2
""",
    "shipnav_msgs/msg/AttitudeCommand": """\
# Attitude and collective thrust command to the inner loop, header.frame_id "base_link".
std_msgs/Header header
float64 roll_rad
float64 pitch_rad
float64 yaw_rate_radps
float64 thrust_n
""",
}


@functools.cache
def typestore() -> Typestore:
    """ROS 2 Humble types plus :data:`CUSTOM_DEFINITIONS` (built once, shared)."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    types: dict = {}
    for msgtype, text in CUSTOM_DEFINITIONS.items():
        types.update(get_types_from_msg(text, msgtype))
    store.register(types)
    return store


@functools.cache
def schema_text(msgtype: str) -> str:
    """The ``ros2msg`` schema of ``msgtype``: its definition, then each dependency (rosbag2's layout)."""
    text, _ = typestore().generate_msgdef(msgtype, ros_version=2)
    return text


_IDL_SEP = "=" * 80 + "\n"


def types_from_definition(msgtype: str, encoding: str, text: str) -> dict:
    """The rosbags field definitions in one message definition as a bag stores it.

    ``encoding``: ``ros2msg`` or ``msg`` (``.msg`` text with its dependencies, ROS 1 or 2),
    ``ros2idl`` or ``idl``, or ``""`` (no definition: the standard type of :func:`typestore`).
    Raises ``ValueError`` with the reason when the definition cannot be used.
    """
    if encoding in ("ros2msg", "msg"):
        return get_types_from_msg(text, msgtype)
    if encoding in ("ros2idl", "idl"):
        types: dict = {}
        parts = text.split(_IDL_SEP)[1:] if text.startswith(f"{_IDL_SEP}IDL: ") else [f"IDL: {msgtype}\n{text}"]
        for part in parts:
            types.update(get_types_from_idl(part.split("\n", 1)[1]))
        return types
    if encoding == "":
        if msgtype in typestore().fielddefs:
            return {msgtype: typestore().fielddefs[msgtype]}
        raise ValueError(f"no message definition in the log and {msgtype} is not a standard ROS 2 type")
    raise ValueError(f"schema encoding {encoding!r} is not ros2msg or ros2idl")
