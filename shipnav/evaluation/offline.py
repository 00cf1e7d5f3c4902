"""Run any registered estimator over a recorded log and write its estimates to a new log.

The library side of ``shipnav estimate`` (docs/design.md "Offline log processing"). The input
log is only read. Measurement records (IMU, GPS, tag detections, camera info) are fed
to the estimator in log-time order, exactly as in a live run; its
:class:`~shipnav.records.NavEstimate` is written at ``rate_hz`` (the writer adds the
standard views: Odometry for quadrotor and ship, PoseWithCovarianceStamped for the
relative pose), together with its :class:`~shipnav.records.EstimatorEvent` s. Offline
estimators (``offline = True``, e.g. ``fgo-batch``) see the whole log before they are
asked for estimates.

With ``redetect=True`` (``shipnav estimate LOG --redetect``) the log's tag detections are
ignored; its camera images (``/camera/image/compressed``, with the ``/camera/camera_info`` in
force) are decoded and run through detection and pose again (:class:`shipnav.vision.Redetector`,
the gravity direction in C from the logged IMU attitude), and those detections, stamped at
exposure and arriving after the scenario's ``tag.latency_s``, are what the estimator sees.
They are written to the output log as well (``/camera/tag_detections``).
"""

from __future__ import annotations

import os
import time
import tomllib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from shipnav.config import Scenario
from shipnav.errors import ConfigError, LogError
from shipnav.estimation.base import create_estimator
from shipnav.io.log_source import LogSource, read_status
from shipnav.io.logs import open_log
from shipnav.io.mcap_log import LogWriter
from shipnav.io.ros_convert import ROLE_TOPICS, ROLE_TYPES
from shipnav.io.scenario import load_scenario, parse_scenario
from shipnav.io.topic_maps import load_topic_map
from shipnav.io.ulog import UlogReader, check_imu_rotation
from shipnav.overrides import apply_override
from shipnav.records import (
    NS_PER_S,
    BaroPressure,
    CameraInfo,
    EstimatorEvent,
    GpsFix,
    GpsSource,
    GpsVelocity,
    ImuSample,
    NavEstimate,
    TagDetections,
    TargetBearing,
    TargetPosition,
)
from shipnav.vision.pipeline import Redetector

__all__ = ["OfflineResult", "load_topic_map", "replay", "run_estimator_over_log", "scenario_of"]

_MEASUREMENTS = (ImuSample, GpsFix, GpsVelocity, BaroPressure, TagDetections, CameraInfo)
_MEASUREMENT_ROLES = ("imu", "gps", "ship_gps", "gps_vel", "ship_gps_vel", "baro", "tag", "camera_info", "target", "target_bearing")
_TARGETS = (TargetPosition, TargetBearing)  # read and counted, not fused


@dataclass(frozen=True, slots=True)
class OfflineResult:
    """What one offline run did."""

    estimator: str
    output: str
    n_measurements: int
    n_estimates: int
    n_events: int
    wall_s: float
    log_duration_s: float
    warnings: tuple[str, ...] = ()
    event_counts: dict[str, int] = field(default_factory=dict)
    n_redetected_frames: int = 0  # images re-detected (redetect=True)
    n_redetected_tags: int = 0  # tags found in them


def _check_topic_map(log_path: Path, topic_map: dict[str, str], present: dict) -> None:
    """An explicitly mapped role must name a topic of the log with a type of that role: checked before any output is written.
    A role a preset names (not in ``topic_map.required``, :class:`~shipnav.io.topic_maps.TopicMap`) may be absent."""
    required = getattr(topic_map, "required", topic_map)
    for role, topic in topic_map.items():
        if role not in ROLE_TYPES:
            raise LogError(f"topic map: unknown role {role!r}; known roles: {', '.join(ROLE_TOPICS)}")
        if topic not in present and role not in required:
            continue
        if topic not in present:
            found = ", ".join(sorted(present)) or "none"
            raise LogError(f"{log_path}: no topic {topic} (mapped to {role}); topics found: {found}")
        if present[topic].msgtype not in ROLE_TYPES[role]:
            expected = " or ".join(ROLE_TYPES[role])
            raise LogError(f"{log_path}: topic {topic} (mapped to {role}) has type {present[topic].msgtype}, expected {expected}")


def replay(estimator: Any, measurements: Iterable[Any], query_ns: Sequence[int]) -> list[NavEstimate | None]:
    """Feed ``measurements`` (in stamp order) to ``estimator`` and ask it for an estimate at each of
    the sorted ``query_ns``, as soon as the first measurement stamped at or after that time has been
    processed (so every answer is causal). Stops once every query is answered; a query after the
    last measurement is answered at the end. The analysis scripts replay logs through this."""
    out: list[NavEstimate | None] = []
    qi, n = 0, len(query_ns)
    if n == 0:
        return out
    for r in measurements:
        estimator.process(r)
        while qi < n and query_ns[qi] <= r.stamp_ns:
            out.append(estimator.estimate(query_ns[qi]))
            qi += 1
        if qi == n:
            return out
    out += [estimator.estimate(q) for q in query_ns[qi:]]
    return out


