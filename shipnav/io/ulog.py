"""PX4 ULog files, read with pyulog: what ``shipnav info`` lists and the records the estimators need.

Topics are named as PX4 names them, with the multi-instance index after a slash for
instances other than 0 (``vehicle_imu``, ``vehicle_imu/1``); a leading ``/`` is accepted.
Every field is taken by name, and its unit by its logged type where PX4 changed it
between versions (``vehicle_gps_position.lat`` as int32 1e-7 deg in older logs,
``latitude_deg`` as double in newer ones). Stamps are ULog microseconds as nanoseconds
(boot time, or Unix time where the autopilot logs it so).

Records (:meth:`UlogReader.records`), each role from the first topic of
:data:`ULOG_ROLE_TOPICS` the log has, or from ``topic_map``:

- ``imu`` (``sensor_combined`` or ``vehicle_imu``) -> :class:`~shipnav.records.ImuSample`,
  rates and specific force in FLU, with ``R_E_Q_reported`` the ``attitude`` topic
  (``vehicle_attitude``, the autopilot's attitude report) interpolated at the IMU stamp;
- ``gps`` (``vehicle_gps_position`` or ``sensor_gps``) -> :class:`~shipnav.records.GpsFix`
  (3D fixes only; covariance ``diag(eph^2, eph^2, epv^2)``; altitude above mean sea level, as
  the EKF2 reference and the datum) and, where ``vel_ned_valid``,
  :class:`~shipnav.records.GpsVelocity` in E (std ``s_variance_m_s``, which PX4 logs in m/s);
- ``baro`` (``vehicle_air_data``, the selected barometer, field ``baro_pressure_pa``, or ``sensor_baro``,
  field ``pressure``) -> :class:`~shipnav.records.BaroPressure` in Pa (variance unknown, 0), at ``timestamp_sample``;
- ``quad_truth`` (the simulator's ``vehicle_local_position_groundtruth`` or
  ``vehicle_global_position_groundtruth``, attitude from ``vehicle_attitude_groundtruth``) ->
  :class:`~shipnav.records.QuadTruth` in E around :attr:`UlogReader.datum`. Mapped to
  ``vehicle_local_position`` or ``vehicle_global_position`` (PX4's EKF2) with attitude
  ``vehicle_attitude``, the same role gives EKF2's track as the reference where a log has no truth
  (:data:`REFERENCE_TOPIC_MAP`);
- ``target`` (``landing_target_pose``, PX4's landing-target estimator) ->
  :class:`~shipnav.records.TargetPosition` where ``rel_pos_valid``; ``target_bearing``
  (``irlock_report``, an IR beacon's tangents) -> :class:`~shipnav.records.TargetBearing`.

What the reader leaves out is counted by reason in :attr:`UlogReader.dropped` (GPS without a 3D
fix, IMU samples outside the attitude report, barometer readings without a positive finite pressure, local
positions before EKF2 has a global origin).
NED/FRD values become ENU/FLU through :mod:`shipnav.frames` only.

A file cut short (a message runs past its end: the logger was killed or the copy is incomplete)
is read as far as it goes, with ``truncated = True`` and the byte offset in ``problems``.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import re
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from shipnav.errors import LogError
from shipnav.frames import Datum, R_enu_flu_from_ned_frd, Transform, enu_from_ned, flu_from_frd, geodetic_to_enu
from shipnav.io.mcap_log import LogInfo, TopicInfo
from shipnav.records import BaroPressure, GpsFix, GpsSource, GpsVelocity, ImuSample, QuadTruth, Record, TargetBearing, TargetPosition

__all__ = [
    "REFERENCE_TOPIC_MAP",
    "ULOG_MAGIC",
    "ULOG_ROLE_TOPICS",
    "UlogInfo",
    "UlogReader",
    "is_ulog",
    "ulog_info",
]

ULOG_MAGIC = b"ULog\x01\x12\x35"
_HEADER_BYTES = 16  # magic (7), version (1), timestamp (8)
_MSG_HEADER = struct.Struct("<HB")

#: role -> the topics that can hold it, the first present is used.
ULOG_ROLE_TOPICS: dict[str, tuple[str, ...]] = {
    "imu": ("sensor_combined", "vehicle_imu"),
    "attitude": ("vehicle_attitude",),
    "gps": ("vehicle_gps_position", "sensor_gps"),
    "baro": ("vehicle_air_data", "sensor_baro"),
    "quad_truth": ("vehicle_local_position_groundtruth", "vehicle_global_position_groundtruth"),
    "truth_attitude": ("vehicle_attitude_groundtruth",),
    "target": ("landing_target_pose",),
    "target_bearing": ("irlock_report",),
}

#: role -> the fields (any one of them) a topic needs to hold that role.
_ROLE_FIELDS: dict[str, tuple[str, ...]] = {
    "imu": ("gyro_rad[0]", "delta_angle[0]"),
    "attitude": ("q[0]",),
    "gps": ("latitude_deg", "lat"),
    "baro": ("baro_pressure_pa", "pressure"),
    "quad_truth": ("x", "lat"),
    "truth_attitude": ("q[0]",),
    "target": ("x_rel",),
    "target_bearing": ("pos_x",),
}

#: The topic map that makes PX4's own EKF2 output the ``quad_truth`` role (a reference track); ``{"quad_truth":
#: "vehicle_global_position"}`` does the same from EKF2's global output. A track other than the simulator's takes
#: its attitude from ``vehicle_attitude`` unless ``truth_attitude`` is mapped.
REFERENCE_TOPIC_MAP: dict[str, str] = {"quad_truth": "vehicle_local_position"}

_INT_TYPES = {"int8_t", "uint8_t", "int16_t", "uint16_t", "int32_t", "uint32_t", "int64_t", "uint64_t"}


def is_ulog(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` is a file named ``*.ulg`` or one that starts with the ULog magic bytes."""
    p = Path(path)
    if not p.is_file():
        return False
    if p.suffix.lower() == ".ulg":
        return True
    try:
        with open(p, "rb") as f:
            return f.read(len(ULOG_MAGIC)) == ULOG_MAGIC
    except OSError:
        return False


