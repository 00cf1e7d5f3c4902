"""Reading MCAP logs into ROS messages and shipnav records: one file, a rosbag2 directory of MCAP files, or a list.

The files are scanned by :class:`shipnav.io.mcap_scan.McapFile` (which also reads files cut
off by a killed writer); each file's messages are deserialised with a typestore built from
its own schemas, and the topics shipnav knows become records
(:func:`shipnav.io.ros_convert.decode_message`).
"""

from __future__ import annotations

import heapq
import os
import struct
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from shipnav.errors import LogError
from shipnav.io.log_source import TopicInfo
from shipnav.io.mcap_scan import McapFile, first_line
from shipnav.io.real_sensors import RecordAssembler
from shipnav.io.ros_convert import decode_imu_cdr
from shipnav.io.ros_types import schema_text, types_from_definition
from shipnav.records import Record

__all__ = ["LogReader", "TopicInfo", "bag_files", "read_records", "schema_typestore"]


_TYPESTORES: dict[tuple, tuple[Typestore, dict[str, str]]] = {}


def schema_typestore(path: Path, schemas: tuple[tuple[str, str, bytes], ...]) -> tuple[Typestore, dict[str, str]]:
    """A typestore from a file's own schemas, and ``{schema name: why it cannot be used}`` for the others.

    Cached: the files of one bag share their schemas. A schema that does not parse, or
    whose dependencies are missing, leaves out only the topics of that type.
    """
    key = tuple(sorted(schemas))
    cached = _TYPESTORES.get(key)
    if cached is not None:
        return cached
    types: dict = {}
    bad: dict[str, str] = {}
    for name, encoding, data in schemas:
        try:
            types.update(types_from_definition(name, encoding, data.decode("utf-8")))
        except Exception as exc:  # rosbags' parser raises several types
            bad[name] = f"schema {name!r} ({encoding or 'no encoding'}) cannot be parsed: {first_line(exc)}"
    store = get_typestore(Stores.EMPTY)
    try:
        store.register(types)
    except Exception as exc:
        raise LogError(f"{path}: schemas cannot be registered: {first_line(exc)}") from None
    for name, _, _ in schemas:
        if name not in bad:
            try:
                store.generate_msgdef(name, ros_version=2)
            except Exception as exc:
                bad[name] = f"schema {name!r} is incomplete: {first_line(exc)}"
    _TYPESTORES[key] = (store, bad)
    return store, bad


def bag_files(path: Path) -> list[Path]:
    """The MCAP files of a rosbag2 directory: ``metadata.yaml``'s ``relative_file_paths``; without it, the
    directory's one ``.mcap`` file or the parts of one split bag named as rosbag2 names them
    (``DIR_0.mcap``, ``DIR_1.mcap``...); a directory of unrelated logs is refused, not merged."""
    meta = path / "metadata.yaml"
    if meta.is_file():
        from ruamel.yaml import YAML, YAMLError

        try:
            info = YAML(typ="safe").load(meta.read_text(encoding="utf-8"))
            names = info["rosbag2_bagfile_information"]["relative_file_paths"]
        except (YAMLError, OSError, KeyError, TypeError) as exc:
            raise LogError(f"{meta}: not a rosbag2 metadata file: {first_line(exc)}") from None
        files = [path / str(n) for n in names]
        if missing := [f for f in files if not f.is_file()]:
            raise LogError(f"{meta}: lists {missing[0].name}, which does not exist")
        if files:
            return files
    files = sorted(path.glob("*.mcap"))
    if not files:
        raise LogError(f"{path}: directory holds no .mcap files")
    split = [path / f"{path.name}_{i}.mcap" for i in range(len(files))]  # rosbag2's names for the parts of one bag
    if len(files) > 1 and sorted(files) != sorted(split):
        raise LogError(
            f"{path}: directory holds {len(files)} .mcap files ({files[0].name}, {files[1].name}, ...) and no metadata.yaml, "
            f"and they are not the parts of one bag ({path.name}_0.mcap, {path.name}_1.mcap, ...): give one file"
        )
    return sorted(files, key=lambda f: split.index(f)) if len(files) > 1 else files