def scenario_of(reader: LogSource, scenario: Scenario | str | os.PathLike[str] | None = None) -> Scenario:
    """``scenario`` (a Scenario, a name or a path), else the one recorded in the log, else the defaults."""
    if isinstance(scenario, Scenario):
        return scenario
    if scenario is not None:
        return load_scenario(scenario)
    if reader.scenario_toml is not None:
        try:
            return parse_scenario(tomllib.loads(reader.scenario_toml), source=f"{reader.path} (recorded scenario)")
        except tomllib.TOMLDecodeError as exc:
            raise LogError(f"{reader.path}: recorded scenario is not valid TOML: {exc}") from None
    return Scenario()


def estimator_scenario(
    reader: LogSource, scenario: Scenario | str | os.PathLike[str] | None = None, overrides: Sequence[tuple[str, Any]] = ()
) -> Scenario:
    """The scenario an estimator runs with over ``reader``'s log: :func:`scenario_of`, with the log's own
    origin of E where it has one (a ULog's, ``datum_overrides``), then ``overrides``."""
    sc = scenario_of(reader, scenario)
    for key, value in getattr(reader, "datum_overrides", ()):  # a ULog's E is its own origin, as for its truth and reference
        sc = apply_override(sc, key, value)
    for key, value in overrides:
        sc = apply_override(sc, key, value)
    return sc