def _first_line(exc: BaseException, limit: int = 160) -> str:
    text = str(exc).strip().splitlines()
    return (text[0] if text else type(exc).__name__)[:limit]


def _scan_framing(data: bytes) -> int | None:
    """Offset of the message that runs past the end of the file, or None when every message is whole."""
    pos, end = _HEADER_BYTES, len(data)
    unpack = _MSG_HEADER.unpack_from
    while pos < end:
        if pos + 3 > end:
            return pos
        size, _ = unpack(data, pos)
        if pos + 3 + size > end:
            return pos
        pos += 3 + size
    return None


_ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")


def _plain(text: str) -> str:
    """A logged message without terminal colour codes and surrounding whitespace."""
    return _ANSI.sub("", text).strip()


class _Topics(dict):
    """Topic -> TopicInfo, where a lookup also accepts the name with a leading ``/`` or an explicit ``/0``
    (``--topic imu=/vehicle_imu/1``: command lines write topics as ROS does)."""

    @staticmethod
    def _norm(key: object) -> object:
        if not isinstance(key, str):
            return key
        key = key.lstrip("/")
        return key[:-2] if key.endswith("/0") else key

    def __contains__(self, key: object) -> bool:
        return dict.__contains__(self, self._norm(key))

    def __getitem__(self, key: str) -> TopicInfo:
        return dict.__getitem__(self, self._norm(key))

    def get(self, key: str, default: Any = None) -> Any:
        return dict.get(self, self._norm(key), default)


def _key(name: str, multi_id: int) -> str:
    return name if multi_id == 0 else f"{name}/{multi_id}"


@dataclass(frozen=True, slots=True)
class _Series:
    """One topic instance's columns (pyulog's arrays), its format and field types."""

    name: str
    multi_id: int
    data: dict[str, np.ndarray]
    types: dict[str, str]

    @property
    def key(self) -> str:
        return _key(self.name, self.multi_id)

    def __len__(self) -> int:
        return len(self.data["timestamp"])

    def has(self, *fields: str) -> bool:
        return all(f in self.data for f in fields)

    def col(self, source: Path, field: str) -> np.ndarray:
        """A column as float64, or a one-line error naming the file, topic and field."""
        if field not in self.data:
            raise LogError(f"{source}: topic {self.key} has no field {field!r}; fields: {', '.join(self.data)}")
        return np.asarray(self.data[field], dtype=np.float64)

    def vec(self, source: Path, stem: str, n: int = 3) -> np.ndarray:
        """Array fields ``stem[0]..stem[n-1]`` as an (N, n) float64 array."""
        return np.stack([self.col(source, f"{stem}[{i}]") for i in range(n)], axis=-1)

    def scaled(self, source: Path, fields: tuple[tuple[str, float], ...], what: str) -> np.ndarray:
        """The first of ``fields`` (name, scale of its integer form) present; float fields are taken as they are."""
        for name, int_scale in fields:
            if name in self.data:
                value = np.asarray(self.data[name], dtype=np.float64)
                return value * int_scale if self.types.get(name) in _INT_TYPES else value
        names = " or ".join(n for n, _ in fields)
        raise LogError(f"{source}: topic {self.key} has no {what} field ({names}); fields: {', '.join(self.data)}")

    def stamps_us(self) -> np.ndarray:
        """``timestamp_sample`` where it is a plausible sample time (within 1 s before ``timestamp``), else ``timestamp``."""
        t = np.asarray(self.data["timestamp"], dtype=np.int64)
        if "timestamp_sample" in self.data:
            ts = np.asarray(self.data["timestamp_sample"], dtype=np.int64)
            ok = (ts <= t) & (ts >= t - 1_000_000)
            return np.where(ok, ts, t)
        return t