class LogReader:
    """Reads an MCAP file, a rosbag2 directory (``metadata.yaml`` + several ``.mcap``), or a list of files.

    ``truncated``: a file has no valid end (a killed writer) or is marked incomplete by
    shipnav's writer; ``problems`` says why, one line per file. All complete chunks are
    read either way. ``metadata``: MCAP metadata records by name; ``scenario_toml``:
    the scenario the run was made with, if recorded.
    """

    def __init__(self, path: str | os.PathLike[str] | Sequence[str | os.PathLike[str]]) -> None:
        if isinstance(path, (str, os.PathLike)):
            p = Path(path)
            if not p.exists():
                raise LogError(f"{p}: no such file or directory")
            files = bag_files(p) if p.is_dir() else [p]
            self.path = p
        else:
            files = [Path(f) for f in path]
            if not files:
                raise LogError("no log files given")
            self.path = files[0]
        self._files: list[McapFile] = []
        try:
            for f in files:
                self._files.append(McapFile(f))
        except BaseException:
            self.close()
            raise
        self.paths = tuple(files)
        self._stores: list[Typestore] = []
        self.skipped_topics: dict[str, str] = {}
        self._skipped_types: list[set[str]] = []
        for f in self._files:
            store, bad = schema_typestore(f.path, tuple(f.schemas.values()))
            self._stores.append(store)
            self._skipped_types.append(set(bad))
            for ch in f.channels.values():
                if ch.msgtype in bad:
                    self.skipped_topics.setdefault(ch.topic, bad[ch.msgtype])
                elif not ch.msgtype:
                    self.skipped_topics.setdefault(ch.topic, f"channel {ch.id} has no schema")
        self.format = "rosbag2-mcap" if self.path.is_dir() else "mcap"
        self.dropped: dict[str, int] = {}  # what the last records() left out or noted, by reason
        self.metadata: dict[str, dict[str, str]] = {}
        for f in self._files:
            for name, values in f.metadata.items():
                self.metadata.setdefault(name, values)
        self.problems: list[str] = [f"{f.path}: {f.problem}" for f in self._files if f.problem]
        for f in self._files:
            status = f.metadata.get("shipnav/status")
            if status and status.get("complete") == "false":
                self.problems.append(f"{f.path}: writer interrupted ({status.get('reason', 'no reason given')})")
        self.truncated = bool(self.problems)
        self.scenario_toml: str | None = self.metadata.get("shipnav/scenario", {}).get("toml")

    def close(self) -> None:
        for f in self._files:
            f.close()

    def typestore_of(self, topic: str) -> Typestore:
        """The typestore that deserialises ``topic`` (built from its file's schemas)."""
        for f, store in zip(self._files, self._stores, strict=True):
            if any(ch.topic == topic for ch in f.channels.values()):
                return store
        raise LogError(f"{self.path}: no topic {topic}")

    def __enter__(self) -> LogReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def topics(self) -> dict[str, TopicInfo]:
        """Topic name -> :class:`TopicInfo` of the readable topics (not :attr:`skipped_topics`), over all files, sorted by name."""
        acc: dict[str, list[Any]] = {}
        for f in self._files:
            for ch in f.channels.values():
                if ch.topic in self.skipped_topics:
                    continue
                entry = acc.setdefault(ch.topic, [ch.msgtype, 0, None, None])
                entry[1] += ch.count
                if ch.first_ns is not None:
                    entry[2] = ch.first_ns if entry[2] is None else min(entry[2], ch.first_ns)
                    entry[3] = ch.last_ns if entry[3] is None else max(entry[3], ch.last_ns)
        return {name: TopicInfo(*acc[name]) for name in sorted(acc)}

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[tuple[str, str, int, int, Any]]:
        """``(topic, msgtype, log_time_ns, publish_time_ns, msg)`` in log-time order, messages deserialised."""
        for topic, msgtype, log_ns, pub_ns, data, store in self._raw(topics):
            yield topic, msgtype, log_ns, pub_ns, self._deserialize(store, data, msgtype, topic, log_ns)

    def records(
        self, topics: Iterable[str] | None = None, topic_map: dict[str, str] | None = None, imu_rotation: np.ndarray | None = None
    ) -> Iterator[Record]:
        """Records from the topics shipnav knows, in log-time order.

        ``topic_map`` maps a role (``imu``, ``gps``, ``ship_gps``, ``tag``, ``image``,
        ``camera_info``, ... see :data:`shipnav.io.ros_convert.ROLE_TOPICS`) to the topic
        that holds it, e.g. ``{"imu": "/mavros/imu/data"}``; ``topics`` restricts to
        those topic names. Derived views (``/tf``, ``/estimate/quad``...) are not read.
        """
        present = {n: t.msgtype for n, t in self.topics().items()}
        assembler = RecordAssembler.for_log(
            present, topics, topic_map, imu_rotation, str(self.path), lambda: (m for *_, m in self.messages(["/tf_static"]))
        )
        self.dropped = assembler.dropped
        for topic, msgtype, log_ns, pub_ns, data, store in self._raw(assembler.topics):
            if (
                msgtype == _IMU
                and topic != assembler.attitude_topic
                and _standard(store, _IMU)
                and (fast := decode_imu_cdr(data)) is not None
            ):  # the simulator's IMU stream, decoded without deserialising
                record = assembler.take("imu", topic, fast, _imu_frame(data))
            else:
                record = assembler.message(topic, msgtype, self._deserialize(store, data, msgtype, topic, log_ns), log_ns, pub_ns)
            if record is not None:
                yield record

    def _raw(self, topics: Iterable[str] | None) -> Iterator[tuple[str, str, int, int, bytes, Typestore]]:
        wanted = None if topics is None else set(topics)
        streams = []
        skipped = self.skipped_topics
        for i, f in enumerate(self._files):
            ids = {cid for cid, ch in f.channels.items() if ch.topic not in skipped and (wanted is None or ch.topic in wanted)}
            if not ids:
                continue
            streams.append(_tag_file(i, f.iter_raw(ids)))
        merged = heapq.merge(*streams) if len(streams) > 1 else (streams[0] if streams else iter(()))
        for log_ns, i, _, _, cid, pub_ns, data in merged:
            f = self._files[i]
            ch = f.channels[cid]
            yield ch.topic, ch.msgtype, log_ns, pub_ns, data, self._stores[i]

    def _deserialize(self, store: Typestore, data: bytes, msgtype: str, topic: str, log_ns: int) -> Any:
        try:
            return store.deserialize_cdr(data, msgtype)
        except Exception as exc:  # rosbags raises several types for bad data
            raise LogError(f"{self.path}: {topic}: message at log time {log_ns} is not a valid {msgtype}: {first_line(exc)}") from None


