"""Typed, frozen records: everything that crosses a module boundary.

Every record carries ``stamp_ns``, nanoseconds since the start of the run (simulated
runs) or since the Unix epoch (real logs). Vectors are float64 numpy arrays of fixed
shape; frames follow :mod:`shipnav.frames` (``p_E_Q``: position of the quadrotor CG in
the ENU frame E; ``v_E_Q``: its velocity in E; ``omega_Q``: body rates in Q; ``Qp``: the
body-fixed inertial frame; ``M``: the ship / landing pad frame).

Records hold numpy arrays, so they compare by identity; use :func:`records_equal`
to compare contents.
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass, field

import numpy as np

from shipnav.frames import Transform

__all__ = [
    "UNKNOWN_WIND_VAR",
    "AttitudeCommand",
    "BaroPressure",
    "CameraImage",
    "CameraInfo",
    "EstimatorEvent",
    "GpsFix",
    "GpsSource",
    "GpsVelocity",
    "ImuSample",
    "MissionPhase",
    "NavEstimate",
    "Phase",
    "QuadTruth",
    "Record",
    "SensorBiasTruth",
    "ShipTruth",
    "TagDetection",
    "TagDetections",
    "TargetBearing",
    "TargetPosition",
    "WindTruth",
    "records_equal",
]

NS_PER_S = 1_000_000_000
UNKNOWN_WIND_VAR = 1e6  # NavEstimate.cov_wind's diagonal where the wind is not estimated (m^2/s^2)


def _zeros(*shape: int):
    return field(default_factory=lambda: np.zeros(shape))


class GpsSource(enum.Enum):
    """Which receiver a GPS record comes from."""

    QUAD = "quad"
    SHIP = "ship"


class Phase(enum.Enum):
    """Mission phases (paper stages A, B, C and after)."""

    RENDEZVOUS = "rendezvous"  # stage A
    ACQUIRE = "acquire"  # stage B
    TRACK = "track"  # stage C, holding altitude
    DESCEND = "descend"  # stage C, descending
    TOUCHDOWN = "touchdown"  # in contact with the deck
    ABORT = "abort"  # climbing away to retry
    SETPOINT = "setpoint"  # test mode: flying setpoints on truth (no mission)


@dataclass(frozen=True, slots=True, eq=False)
class ImuSample:
    """One IMU sample after the autopilot's attitude fusion (paper "Sensor models").

    ``gyro_Q_radps``: body rates in Q; ``specific_force_Q_mps2``: accelerometer output
    in Q (reads +g on z at rest); ``R_E_Q_reported``: the autopilot's attitude, whose
    yaw is magnetometer-based and carries the heading bias.
    """

    stamp_ns: int
    gyro_Q_radps: np.ndarray
    specific_force_Q_mps2: np.ndarray
    R_E_Q_reported: np.ndarray
    gyro_cov: np.ndarray = _zeros(3, 3)
    accel_cov: np.ndarray = _zeros(3, 3)
    attitude_cov: np.ndarray = _zeros(3, 3)


@dataclass(frozen=True, slots=True, eq=False)
class GpsFix:
    """A GPS position fix as a receiver reports it (WGS-84), with its ENU covariance (m^2)."""

    stamp_ns: int
    source: GpsSource
    lat_deg: float
    lon_deg: float
    alt_m: float
    cov_enu_m2: np.ndarray = _zeros(3, 3)


@dataclass(frozen=True, slots=True, eq=False)
class GpsVelocity:
    """A GPS velocity in E (m/s) with covariance."""

    stamp_ns: int
    source: GpsSource
    v_E_mps: np.ndarray
    cov_m2ps2: np.ndarray = _zeros(3, 3)


@dataclass(frozen=True, slots=True, eq=False)
class BaroPressure:
    """A barometer's static pressure, Pa, with its variance, Pa^2 (0: unknown), as ``sensor_msgs/FluidPressure``.

    The altitude it stands for is :func:`shipnav.atmosphere.altitude_from_pressure`.
    """

    stamp_ns: int
    pressure_pa: float
    variance_pa2: float = 0.0


@dataclass(frozen=True, slots=True, eq=False)
class TagDetection:
    """One AprilTag seen in one frame.

    ``corners_px``: (4, 2) pixel corners in the AprilTag library order (counter-clockwise
    in the image starting bottom-left of the tag). ``T_C_M``: the pose in the camera frame C
    of *this tag's* frame, whose axes are the pad frame M's (x starboard, y forward, z up out
    of the deck) and whose origin is the tag centre; ``None`` when no pose was computed. The
    pad pose follows from the tag's offset in the pad layout (``scenario.tag.pad``).
    """

    family: str
    tag_id: int
    corners_px: np.ndarray
    decision_margin: float = 0.0
    hamming: int = 0
    T_C_M: Transform | None = None
    center_px: np.ndarray = _zeros(2)
    homography: np.ndarray = _zeros(3, 3)


@dataclass(frozen=True, slots=True, eq=False)
class TagDetections:
    """All detections of one camera frame, stamped at exposure.

    ``arrival_ns`` is when they reach the estimator (>= ``stamp_ns`` with latency).
    """

    stamp_ns: int
    arrival_ns: int
    detections: tuple[TagDetection, ...] = ()


@dataclass(frozen=True, slots=True, eq=False)
class CameraInfo:
    """Pinhole intrinsics (ROS CameraInfo semantics) of the processed image."""

    stamp_ns: int
    width: int
    height: int
    K: np.ndarray  # 3x3 camera matrix
    D: np.ndarray = _zeros(5)  # plumb_bob k1 k2 t1 t2 k3
    distortion_model: str = "plumb_bob"


@dataclass(frozen=True, slots=True, eq=False)
class CameraImage:
    """One encoded camera image (``format``: 'png' or 'jpeg', as CompressedImage)."""

    stamp_ns: int
    format: str
    data: bytes


@dataclass(frozen=True, slots=True, eq=False)
class TargetPosition:
    """The landing target's position relative to the vehicle from another estimator or sensor
    (PX4's ``landing_target_pose``), not a tag detection: ``p_rel_E_m`` is target minus vehicle
    along E's axes (ENU, in the heading of the log's own attitude report), ``cov_m2`` its 3x3
    covariance, NaN on the diagonal where the source gives no variance."""

    stamp_ns: int
    p_rel_E_m: np.ndarray
    cov_m2: np.ndarray


@dataclass(frozen=True, slots=True, eq=False)
class TargetBearing:
    """A beacon sensor's line of sight to the target (PX4's ``irlock_report``): ``u_Q`` the unit
    vector towards it in the body frame (FLU), without range."""

    stamp_ns: int
    u_Q: np.ndarray


@dataclass(frozen=True, slots=True, eq=False)
class QuadTruth:
    """True quadrotor state."""

    stamp_ns: int
    T_E_Q: Transform
    v_E_Q: np.ndarray
    omega_Q_radps: np.ndarray


@dataclass(frozen=True, slots=True, eq=False)
class ShipTruth:
    """True ship / landing-pad state: pad pose ``T_E_M`` (deck heave/roll/pitch included)."""

    stamp_ns: int
    T_E_M: Transform
    v_E_M: np.ndarray
    omega_M_radps: np.ndarray = _zeros(3)


@dataclass(frozen=True, slots=True, eq=False)
class WindTruth:
    """True wind (air velocity) in E at the quadrotor: mean plus gust."""

    stamp_ns: int
    wind_E_mps: np.ndarray


@dataclass(frozen=True, slots=True, eq=False)
class SensorBiasTruth:
    """True sensor biases, for metrics: magnetometer yaw bias and the GPS biases (E, m)."""

    stamp_ns: int
    heading_bias_rad: float
    gps_bias_quad_E_m: np.ndarray
    gps_bias_ship_E_m: np.ndarray
    gyro_bias_Q_radps: np.ndarray = _zeros(3)
    accel_bias_Q_mps2: np.ndarray = _zeros(3)


@dataclass(frozen=True, slots=True, eq=False)
class NavEstimate:
    """What an estimator tells the controller (and the log).

    Inertial states in E (``p_E_Q``, ``v_E_Q``, ``p_E_S``, ``v_E_S`` for the ship), the
    relative state in BFI (``p_Qp_M``: the pad's position in Qp, the paper's P_r, and its
    rate ``v_Qp_M``), the heading bias and GPS biases, covariances (position then
    velocity, 6x6), and ``relative_valid``: whether the relative estimate is currently
    usable (tag seen recently). ``wind_E_mps``: the estimated wind (air velocity) in E with
    its covariance ``cov_wind`` (3x3); an estimator that does not estimate it leaves zeros
    with :data:`UNKNOWN_WIND_VAR` on the diagonal.
    """

    stamp_ns: int
    p_E_Q: np.ndarray
    v_E_Q: np.ndarray
    yaw_rad: float  # estimated true yaw (reported yaw minus heading bias)
    p_E_S: np.ndarray
    v_E_S: np.ndarray
    p_Qp_M: np.ndarray
    v_Qp_M: np.ndarray
    relative_valid: bool
    heading_bias_rad: float = 0.0
    gps_bias_quad_E_m: np.ndarray = _zeros(3)
    gps_bias_ship_E_m: np.ndarray = _zeros(3)
    cov_quad: np.ndarray = _zeros(6, 6)
    cov_ship: np.ndarray = _zeros(6, 6)
    cov_relative: np.ndarray = _zeros(6, 6)
    heading_bias_var_rad2: float = 0.0
    R_Qp_M: np.ndarray = field(default_factory=lambda: np.eye(3))  # pad attitude in BFI
    inertial_valid: bool = True
    wind_E_mps: np.ndarray = _zeros(3)
    cov_wind: np.ndarray = field(default_factory=lambda: np.eye(3) * UNKNOWN_WIND_VAR)
    # the wind's covariance given the heading yaw_rad (its error not counted): what a controller that rotates the wind
    # by yaw_rad is off by; None: cov_wind (an estimator whose wind does not share its heading's error)
    cov_wind_given_heading: np.ndarray | None = None
    # the deck's motion for the touchdown, from the estimator's deck model (deck_model False: not estimated, all zero)
    deck_model: bool = False
    v_deck_mps: float = 0.0  # the pad's vertical velocity (up; Qp's z is E's)
    a_deck_mps2: float = 0.0  # its vertical acceleration as the deck model predicts it
    omega_Qp_M: np.ndarray = _zeros(3)  # the pad's angular velocity resolved in Qp, rad/s
    alpha_Qp_M: np.ndarray = _zeros(3)  # its angular acceleration as the deck model predicts it, rad/s^2
    cov_deck: np.ndarray = _zeros(3, 3)  # covariance of [v_deck_mps, omega_Qp_M x, omega_Qp_M y]


@dataclass(frozen=True, slots=True, eq=False)
class AttitudeCommand:
    """What the position controllers send to the inner loop (paper eqs. 15-16 output)."""

    stamp_ns: int
    roll_rad: float
    pitch_rad: float
    yaw_rate_radps: float
    thrust_N: float  # collective thrust u_z


@dataclass(frozen=True, slots=True, eq=False)
class MissionPhase:
    """The mission state machine's phase, logged when it changes."""

    stamp_ns: int
    phase: Phase
    detail: str = ""