class UlogReader:
    """Reads a PX4 ULog file: topics, logged messages, parameters and shipnav records (see the module docstring).

    ``truncated``/``problems``: the file is cut short or pyulog found corrupt data (read as far
    as it goes either way). ``metadata``: the ULog's info messages (``ulog/info``) and initial
    parameters (``ulog/parameters``), as strings. ``scenario_toml`` is always None (a ULog records
    no shipnav scenario). ``format`` is ``ulog``; ``skipped_topics`` is empty. The members of
    :class:`shipnav.io.mcap_log.LogReader` (the reader interface every log has).
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        from pyulog import ULog

        p = Path(path)
        if not p.exists():
            raise LogError(f"{p}: no such file or directory")
        if p.is_dir():
            raise LogError(f"{p}: is a directory, expected a PX4 ULog file")
        try:
            raw = p.read_bytes()
        except OSError as exc:
            raise LogError(f"{p}: cannot read: {exc.strerror}") from None
        if len(raw) < _HEADER_BYTES or not raw.startswith(ULOG_MAGIC):
            what = f"{len(raw)} bytes, shorter than the 16-byte header" if len(raw) < _HEADER_BYTES else "bad magic"
            raise LogError(f"{p}: not a PX4 ULog file ({what})")
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # pyulog prints notes on corrupt data
                self._ulog = ULog(str(p))
        except Exception as exc:  # pyulog raises ULogException, struct.error, IndexError... on a malformed file
            raise LogError(f"{p}: not a readable PX4 ULog: {_first_line(exc)}") from None
        self.path = p
        self.paths = (p,)
        self.size_bytes = len(raw)
        self.problems: list[str] = []
        cut = _scan_framing(raw)
        if cut is not None:
            self.problems.append(f"{p}: truncated: the message at byte {cut} runs past the end of the file ({len(raw)} bytes)")
        if self._ulog.file_corruption:
            self.problems.append(f"{p}: corrupt data skipped (pyulog re-synchronised on the next message)")
        self.truncated = bool(self.problems)
        self.format = "ulog"
        self.skipped_topics: dict[str, str] = {}  # pyulog reads every topic whose format it parsed
        self.scenario_toml: str | None = None
        self._series: dict[str, _Series] = {}
        for d in self._ulog.data_list:
            types = {f.field_name: f.type_str for f in d.field_data}
            s = _Series(d.name, d.multi_id, d.data, types)
            self._series[s.key] = s
        self.metadata: dict[str, dict[str, str]] = {
            "ulog/info": {str(k): str(v) for k, v in self._ulog.msg_info_dict.items()},
            "ulog/parameters": {str(k): repr(v) for k, v in sorted(self._ulog.initial_parameters.items())},
        }
        self.dropped: dict[str, int] = {}
        self._datum: Datum | bool | None = False

    # -- context manager, same as LogReader
    def close(self) -> None:
        """Nothing to release (pyulog reads the whole file at once)."""

    def __enter__(self) -> UlogReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- listing
    def topics(self) -> dict[str, TopicInfo]:
        """Topic (with ``/N`` for instance N > 0) -> :class:`~shipnav.io.mcap_log.TopicInfo`; the type is the ULog format name.
        Lookups also take the name with a leading ``/``. First and last times leave out messages stamped 0 (never
        updated before they were published; they are counted)."""
        out = _Topics()
        for key in sorted(self._series):
            s = self._series[key]
            stamped = np.asarray(s.data["timestamp"], dtype=np.int64)
            t = stamped[stamped > 0]
            first, last = (int(t.min()) * 1000, int(t.max()) * 1000) if len(t) else (None, None)
            out[key] = TopicInfo(s.name, len(stamped), first, last)
        return out

    @property
    def start_ns(self) -> int:
        """The log's start (its header's timestamp)."""
        return int(self._ulog.start_timestamp) * 1000

    @property
    def end_ns(self) -> int:
        """The last timestamp pyulog read."""
        return int(self._ulog.last_timestamp) * 1000

    def role_topics(self) -> dict[str, str]:
        """Role -> the topic this log has for it (the first present of :data:`ULOG_ROLE_TOPICS`), for callers that pick by role."""
        out = {}
        for role in ULOG_ROLE_TOPICS:
            s = self._pick(role, None)
            if s is not None:
                out[role] = s.key
        return out

    @property
    def datum_overrides(self) -> tuple[tuple[str, float], ...]:
        """``(("datum.lat_deg", ...), ("datum.lon_deg", ...), ("datum.alt_m", ...))`` from :attr:`datum`: the scenario keys
        that put an estimator's E where this reader puts truth and reference; empty without a datum."""
        d = self.datum
        return () if d is None else (("datum.lat_deg", d.lat_deg), ("datum.lon_deg", d.lon_deg), ("datum.alt_m", d.alt_m))

    def instances(self) -> dict[str, int]:
        """Topic -> its multi-instance index."""
        return {key: s.multi_id for key, s in self._series.items()}

    @property
    def logged_messages(self) -> list[tuple[int, str, str]]:
        """The autopilot's log messages: ``(stamp_ns, level, text)`` in log order (tagged ones with their tag)."""
        out = [(int(m.timestamp) * 1000, m.log_level_str(), _plain(m.message)) for m in self._ulog.logged_messages]
        for tag, msgs in self._ulog.logged_messages_tagged.items():
            out.extend((int(m.timestamp) * 1000, m.log_level_str(), f"[tag {tag}] {_plain(m.message)}") for m in msgs)
        out.sort(key=lambda m: m[0])
        return out

    @property
    def parameters(self) -> dict[str, float | int]:
        """The parameters at the start of the log."""
        return dict(self._ulog.initial_parameters)

    @property
    def changed_parameters(self) -> list[tuple[int, str, float | int]]:
        """Parameters changed during the log: ``(stamp_ns, name, value)``."""
        return [(int(t) * 1000, name, value) for t, name, value in self._ulog.changed_parameters]

    @property
    def dropouts(self) -> list[tuple[int, int]]:
        """The logger's own dropouts: ``(stamp_ns, duration_ms)``."""
        return [(int(d.timestamp) * 1000, int(d.duration)) for d in self._ulog.dropouts]

    @property
    def datum(self) -> Datum | None:
        """The origin of E for this log: EKF2's first global origin (``vehicle_local_position.ref_*``, altitude above mean
        sea level), else the simulator's (``vehicle_local_position_groundtruth``), else the first 3D GPS fix; None without any."""
        if self._datum is False:
            self._datum = self._find_datum()
        return self._datum  # type: ignore[return-value]

    def _find_datum(self) -> Datum | None:
        for topic in ("vehicle_local_position", "vehicle_local_position_groundtruth"):
            s = self._series.get(topic)
            if s is not None and s.has("ref_lat", "ref_lon", "ref_alt") and len(s):
                lat, lon, alt = (s.col(self.path, f) for f in ("ref_lat", "ref_lon", "ref_alt"))
                ok = np.isfinite(lat) & np.isfinite(lon) & np.isfinite(alt)
                if "xy_global" in s.data:
                    ok &= np.asarray(s.data["xy_global"], dtype=bool)
                if ok.any():
                    i = int(np.argmax(ok))
                    return Datum(float(lat[i]), float(lon[i]), float(alt[i]))
        gps = self._pick("gps", None)
        if gps is not None:
            lat, lon, alt, _, ok = self._gps_position(gps)
            if ok.any():
                i = int(np.argmax(ok))
                return Datum(float(lat[i]), float(lon[i]), float(alt[i]))
        return None

    # -- records
    def _pick(self, role: str, topic_map: dict[str, str] | None) -> _Series | None:
        if topic_map and role in topic_map:
            name = str(_Topics._norm(topic_map[role]))
            if name not in self._series:
                raise LogError(f"{self.path}: topic {name} (mapped to {role}) is not in the log; topics: {', '.join(sorted(self._series))}")
            return self._series[name]
        for name in ULOG_ROLE_TOPICS.get(role, ()):
            if name in self._series and len(self._series[name]):
                return self._series[name]
        return None

    def check_topic_map(self, topic_map: dict[str, str]) -> None:
        """A :class:`LogError` unless every mapped role is a ULog role and names a topic of the log that can hold it."""
        for role, topic in topic_map.items():
            if role not in ULOG_ROLE_TOPICS:
                raise LogError(f"{self.path}: unknown ULog role {role!r} (mapped to {topic}); known roles: {', '.join(ULOG_ROLE_TOPICS)}")
            s = self._pick(role, topic_map)
            if s is not None and not any(f in s.data for f in _ROLE_FIELDS[role]):
                fields = " or ".join(_ROLE_FIELDS[role])
                raise LogError(f"{self.path}: topic {s.key} (mapped to {role}) has no field {fields}; it is a {s.name}, not a {role} topic")

    def _drop(self, reason: str, n: int) -> None:
        if n:
            self.dropped[reason] = self.dropped.get(reason, 0) + int(n)

    def records(self, topics: Iterable[str] | None = None, topic_map: dict[str, str] | None = None) -> Iterator[Record]:
        """IMU (with the attitude report), GPS fix and velocity, barometer and truth records, in stamp order.

        ``topic_map`` maps a role of :data:`ULOG_ROLE_TOPICS` to a topic (``{"imu": "vehicle_imu/1"}``;
        :data:`REFERENCE_TOPIC_MAP` for EKF2's track as ``quad_truth``); ``topics`` restricts to the roles
        whose topic is listed. :attr:`dropped` counts what was left out, by reason.
        """
        self.check_topic_map(topic_map or {})
        wanted = None if topics is None else {str(_Topics._norm(t)) for t in topics}

        def take(role: str) -> _Series | None:
            s = self._pick(role, topic_map)
            return s if s is not None and (wanted is None or s.key in wanted or s.name in wanted) else None

        self.dropped = {}
        out: list[tuple[int, int, Record]] = []
        imu, gps, baro, truth = take("imu"), take("gps"), take("baro"), take("quad_truth")
        target, bearing = take("target"), take("target_bearing")
        if imu is not None:
            out.extend((r.stamp_ns, 0, r) for r in self._imu_records(imu, self._pick("attitude", topic_map)))
        if gps is not None:
            out.extend((r.stamp_ns, 1, r) for r in self._gps_records(gps))
        if baro is not None:
            out.extend((r.stamp_ns, 3, r) for r in self._baro_records(baro))
        if truth is not None:
            out.extend((r.stamp_ns, 2, r) for r in self._truth_records(truth, self._truth_attitude(truth, topic_map)))
        if target is not None:
            out.extend((r.stamp_ns, 4, r) for r in self._target_records(target))
        if bearing is not None:
            out.extend((r.stamp_ns, 5, r) for r in self._bearing_records(bearing))
        out.sort(key=lambda e: (e[0], e[1]))
        return iter([r for _, _, r in out])

    def _truth_attitude(self, truth: _Series, topic_map: dict[str, str] | None) -> _Series | None:
        """The attitude of a ``quad_truth`` track: as mapped; else the simulator's for its truth topics, the autopilot's
        (``vehicle_attitude``) for any other track (EKF2's)."""
        if (topic_map and "truth_attitude" in topic_map) or truth.name.endswith("_groundtruth"):
            return self._pick("truth_attitude", topic_map)
        return self._pick("attitude", topic_map)

    def _attitude(self, att: _Series | None, t_us: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray]:
        """``R_E_Q`` at ``t_us`` from an attitude topic (slerp), and the mask of stamps it covers (held one interval past its ends)."""
        if att is None or len(att) == 0:
            raise LogError(f"{self.path}: {what} needs an attitude topic (vehicle_attitude); the log has none")
        ta = att.stamps_us()
        q = att.vec(self.path, "q", 4)  # w, x, y, z: FRD -> NED
        order = np.argsort(ta, kind="stable")
        ta, q = ta[order], q[order]
        keep = np.concatenate([[True], np.diff(ta) > 0]) & np.isfinite(q).all(axis=1) & (np.linalg.norm(q, axis=1) > 0.5)
        ta, q = ta[keep], q[keep]
        if len(ta) == 0:
            raise LogError(f"{self.path}: topic {att.key} has no valid quaternion")
        hold = int(np.median(np.diff(ta))) if len(ta) > 1 else 0
        covered = (t_us >= ta[0] - hold) & (t_us <= ta[-1] + hold)
        rot = Rotation.from_quat(q[:, [1, 2, 3, 0]])
        tc = np.clip(t_us, ta[0], ta[-1]).astype(np.float64)
        R_ned_frd = Slerp(ta.astype(np.float64), rot)(tc).as_matrix() if len(ta) > 1 else np.repeat(rot.as_matrix(), len(t_us), 0)
        return R_enu_flu_from_ned_frd(R_ned_frd), covered

    def _imu_records(self, imu: _Series, att: _Series | None) -> list[ImuSample]:
        src = self.path
        if imu.has("gyro_rad[0]"):  # sensor_combined
            t_us = np.asarray(imu.data["timestamp"], dtype=np.int64)
            gyro = imu.vec(src, "gyro_rad")
            acc = imu.vec(src, "accelerometer_m_s2")
        else:  # vehicle_imu: integrated over delta_*_dt microseconds
            t_us = imu.stamps_us()
            dta = imu.col(src, "delta_angle_dt") * 1e-6
            dtv = imu.col(src, "delta_velocity_dt") * 1e-6
            with np.errstate(divide="ignore", invalid="ignore"):
                gyro = imu.vec(src, "delta_angle") / dta[:, None]
                acc = imu.vec(src, "delta_velocity") / dtv[:, None]
        ok = np.isfinite(gyro).all(axis=1) & np.isfinite(acc).all(axis=1)
        self._drop(f"{imu.key}: samples without finite rates or accelerations", int((~ok).sum()))
        R, covered = self._attitude(att, t_us, f"topic {imu.key} (IMU)")
        self._drop(f"{imu.key}: samples outside the attitude report", int((ok & ~covered).sum()))
        ok &= covered
        gyro, acc = flu_from_frd(gyro), flu_from_frd(acc)
        return [ImuSample(int(t_us[i]) * 1000, gyro[i], acc[i], R[i]) for i in np.flatnonzero(ok)]

    def _gps_position(self, gps: _Series) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        src = self.path
        lat = gps.scaled(src, (("latitude_deg", 1.0), ("lat", 1e-7)), "latitude")
        lon = gps.scaled(src, (("longitude_deg", 1.0), ("lon", 1e-7)), "longitude")
        alt = gps.scaled(src, (("altitude_msl_m", 1.0), ("alt", 1e-3)), "altitude")
        fix = gps.col(src, "fix_type")
        ok = (fix >= 3) & np.isfinite(lat) & np.isfinite(lon) & np.isfinite(alt)
        return lat, lon, alt, fix, ok

    def _gps_records(self, gps: _Series) -> list[GpsFix | GpsVelocity]:
        src = self.path
        lat, lon, alt, _, ok = self._gps_position(gps)
        self._drop(f"{gps.key}: fixes without a 3D fix (fix_type < 3)", int((~ok).sum()))
        t_ns = np.asarray(gps.data["timestamp"], dtype=np.int64) * 1000
        eph, epv = gps.col(src, "eph"), gps.col(src, "epv")
        out: list[GpsFix | GpsVelocity] = []
        for i in np.flatnonzero(ok):
            cov = np.diag([eph[i] ** 2, eph[i] ** 2, epv[i] ** 2])
            out.append(GpsFix(int(t_ns[i]), GpsSource.QUAD, float(lat[i]), float(lon[i]), float(alt[i]), cov))
        if gps.has("vel_n_m_s", "vel_e_m_s", "vel_d_m_s"):
            v = enu_from_ned(np.stack([gps.col(src, f"vel_{a}_m_s") for a in "ned"], axis=-1))
            valid = ok & np.isfinite(v).all(axis=1)
            if "vel_ned_valid" in gps.data:
                valid &= np.asarray(gps.data["vel_ned_valid"], dtype=bool)
            std = gps.col(src, "s_variance_m_s") if "s_variance_m_s" in gps.data else np.full(len(gps), math.nan)
            for i in np.flatnonzero(valid):
                out.append(GpsVelocity(int(t_ns[i]), GpsSource.QUAD, v[i], np.eye(3) * float(std[i]) ** 2))
        return out

    def _target_records(self, target: _Series) -> list[TargetPosition]:
        """``landing_target_pose`` (PX4's landing-target estimator): target minus vehicle in NED, where ``rel_pos_valid``;
        PX4 gives the horizontal variances only, the vertical one is NaN."""
        src = self.path
        p = enu_from_ned(np.stack([target.col(src, f"{a}_rel") for a in "xyz"], axis=-1))
        var_n, var_e = target.col(src, "cov_x_rel"), target.col(src, "cov_y_rel")
        ok = np.isfinite(p).all(axis=1)
        if "rel_pos_valid" in target.data:
            ok &= np.asarray(target.data["rel_pos_valid"], dtype=bool)
        self._drop(f"{target.key}: samples without a valid relative position", int((~ok).sum()))
        t_ns = np.asarray(target.data["timestamp"], dtype=np.int64) * 1000
        return [TargetPosition(int(t_ns[i]), p[i], np.diag([var_e[i], var_n[i], math.nan])) for i in np.flatnonzero(ok)]

    def _bearing_records(self, beacon: _Series) -> list[TargetBearing]:
        """``irlock_report``: ``pos_x``, ``pos_y`` are the tangents of the target's angles from the sensor axis, the ray
        ``(pos_x, pos_y, 1)`` in the body's FRD axes (the sensor mounted looking down, PX4's default)."""
        src = self.path
        ray = flu_from_frd(np.stack([beacon.col(src, "pos_x"), beacon.col(src, "pos_y"), np.ones(len(beacon))], axis=-1))
        ok = np.isfinite(ray).all(axis=1)
        self._drop(f"{beacon.key}: samples without a finite direction", int((~ok).sum()))
        u = ray / np.linalg.norm(ray, axis=1, keepdims=True)
        t_ns = np.asarray(beacon.data["timestamp"], dtype=np.int64) * 1000
        return [TargetBearing(int(t_ns[i]), u[i]) for i in np.flatnonzero(ok)]

    def _baro_records(self, baro: _Series) -> list[BaroPressure]:
        field = "baro_pressure_pa" if "baro_pressure_pa" in baro.data else "pressure"
        pressure = baro.col(self.path, field)
        t_us = baro.stamps_us()
        ok = np.isfinite(pressure) & (pressure > 0.0)
        self._drop(f"{baro.key}: readings without a positive finite pressure ({field})", int((~ok).sum()))
        return [BaroPressure(int(t_us[i]) * 1000, float(pressure[i])) for i in np.flatnonzero(ok)]

    def _truth_records(self, pos: _Series, att: _Series | None) -> list[QuadTruth]:
        src = self.path
        datum = self.datum
        if datum is None:
            raise LogError(f"{src}: no origin for E (no EKF2 or simulator origin, no 3D GPS fix): cannot place {pos.key}")
        t_us = pos.stamps_us()
        if pos.has("x", "y", "z"):  # a local position: NED around ref_lat/ref_lon/ref_alt
            p_ned = np.stack([pos.col(src, a) for a in "xyz"], axis=-1)
            ok = np.isfinite(p_ned).all(axis=1)
            if pos.has("ref_lat", "ref_lon", "ref_alt"):
                ref = np.stack([pos.col(src, f) for f in ("ref_lat", "ref_lon", "ref_alt")], axis=-1)
                good_ref = np.isfinite(ref).all(axis=1)
                if "xy_global" in pos.data:
                    good_ref &= np.asarray(pos.data["xy_global"], dtype=bool)
                self._drop(f"{pos.key}: samples before a global origin (ref_lat/ref_lon)", int((ok & ~good_ref).sum()))
                ok &= good_ref
            else:
                raise LogError(f"{src}: topic {pos.key} has no ref_lat/ref_lon/ref_alt: its local frame cannot be placed in E")
            origin = np.zeros_like(p_ned)
            for r in {tuple(row) for row in ref[ok]}:
                rows = ok & (ref == np.array(r)).all(axis=1)
                origin[rows] = geodetic_to_enu(r[0], r[1], r[2], datum)
            p_E = origin + enu_from_ned(p_ned)
            if pos.has("vx", "vy", "vz"):
                v_E = enu_from_ned(np.stack([pos.col(src, a) for a in ("vx", "vy", "vz")], axis=-1))
            else:
                v_E = _gradient(p_E, t_us)
        else:  # a global position
            lat, lon, alt = (pos.col(src, f) for f in ("lat", "lon", "alt"))
            ok = np.isfinite(lat) & np.isfinite(lon) & np.isfinite(alt)
            p_E = np.zeros((len(lat), 3))
            import pymap3d

            e, n, u = pymap3d.geodetic2enu(lat[ok], lon[ok], alt[ok], datum.lat_deg, datum.lon_deg, datum.alt_m)
            p_E[ok] = np.stack([e, n, u], axis=-1)
            v_E = _gradient(p_E, t_us)
        R, covered = self._attitude(att, t_us, f"topic {pos.key} (track)")
        self._drop(f"{pos.key}: samples outside the attitude topic", int((ok & ~covered).sum()))
        ok &= covered
        omega = _body_rates(R, t_us)
        return [QuadTruth(int(t_us[i]) * 1000, Transform(R[i], p_E[i]), v_E[i], omega[i]) for i in np.flatnonzero(ok)]