def run_estimator_over_log(
    log_path: str | os.PathLike[str],
    estimator_name: str,
    out_path: str | os.PathLike[str],
    *,
    scenario: Scenario | str | os.PathLike[str] | None = None,
    topic_map: dict[str, str] | None = None,
    rate_hz: float = 20.0,
    force: bool = False,
    progress: Callable[[int, int], None] | None = None,
    redetect: bool = False,
    overrides: Sequence[tuple[str, Any]] = (),
    allow_damaged: bool = False,
    imu_rotation: np.ndarray | None = None,
) -> OfflineResult:
    """Run ``estimator_name`` over the measurements of ``log_path``; write estimates and events to ``out_path``.

    ``scenario``: the scenario (or its name/path) whose sensor models the estimator uses;
    by default the one recorded in the log, else the built-in defaults; ``overrides`` (dotted key,
    value pairs, :func:`~shipnav.overrides.parse_overrides`) are applied on top, e.g.
    ``("estimator.fgo.lag_s", 3.0)`` to try an estimator setting on recorded logs. ``topic_map``:
    role -> topic (see :meth:`LogReader.records`). ``progress(done, total)`` is called
    as messages are consumed. ``redetect``: detect tags again on the log's images instead of
    reading its detections (see the module docstring). Raises :class:`LogError` when the log
    has no IMU topic (naming the topics it found), when ``redetect`` is asked of a log without
    images, when ``out_path`` is the input, or when nothing was estimated because no GPS fix
    reached the estimator. A damaged log is refused unless ``allow_damaged``; then what could not be read
    is in ``warnings`` and the output's metadata (``input_complete``, ``input_problems``).
    ``imu_rotation``: ``R_base_imu`` of a ROS log's IMU where the log has no ``/tf_static``
    (:class:`~shipnav.io.real_sensors.RecordAssembler`).
    """
    if not rate_hz > 0.0:
        raise ConfigError(f"rate_hz must be > 0, got {rate_hz!r}")
    log_path, out_path = Path(log_path), Path(out_path)
    if out_path.exists() and log_path.exists() and out_path.resolve() == log_path.resolve():
        raise LogError(f"{out_path}: is the input log; the input is never modified, choose another output")
    t_wall = time.perf_counter()
    warnings: list[str] = []
    with open_log(log_path, allow_damaged=allow_damaged) as reader:
        status = read_status(reader)
        warnings.extend(status.lines())
        sc = estimator_scenario(reader, scenario, overrides)
        roles = {**ROLE_TOPICS, **getattr(reader, "role_topics", dict)(), **(topic_map or {})}
        present = reader.topics()
        if isinstance(reader, UlogReader):
            reader.check_topic_map(topic_map or {})
            check_imu_rotation(reader, imu_rotation, log_path)
        else:
            _check_topic_map(log_path, topic_map or {}, present)
        if roles["imu"] not in present:
            found = ", ".join(f"{name} ({info.msgtype})" for name, info in present.items()) or "none"
            raise LogError(f"{log_path}: no IMU topic {roles['imu']} (map one with --topic imu=TOPIC); topics found: {found}")
        redetector = None
        if redetect:
            if roles["image"] not in present:
                raise LogError(
                    f"{log_path}: --redetect needs camera images on {roles['image']} (sensor_msgs/CompressedImage); the log has none "
                    f"(simulate with --vision rendered and --log-every-n-frames > 0, or map one with --topic image=TOPIC)"
                )
            redetector = Redetector(sc, source=str(log_path))
            topics = [roles[r] for r in (*_MEASUREMENT_ROLES, "image") if r != "tag" and roles[r] in present]
        else:
            if roles["tag"] not in present:
                warnings.append(f"{log_path}: no tag topic {roles['tag']}: running GPS/IMU only")
            topics = [roles[r] for r in _MEASUREMENT_ROLES if roles[r] in present]
        total = sum(present[t].count for t in topics)
        estimator = create_estimator(estimator_name, sc)
        offline = bool(getattr(estimator, "offline", False))
        period_ns = round(NS_PER_S / rate_hz)
        estimates: list[NavEstimate] = []
        events: list[EstimatorEvent] = []
        stamps: list[int] = []
        next_ns: int | None = None
        n_meas, first_ns, last_ns, n_fixes = 0, None, None, 0
        n_tags = 0
        unused: dict[str, int] = {}  # target records the estimators do not fuse, by type
        with LogWriter(
            out_path,
            force=force,
            scenario_toml=reader.scenario_toml,
            metadata={"input": str(log_path), "estimator": estimator_name, **status.to_run_metadata()},
        ) as writer:
            for w in warnings:
                events.append(EstimatorEvent(0, estimator_name, "warning", w))
            extra = {} if imu_rotation is None else {"imu_rotation": imu_rotation}
            for record in reader.records(topics=topics, topic_map=topic_map, **extra):
                if redetector is not None:
                    found = redetector.process(record)
                    if found is not None:
                        writer.write(found)
                        n_tags += len(found.detections)
                        record = found
                if isinstance(record, _TARGETS):
                    unused[type(record).__name__] = unused.get(type(record).__name__, 0) + 1
                    continue
                if not isinstance(record, _MEASUREMENTS):
                    continue
                n_meas += 1
                n_fixes += isinstance(record, GpsFix) and record.source is GpsSource.QUAD
                estimator.process(record)
                if isinstance(record, ImuSample):
                    first_ns = record.stamp_ns if first_ns is None else first_ns
                    last_ns = record.stamp_ns
                    if next_ns is None:
                        next_ns = record.stamp_ns
                    if record.stamp_ns >= next_ns:
                        if offline:
                            stamps.append(record.stamp_ns)
                        else:
                            est = estimator.estimate(record.stamp_ns)
                            if est is not None:
                                writer.write(est)
                                estimates.append(est)
                        next_ns += period_ns * max(1, (record.stamp_ns - next_ns) // period_ns + 1)
                for ev in estimator.drain_events():
                    events.append(ev)
                if progress is not None and n_meas % 500 == 0:
                    progress(n_meas, total)
            for name, n in unused.items():
                note = f"{log_path}: {n} {name} records not used: the estimators fuse tag detections, not another target estimate"
                warnings.append(note)
                events.append(EstimatorEvent(last_ns or 0, estimator_name, "input", note))
            for reason, n in getattr(reader, "dropped", {}).items():  # what the reader left out or noted (io.real_sensors)
                note = f"{log_path}: {n} {reason}"
                warnings.append(note)
                events.append(EstimatorEvent(last_ns or 0, estimator_name, "input", note))
            for stamp in stamps:
                est = estimator.estimate(stamp)
                if est is not None:
                    writer.write(est)
                    estimates.append(est)
            events.extend(estimator.drain_events())
            for ev in events:
                writer.write(ev)
            if progress is not None:
                progress(total, total)
    if not estimates and not n_fixes:  # nothing estimated, for want of GPS (the ekf and fgo start on the first fix)
        no_fix = sum(n for reason, n in getattr(reader, "dropped", {}).items() if reason.startswith("GPS fixes without a fix"))
        why = f"{no_fix} fixes without a fix on {roles['gps']}" if no_fix else f"no GPS topic {roles['gps']}"
        raise LogError(
            f"{log_path}: no GPS fix in the log ({why}): the {estimator_name} needs GPS fixes to initialise its inertial estimate; "
            f"nothing estimated from {n_meas} measurements (map a GPS topic with --topic gps=TOPIC)"
        )
    counts: dict[str, int] = {}
    for ev in events:
        counts[ev.kind] = counts.get(ev.kind, 0) + 1
    duration = 0.0 if first_ns is None or last_ns is None else (last_ns - first_ns) / NS_PER_S
    return OfflineResult(
        estimator=estimator_name,
        output=str(out_path),
        n_measurements=n_meas,
        n_estimates=len(estimates),
        n_events=len(events),
        wall_s=time.perf_counter() - t_wall,
        log_duration_s=duration,
        warnings=tuple(warnings),
        event_counts=counts,
        n_redetected_frames=0 if redetector is None else redetector.n_frames,
        n_redetected_tags=n_tags,
    )