_IMU = "sensor_msgs/msg/Imu"


def _imu_frame(data: bytes) -> str:
    """The ``header.frame_id`` of a little-endian CDR Imu (after the encapsulation, sec and nanosec)."""
    (n,) = struct.unpack_from("<I", data, 12)
    return bytes(data[16 : 16 + max(n - 1, 0)]).decode("utf-8", "replace")


_STANDARD: dict[tuple[int, str], bool] = {}


def _standard(store: Typestore, msgtype: str) -> bool:
    """Whether a file's definition of ``msgtype`` (with dependencies) is shipnav's, so that a fast decoder applies."""
    key = (id(store), msgtype)
    known = _STANDARD.get(key)
    if known is None:
        known = _STANDARD[key] = store.generate_msgdef(msgtype, ros_version=2)[0] == schema_text(msgtype)
    return known


def _tag_file(i: int, raw: Iterator[tuple[int, int, int, int, int, bytes]]) -> Iterator[tuple[int, int, int, int, int, int, bytes]]:
    for log_ns, order, seq, cid, pub_ns, data in raw:
        yield log_ns, i, order, seq, cid, pub_ns, data


def read_records(
    path: str | os.PathLike[str] | Sequence[str | os.PathLike[str]],
    topics: Iterable[str] | None = None,
    topic_map: dict[str, str] | None = None,
) -> list[Record]:
    """All records of a log, in log-time order (see :meth:`LogReader.records`)."""
    with LogReader(path) as reader:
        return list(reader.records(topics, topic_map))