def _gradient(p: np.ndarray, t_us: np.ndarray) -> np.ndarray:
    if len(p) < 2:
        return np.zeros_like(p)
    t = (t_us - t_us[0]) * 1e-6
    with np.errstate(divide="ignore", invalid="ignore"):
        v = np.gradient(p, t, axis=0)
    return np.nan_to_num(v)


def _body_rates(R: np.ndarray, t_us: np.ndarray) -> np.ndarray:
    """Body rates (FLU) from consecutive attitudes: ``log(R_k^T R_k+1) / dt``, the last repeated."""
    omega = np.zeros((len(R), 3))
    if len(R) < 2:
        return omega
    dt = np.diff(t_us) * 1e-6
    rel = Rotation.from_matrix(np.einsum("nji,njk->nik", R[:-1], R[1:])).as_rotvec()
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.where(dt[:, None] > 0, rel / dt[:, None], 0.0)
    omega[:-1] = w
    omega[-1] = w[-1]
    return omega


# ============================================================================= info


def check_imu_rotation(reader: object, imu_rotation: object, path: str | os.PathLike[str]) -> None:
    """Refuse an IMU mounting setting for a ULog (its IMU is in PX4's body frame already)."""
    if imu_rotation is not None and isinstance(reader, UlogReader):
        raise LogError(f"{path}: --imu-rpy-deg is for ROS logs; a ULog's IMU is in PX4's body frame")


