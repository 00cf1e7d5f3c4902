"""Any readable log as a ROS 2 MCAP (``shipnav convert``): what Foxglove, evo and rosbag2 open.

- ROS logs (ROS 1 bags, rosbag2 sqlite3 or MCAP, MCAP files): every readable message is copied
  with its topic and log time, as CDR. Types of the standard ROS 2 set (rosbags' Humble store with
  shipnav's own) are written with their ROS 2 definitions (a ROS 1 ``Header``'s ``seq`` is dropped);
  other types (``px4_msgs``...) keep the definitions from the log's own schemas.
- Every log: the records of the roles a topic map names on topics other than shipnav's
  (:data:`shipnav.io.ros_convert.ROLE_TOPICS`) are written on shipnav's topics with standard types
  (``/imu/data`` Imu, ``/gps/fix`` NavSatFix, ``/truth/quad`` Odometry...), converted as the
  estimators see them (ENU/FLU, the attitude attached to the IMU). A PX4 ULog is written as its records.

The output's ``shipnav/run`` metadata names the input and its read status (``input_*``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from shipnav.errors import LogError
from shipnav.io.log_source import ReadStatus, read_status
from shipnav.io.log_writer import LogWriter
from shipnav.io.logs import open_log
from shipnav.io.mcap_scan import first_line
from shipnav.io.ros_convert import ROLE_TOPICS
from shipnav.io.ros_types import typestore
from shipnav.io.ulog import check_imu_rotation

__all__ = ["ConvertResult", "convert_log"]


@dataclass
class ConvertResult:
    """What ``shipnav convert`` wrote: messages copied, records converted (per topic), what it skipped."""

    output: Path
    status: ReadStatus
    copied: int = 0
    converted: dict[str, int] = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)  # topic -> why its messages were not copied
    dropped: dict[str, int] = field(default_factory=dict)


def convert_log(
    log: str | os.PathLike[str],
    output: str | os.PathLike[str],
    *,
    topic_map: dict[str, str] | None = None,
    imu_rotation: np.ndarray | None = None,
    force: bool = False,
    allow_damaged: bool = False,
) -> ConvertResult:
    """Write ``log`` as the ROS 2 MCAP ``output`` (see the module docstring); ``imu_rotation`` is
    ``R_base_imu`` of a ROS log's IMU without ``/tf_static`` (:class:`~shipnav.io.real_sensors.RecordAssembler`)."""
    src, out = Path(log), Path(output)
    if out.exists() and src.exists() and out.resolve() == src.resolve():
        raise LogError(f"{out}: is the input log; the input is never modified, choose another output")
    standard = typestore()
    with open_log(src, allow_damaged=allow_damaged) as reader:
        check_imu_rotation(reader, imu_rotation, src)
        status = read_status(reader)
        result = ConvertResult(out, status, skipped=dict(status.skipped_topics))
        meta = {"input": str(src), "converted_from": reader.format, **status.to_run_metadata()}
        with LogWriter(out, force=force, scenario_toml=reader.scenario_toml, metadata=meta) as writer:
            messages = getattr(reader, "messages", None)
            if messages is not None:
                for topic, msgtype, log_ns, pub_ns, msg in messages():
                    if topic in result.skipped:
                        continue
                    try:
                        if msgtype in standard.fielddefs:
                            writer.write_message(topic, msgtype, msg, log_time_ns=log_ns, publish_time_ns=pub_ns)
                        else:
                            store = reader.typestore_of(topic)
                            schema, _ = store.generate_msgdef(msgtype, ros_version=2)
                            writer.write_cdr(
                                topic, msgtype, schema, bytes(store.serialize_cdr(msg, msgtype)), log_time_ns=log_ns, publish_time_ns=pub_ns
                            )
                    except LogError as exc:
                        result.skipped[topic] = str(exc).removeprefix(f"{out}: ")
                        continue
                    except Exception as exc:  # rosbags raises several types for a type it cannot write
                        result.skipped[topic] = f"{msgtype} cannot be written as ROS 2: {first_line(exc)}"
                        continue
                    result.copied += 1
            roles = dict(topic_map or {}) if messages is not None else None
            moved = None if roles is None else [t for r, t in roles.items() if r in ROLE_TOPICS and t != ROLE_TOPICS[r]]
            if moved is None or moved:
                rotation = {} if imu_rotation is None else {"imu_rotation": imu_rotation}
                for record in reader.records(topics=moved, topic_map=topic_map, **rotation):
                    writer.write(record)
                    name = type(record).__name__
                    result.converted[name] = result.converted.get(name, 0) + 1
            result.dropped = dict(getattr(reader, "dropped", {}) or {})
    return result