@dataclass(frozen=True, slots=True, eq=False)
class EstimatorEvent:
    """Something an estimator decided that is worth logging (gating, reset, warning)."""

    stamp_ns: int
    source: str
    kind: str
    detail: str = ""


Record = (
    ImuSample
    | GpsFix
    | GpsVelocity
    | BaroPressure
    | TagDetections
    | CameraInfo
    | CameraImage
    | TargetPosition
    | TargetBearing
    | QuadTruth
    | ShipTruth
    | WindTruth
    | SensorBiasTruth
    | NavEstimate
    | AttitudeCommand
    | MissionPhase
    | EstimatorEvent
)


def _values_equal(a: object, b: object, atol: float) -> bool:
    if isinstance(a, Transform) or isinstance(b, Transform):
        return isinstance(a, Transform) and isinstance(b, Transform) and a.allclose(b, atol=atol)
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a_arr, b_arr = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        return a_arr.shape == b_arr.shape and bool(np.allclose(a_arr, b_arr, atol=atol, rtol=0.0))
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_values_equal(x, y, atol) for x, y in zip(a, b, strict=True))
    if dataclasses.is_dataclass(a) and dataclasses.is_dataclass(b):
        return records_equal(a, b, atol)  # type: ignore[arg-type]
    if isinstance(a, float) and isinstance(b, float):
        return abs(a - b) <= atol
    return a == b


def records_equal(a: object, b: object, atol: float = 1e-12) -> bool:
    """Field-by-field equality of two records (arrays and transforms within ``atol``)."""
    if type(a) is not type(b):
        return False
    return all(_values_equal(getattr(a, f.name), getattr(b, f.name), atol) for f in dataclasses.fields(a))  # type: ignore[arg-type]