@dataclass(frozen=True, slots=True)
class UlogInfo(LogInfo):
    """What ``shipnav info`` prints for a ULog: :class:`shipnav.io.mcap_log.LogInfo`, plus each topic's
    multi-instance index, the logged messages, the parameters and the origin of E."""

    instances: dict[str, int]
    logged_messages: tuple[tuple[int, str, str], ...]
    parameters: dict[str, float | int]
    changed_parameters: tuple[tuple[int, str, float | int], ...]
    dropouts: tuple[tuple[int, int], ...]
    datum: Datum | None

    def to_dict(self) -> dict[str, Any]:
        """:meth:`LogInfo.to_dict` (topics with their ``instance``; metadata without the parameters, which get their
        own key), plus ``format``, ``logged_messages``, ``parameters``, ``changed_parameters``, ``dropouts`` and ``datum``."""
        out = LogInfo.to_dict(self)
        for topic in out["topics"]:
            topic["instance"] = self.instances.get(topic["name"], 0)
        d = self.datum
        out.update(
            format="ulog",
            metadata={"ulog/info": self.metadata.get("ulog/info", {})},
            logged_messages=[{"stamp_ns": t, "level": level, "text": text} for t, level, text in self.logged_messages],
            parameters=self.parameters,
            changed_parameters=[{"stamp_ns": t, "name": n, "value": v} for t, n, v in self.changed_parameters],
            dropouts=[{"stamp_ns": t, "duration_ms": ms} for t, ms in self.dropouts],
            datum=None if d is None else {"lat_deg": d.lat_deg, "lon_deg": d.lon_deg, "alt_m": d.alt_m},
        )
        return out


def ulog_info(path: str | os.PathLike[str]) -> UlogInfo:
    """Summarise a PX4 ULog: duration, start/end, per topic (and instance) format, count and rate, messages, parameters."""
    with UlogReader(path) as reader:
        topics = reader.topics()
        return UlogInfo(
            paths=tuple(str(p) for p in reader.paths),
            message_count=sum(t.count for t in topics.values()),
            start_ns=reader.start_ns,
            end_ns=reader.end_ns,
            topics=topics,
            truncated=reader.truncated,
            problems=tuple(reader.problems),
            metadata=reader.metadata,
            size_bytes=reader.size_bytes,
            instances=reader.instances(),
            logged_messages=tuple(reader.logged_messages),
            parameters=reader.parameters,
            changed_parameters=tuple(reader.changed_parameters),
            dropouts=tuple(reader.dropouts),
            datum=reader.datum,
        )
