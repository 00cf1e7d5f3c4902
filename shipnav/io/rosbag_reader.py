"""ROS 1 bags and rosbag2 directories (sqlite3 or MCAP storage) through rosbags' readers.

Message types come from the bag's own definitions (ROS 1 connection headers, rosbag2
``ros2msg``/``ros2idl`` schemas), or, where a bag stores none (older rosbag2 sqlite3
bags), from the standard ROS 2 types of :func:`shipnav.io.ros_types.typestore`. A topic
whose definition does not parse is left out and named in :attr:`RosbagReader.skipped_topics`
with the reason; every other topic is read. Damaged MCAP storage is read by
:class:`shipnav.io.mcap_reader.LogReader` instead (:func:`shipnav.io.logs.open_log`).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.interfaces import Connection, MessageDefinitionFormat
from rosbags.typesys import Stores, get_typestore

from shipnav.errors import LogError
from shipnav.io.log_source import TopicInfo
from shipnav.io.mcap_scan import first_line
from shipnav.io.real_sensors import RecordAssembler
from shipnav.io.ros_types import types_from_definition
from shipnav.records import Record

__all__ = ["RosbagReader", "rosbag2_storage"]

_FORMATS = {MessageDefinitionFormat.MSG: "msg", MessageDefinitionFormat.IDL: "idl", MessageDefinitionFormat.NONE: ""}


def rosbag2_storage(path: Path) -> str | None:
    """``sqlite3`` or ``mcap``: the storage of a rosbag2 directory (from ``metadata.yaml``), None if it is not one."""
    meta = path / "metadata.yaml"
    if not meta.is_file():
        return None
    from ruamel.yaml import YAML, YAMLError

    try:
        info = YAML(typ="safe").load(meta.read_text(encoding="utf-8"))
        storage = str(info["rosbag2_bagfile_information"]["storage_identifier"])
    except (YAMLError, OSError, KeyError, TypeError) as exc:
        raise LogError(f"{meta}: not a rosbag2 metadata file: {first_line(exc)}") from None
    return storage


class RosbagReader:
    """A ROS 1 ``.bag`` file or a rosbag2 directory, read with rosbags (the :class:`~shipnav.io.log_source.LogSource` interface)."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        p = Path(path)
        if not p.exists():
            raise LogError(f"{p}: no such file or directory")
        self.path = p
        self.ros1 = p.is_file()
        if self.ros1:
            from rosbags.rosbag1 import Reader as Reader1

            self.format = "ros1"
            reader: Any = Reader1(p)
        else:
            from rosbags.rosbag2 import Reader as Reader2

            self.format = f"rosbag2-{rosbag2_storage(p) or 'unknown'}"
            try:
                reader = Reader2(p)
            except Exception as exc:  # rosbags' ReaderError and yaml errors
                raise LogError(f"{p}: not a readable rosbag2 directory: {first_line(exc)}") from None
        try:
            reader.open()
        except Exception as exc:  # rosbags raises ReaderError, struct.error... on damaged bags
            raise LogError(f"{p}: not a readable {'ROS 1 bag' if self.ros1 else 'rosbag2 bag'}: {first_line(exc)}") from None
        self._reader = reader
        self.paths: tuple[Path, ...] = (p,) if self.ros1 else tuple(Path(f) for f in getattr(reader, "paths", [p]))
        self.metadata: dict[str, dict[str, str]] = {}
        custom = getattr(reader, "custom_data", None)
        if custom:
            self.metadata["rosbag2/custom_data"] = {str(k): str(v) for k, v in custom.items()}
        self.scenario_toml: str | None = None
        self.problems: list[str] = []
        self.truncated = False
        self.skipped_topics: dict[str, str] = {}
        self._store, self._connections = self._typestore(reader.connections)
        self._spans: dict[str, tuple[int | None, int | None]] | None = None
        self.dropped: dict[str, int] = {}  # what the last records() left out or noted, by reason

    def _typestore(self, connections: list[Connection]) -> tuple[Any, list[Connection]]:
        """One typestore from the connections' definitions; connections whose type cannot be had are skipped."""
        types: dict = {}
        usable: list[Connection] = []
        for c in connections:
            try:
                types.update(types_from_definition(c.msgtype, _FORMATS[c.msgdef.format], c.msgdef.data))
                usable.append(c)
            except Exception as exc:  # rosbags' parser raises several types
                self.skipped_topics.setdefault(c.topic, f"definition of {c.msgtype} cannot be parsed: {first_line(exc)}")
        store = get_typestore(Stores.EMPTY)
        try:
            store.register(types)
        except Exception as exc:
            raise LogError(f"{self.path}: message definitions cannot be registered: {first_line(exc)}") from None
        kept = []
        for c in usable:
            try:
                store.generate_msgdef(c.msgtype, ros_version=2)
                kept.append(c)
            except Exception as exc:
                self.skipped_topics.setdefault(c.topic, f"definition of {c.msgtype} is incomplete: {first_line(exc)}")
        return store, [c for c in kept if c.topic not in self.skipped_topics]

    def close(self) -> None:
        self._reader.close()

    def typestore_of(self, topic: str) -> Any:
        """The typestore that deserialises ``topic`` (built from the bag's definitions)."""
        return self._store

    def __enter__(self) -> RosbagReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _time_spans(self) -> dict[str, tuple[int | None, int | None]]:
        """First and last log time per topic (one pass over the bag's message times, no deserialisation)."""
        if self._spans is None:
            spans: dict[str, list[int]] = {}
            for c, t, _ in self._reader.messages(connections=self._connections):
                span = spans.setdefault(c.topic, [t, t])
                if t < span[0]:
                    span[0] = t
                if t > span[1]:
                    span[1] = t
            self._spans = {k: (v[0], v[1]) for k, v in spans.items()}
        return self._spans

    def topics(self) -> dict[str, TopicInfo]:
        """Topic name -> :class:`TopicInfo` of the readable topics, sorted by name."""
        spans = self._time_spans()
        acc: dict[str, list[Any]] = {}
        for c in self._connections:
            entry = acc.setdefault(c.topic, [c.msgtype, 0])
            entry[1] += c.msgcount
        return {name: TopicInfo(acc[name][0], acc[name][1], *spans.get(name, (None, None))) for name in sorted(acc)}

    def _deserialize(self, data: bytes, c: Connection, t: int) -> Any:
        try:
            if self.ros1:
                return self._store.deserialize_ros1(data, c.msgtype)
            return self._store.deserialize_cdr(data, c.msgtype)
        except Exception as exc:  # rosbags raises several types for bad data
            raise LogError(f"{self.path}: {c.topic}: message at log time {t} is not a valid {c.msgtype}: {first_line(exc)}") from None

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[tuple[str, str, int, int, Any]]:
        """``(topic, msgtype, log_time_ns, log_time_ns, msg)`` in log-time order, messages deserialised."""
        wanted = None if topics is None else set(topics)
        conns = [c for c in self._connections if wanted is None or c.topic in wanted]
        if not conns:
            return
        for c, t, data in self._reader.messages(connections=conns):
            yield c.topic, c.msgtype, t, t, self._deserialize(data, c, t)

    def records(
        self, topics: Iterable[str] | None = None, topic_map: dict[str, str] | None = None, imu_rotation: np.ndarray | None = None
    ) -> Iterator[Record]:
        """Records from the topics shipnav knows, in log-time order (roles and ``topic_map``: :class:`~shipnav.io.log_source.LogSource`)."""
        present = {c.topic: c.msgtype for c in self._connections}
        assembler = RecordAssembler.for_log(
            present, topics, topic_map, imu_rotation, str(self.path), lambda: (m for *_, m in self.messages(["/tf_static"]))
        )
        self.dropped = assembler.dropped
        for topic, msgtype, log_ns, pub_ns, msg in self.messages(assembler.topics):
            record = assembler.message(topic, msgtype, msg, log_ns, pub_ns)
            if record is not None:
                yield record
