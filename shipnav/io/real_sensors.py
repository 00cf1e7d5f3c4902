"""What a real ROS log gives, made into records an estimator takes; what cannot be used is counted by reason.

One :class:`RecordAssembler` per read of a log (both ROS readers use it):

- an IMU in its own frame (``header.frame_id`` other than ``base_link``) is rotated into
  ``base_link`` with the rotation of ``/tf_static`` (``base_link -> frame``); without one it
  is taken as ``base_link`` and counted; a setting (``imu_rotation``, ``shipnav estimate
  --imu-rpy-deg``) gives the rotation where a log has no ``/tf_static``, for every IMU sample;
- an IMU without orientation (REP 145: ``orientation_covariance[0] = -1``), or one that never
  has any (``px4_msgs/SensorCombined``), takes the latest attitude of the ``attitude`` role;
  samples before the first attitude, or with no attitude topic, are dropped and counted;
- GPS fixes with NO_FIX status (NavSatFix ``status = -1``; px4 ``fix_type < 3``) are dropped and counted;
- barometer readings whose pressure is not a positive finite number (NaN, 0) are dropped and counted;
- per topic, a stamp equal to the previous one (duplicate) or earlier (out of order) is dropped
  and counted; stamps behind another topic's latest by more than 0.5 s are used and counted;
- gaps (IMU over 0.5 s, other topics over 5 s) are counted; a clock at Unix time is used as it is.

The counts are in :attr:`RecordAssembler.dropped` (reason -> number), which the readers
expose as ``dropped`` and ``shipnav estimate`` writes as events.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from shipnav.io.ros_convert import FRAME_BASE, attitude_of
from shipnav.records import NS_PER_S, BaroPressure, GpsFix, ImuSample, Record

__all__ = ["RecordAssembler", "imu_rotation_from_rpy_deg"]

_GAP_NS = {"imu": NS_PER_S // 2}
_GAP_DEFAULT_NS = 5 * NS_PER_S
_BEHIND_NS = NS_PER_S // 2
_CHECKED = frozenset({"imu", "gps", "ship_gps", "gps_vel", "ship_gps_vel", "baro"})


def reading_plan(present: dict[str, str], by_topic: dict[str, str], topic_map: dict[str, str] | None) -> tuple[str | None, bool]:
    """The attitude topic to read beside the IMU (if any), and whether ``/tf_static`` is to be read first."""
    from shipnav.io.ros_convert import ROLE_TOPICS, ROLE_TYPES

    if "imu" not in by_topic.values():
        return None, False
    att = (topic_map or {}).get("attitude", ROLE_TOPICS["attitude"])
    att_topic = att if present.get(att) in ROLE_TYPES["attitude"] and att not in by_topic else None
    return att_topic, present.get("/tf_static") == "tf2_msgs/msg/TFMessage"


def static_rotations(messages: Any) -> dict[str, np.ndarray]:
    """``{child frame: R_base_child}`` from ``/tf_static`` messages (transforms whose parent is ``base_link``)."""
    from shipnav.frames import R_from_q_wxyz

    out: dict[str, np.ndarray] = {}
    for msg in messages:
        for tf in msg.transforms:
            if str(tf.header.frame_id).lstrip("/") == FRAME_BASE:
                q = tf.transform.rotation
                out[str(tf.child_frame_id).lstrip("/")] = R_from_q_wxyz(np.array([q.w, q.x, q.y, q.z]))
    return out


def imu_rotation_from_rpy_deg(text: str) -> np.ndarray:
    """``R_base_imu`` from ``"R,P,Y"`` (degrees; ``Rz(Y) Ry(P) Rx(R)``, the rotation ``/tf_static`` gives as ``base_link -> imu``)."""
    from shipnav.errors import UsageError
    from shipnav.frames import R_from_euler_zyx

    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3 or not all(np.isfinite(values)):
        raise UsageError(f"--imu-rpy-deg: {text!r} is not three finite numbers R,P,Y in degrees (e.g. 0,0,90)")
    return R_from_euler_zyx(*np.radians(values))


class RecordAssembler:
    """Checks and completes the records of one read (see the module docstring)."""

    def __init__(self, imu_rotations: dict[str, np.ndarray] | None = None, imu_rotation: np.ndarray | None = None) -> None:
        self.rotations = imu_rotations or {}
        self.imu_rotation = imu_rotation  # R_base_imu from a setting: used for every IMU sample, before /tf_static
        self.dropped: dict[str, int] = {}
        self.by_topic: dict[str, str] = {}  # topic -> role, set by for_log
        self.attitude_topic: str | None = None
        self.where = ""
        self._attitude: np.ndarray | None = None
        self._last: dict[str, int] = {}
        self._newest = -(2**62)

    @classmethod
    def for_log(
        cls,
        present: dict[str, str],
        topics: Iterable[str] | None,
        topic_map: dict[str, str] | None,
        imu_rotation: np.ndarray | None,
        where: str,
        tf_static: Callable[[], Iterable[Any]],
    ) -> RecordAssembler:
        """The assembler of one read of a ROS log with topics ``present`` (name -> type): the roles
        resolved (:func:`~shipnav.io.ros_convert.resolve_roles`), the attitude topic to read beside
        the IMU, and the IMU rotations of ``/tf_static`` (``tf_static()`` yields its messages; called
        only when the log has one and an IMU is read). Read the messages of :attr:`topics` and pass
        each to :meth:`message`."""
        from shipnav.io.ros_convert import resolve_roles

        by_topic = resolve_roles(present, topics, topic_map, where)
        att_topic, read_tf = reading_plan(present, by_topic, topic_map)
        self = cls(static_rotations(tf_static()) if read_tf else {}, imu_rotation)
        self.by_topic, self.attitude_topic, self.where = by_topic, att_topic, where
        return self

    @property
    def topics(self) -> list[str]:
        """The topics to read: those of a role and the attitude topic."""
        return [*self.by_topic, *([self.attitude_topic] if self.attitude_topic else [])]

    def message(self, topic: str, msgtype: str, msg: Any, log_ns: int, pub_ns: int) -> Record | None:
        """One deserialised message of :attr:`topics`: its record, or None (an attitude held for the IMU, or dropped and counted)."""
        if topic == self.attitude_topic:
            self.attitude(msgtype, msg)
            return None
        return self.decode(self.by_topic[topic], topic, msgtype, msg, log_ns, pub_ns, self.where)

    def _count(self, reason: str) -> None:
        self.dropped[reason] = self.dropped.get(reason, 0) + 1

    def attitude(self, msgtype: str, msg: Any) -> None:
        """An ``attitude`` role message: its ``R_E_Q`` is held for the IMU samples that follow."""
        R = attitude_of(msgtype, msg)
        if R is not None:
            self._attitude = R

    def gps_has_fix(self, msgtype: str, msg: Any, topic: str) -> bool:
        """False (and counted) for a GPS message without a fix."""
        if msgtype == "sensor_msgs/msg/NavSatFix":
            ok = int(msg.status.status) >= 0
        elif msgtype.startswith("px4_msgs/"):
            ok = int(msg.fix_type) >= 3
        else:
            return True
        if not ok:
            self._count(f"GPS fixes without a fix (NO_FIX) on {topic}")
        return ok

    def decode(self, role: str, topic: str, msgtype: str, msg: Any, log_ns: int, pub_ns: int, where: str) -> Record | None:
        """The record of a deserialised message of ``role`` (:func:`~shipnav.io.ros_convert.decode_role`), checked by :meth:`take`."""
        from shipnav.errors import LogError
        from shipnav.io.ros_convert import decode_role

        if role in ("gps", "ship_gps") and not self.gps_has_fix(msgtype, msg, topic):
            return None
        try:
            record = decode_role(role, msgtype, msg, log_ns, pub_ns)
        except LogError as exc:
            raise LogError(f"{where}: {topic} at log time {log_ns}: {exc}") from None
        header = getattr(msg, "header", None)
        return self.take(role, topic, record, None if header is None else str(header.frame_id))

    def take(self, role: str, topic: str, record: Record, frame_id: str | None = None) -> Record | None:
        """The record to use (rotated, with attitude), or None (counted)."""
        if role not in _CHECKED:
            return record
        if isinstance(record, ImuSample):
            record = self._imu(record, topic, frame_id)
            if record is None:
                return None
        elif isinstance(record, BaroPressure) and not (math.isfinite(record.pressure_pa) and record.pressure_pa > 0.0):
            self._count(f"barometer readings without a positive finite pressure on {topic}")
            return None
        stamp = record.stamp_ns
        last = self._last.get(topic)
        if last is not None:
            if stamp == last:
                self._count(f"duplicate stamps on {topic}")
                return None
            if stamp < last:
                self._count(f"out-of-order stamps on {topic}")
                return None
            if stamp - last > _GAP_NS.get(role, _GAP_DEFAULT_NS):
                self._count(f"gaps over {_GAP_NS.get(role, _GAP_DEFAULT_NS) / NS_PER_S:g} s on {topic} (used)")
        self._last[topic] = stamp
        if isinstance(record, (ImuSample, GpsFix)):
            if stamp < self._newest - _BEHIND_NS:
                self._count(f"stamps over {_BEHIND_NS / NS_PER_S:g} s behind another topic on {topic} (used)")
            self._newest = max(self._newest, stamp)
        return record

    def _imu(self, r: ImuSample, topic: str, frame_id: str | None) -> ImuSample | None:
        R_E_I = r.R_E_Q_reported
        no_orientation = not np.isfinite(R_E_I[0, 0]) or float(r.attitude_cov[0, 0]) == -1.0
        if no_orientation and self._attitude is None:
            self._count(f"IMU samples without orientation (REP 145) and no attitude yet on {topic}")
            return None
        frame = (frame_id or FRAME_BASE).lstrip("/")
        R_B_I = self.imu_rotation
        if R_B_I is None and frame != FRAME_BASE:
            R_B_I = self.rotations.get(frame)
            if R_B_I is None:
                self._count(f"IMU samples in frame {frame!r} without a base_link transform in /tf_static (taken as base_link) on {topic}")
        if R_B_I is None and not no_orientation:
            return r
        gyro, accel = r.gyro_Q_radps, r.specific_force_Q_mps2
        if R_B_I is not None:
            gyro, accel = R_B_I @ gyro, R_B_I @ accel
            R_E_I = R_E_I @ R_B_I.T  # the orientation the IMU reports is its own frame's
        R = self._attitude if no_orientation else R_E_I
        return ImuSample(r.stamp_ns, gyro, accel, R, r.gyro_cov, r.accel_cov, np.zeros((3, 3)) if no_orientation else r.attitude_cov)
