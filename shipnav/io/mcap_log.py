"""MCAP logs of shipnav records as ROS 2 messages: writer, reader, and the summary ``shipnav info`` prints.

Files follow the MCAP ``ros2`` profile as rosbag2 writes it: ``ros2msg`` schemas (the
full definition with every dependency), CDR messages, zstd-compressed chunks, message
and chunk indexes, and a summary with statistics. Topics, types and frames are listed
in docs/topics.md and :mod:`shipnav.io.ros_convert`.

Nothing lost, nothing overwritten:

- :class:`LogWriter` writes ``<path>.partial`` and renames it to ``path`` when closed
  (refusing an existing ``path`` or ``.partial`` unless ``force``). Chunks are closed
  and flushed to the operating system every ``chunk_duration_s`` of log time.
- An exception or Ctrl-C inside ``with LogWriter(...)`` still finishes and renames the
  file, with metadata ``shipnav/status`` = ``{complete: false, reason: ...}``.
- A killed writer (SIGKILL, SIGTERM, power loss) leaves ``<path>.partial``: an MCAP
  without summary or footer, whose complete chunks (all data up to about one chunk
  duration before the kill) :class:`LogReader` reads, with ``truncated = True``.

The reader scans the data section itself (it does not need the summary), so it reads
complete files, truncated files and files written by other tools (rosbag2, rosbags,
Foxglove) alike, and yields messages in log-time order even where chunks overlap.
"""

from __future__ import annotations

import heapq
import mmap
import os
import struct
import zlib
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import zstandard
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from shipnav import __version__
from shipnav.errors import LogError
from shipnav.frames import Transform
from shipnav.io.mcap_write import ChunkedMcapWriter
from shipnav.io.ros_convert import ROLE_TOPICS, ROLE_TYPES, decode_imu_cdr, decode_message, encode_record, encode_static_tf
from shipnav.io.ros_types import schema_text, typestore
from shipnav.records import NS_PER_S, Record

__all__ = ["LogInfo", "LogReader", "LogWriter", "TopicInfo", "log_info", "read_records"]

MCAP_MAGIC = b"\x89MCAP0\r\n"
PARTIAL_SUFFIX = ".partial"
_MAX_CHUNK_BYTES = 16 << 20  # a chunk also closes at this size (images)

_OP_HEADER = 0x01
_OP_FOOTER = 0x02
_OP_SCHEMA = 0x03
_OP_CHANNEL = 0x04
_OP_MESSAGE = 0x05
_OP_CHUNK = 0x06
_OP_METADATA = 0x0C
_OP_DATA_END = 0x0F

_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_RECORD = struct.Struct("<BQ")
_MESSAGE = struct.Struct("<HIQQ")
_CHUNK = struct.Struct("<QQQI")
_FOOTER = struct.Struct("<BQQQI")


# ============================================================================= writer


class LogWriter:
    """Writes records to an MCAP file (``ros2`` profile); use as a context manager.

    ``scenario_toml`` goes into metadata ``shipnav/scenario`` (key ``toml``),
    ``metadata`` (free-form strings) into ``shipnav/run``. Each record becomes the
    messages of :func:`shipnav.io.ros_convert.encode_record` (its topic, plus derived
    views such as ``/tf`` for truth and ``/estimate/*`` for estimates).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        force: bool = False,
        scenario_toml: str | None = None,
        metadata: dict[str, str] | None = None,
        chunk_duration_s: float = 1.0,
    ) -> None:
        self.path = Path(path)
        self.partial_path = self.path.with_name(self.path.name + PARTIAL_SUFFIX)
        self._force = force
        if not chunk_duration_s > 0.0:
            raise LogError(f"{self.path}: chunk_duration_s must be > 0, got {chunk_duration_s!r}")
        run_meta = {"shipnav_version": __version__, **(metadata or {})}
        for key, value in run_meta.items():
            if not isinstance(key, str) or not isinstance(value, str):
                raise LogError(f"{self.path}: metadata must map str to str, got {key!r}: {value!r}")
        if self.path.is_dir():
            raise LogError(f"{self.path}: is a directory, expected a file name for the log")
        if self.path.exists() and not force:
            raise LogError(f"{self.path}: exists; refusing to overwrite it (use --force)")
        if not self.path.parent.is_dir():
            raise LogError(f"{self.path}: directory {self.path.parent} does not exist")
        try:
            self._stream: BinaryIO = open(self.partial_path, "wb" if force else "xb")  # noqa: SIM115 (closed in close())
        except FileExistsError:
            raise LogError(f"{self.partial_path}: exists (left by an interrupted run?); remove it or use --force") from None
        except OSError as exc:
            raise LogError(f"{self.partial_path}: cannot create: {exc.strerror}") from None
        self._chunk_ns = max(1, round(chunk_duration_s * NS_PER_S))
        self._chunk_end_ns = -1
        self._channels: dict[str, tuple[int, str]] = {}
        self._schemas: dict[str, int] = {}
        self._closed = False
        self._w = ChunkedMcapWriter(self._stream, chunk_size=_MAX_CHUNK_BYTES)
        self._w.start(profile="ros2", library=f"shipnav {__version__}")
        self._w.add_metadata("shipnav/run", run_meta)
        if scenario_toml is not None:
            self._w.add_metadata("shipnav/scenario", {"toml": scenario_toml})

    # -- writing

    def write(self, record: Record, *, topic: str | None = None) -> None:
        """Log one record (``topic`` overrides its default topic; derived views keep theirs)."""
        if self._closed:
            raise LogError(f"{self.path}: write after close")
        channels, w = self._channels, self._w
        for name, msgtype, log_ns, pub_ns, data in encode_record(record, topic):
            channel = channels.get(name)
            if channel is None or channel[1] != msgtype:
                channel = self._channel(name, msgtype)
            if log_ns >= self._chunk_end_ns:
                self._next_chunk(log_ns)
            w.add_message(channel[0], log_ns, pub_ns, data)

    def write_static_tf(self, stamp_ns: int, T_Q_C: Transform) -> None:
        """``/tf_static``: the camera mounting ``base_link -> camera`` (write once, at the start)."""
        if self._closed:
            raise LogError(f"{self.path}: write after close")
        self._add(*encode_static_tf(stamp_ns, T_Q_C))

    def write_message(self, topic: str, msgtype: str, msg: Any, *, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Log a ROS message object of shipnav's typestore (:func:`shipnav.io.ros_types.typestore`) as it is."""
        if self._closed:
            raise LogError(f"{self.path}: write after close")
        if log_time_ns < 0:
            raise LogError(f"{self.path}: {topic}: log_time_ns must be >= 0, got {log_time_ns!r}")
        try:
            data = typestore().serialize_cdr(msg, msgtype)
        except Exception as exc:  # rosbags raises several types for a bad message or type name
            raise LogError(f"{self.path}: {topic}: cannot serialise as {msgtype}: {exc}") from None
        self._add(topic, msgtype, int(log_time_ns), int(log_time_ns if publish_time_ns is None else publish_time_ns), data)

    def _add(self, topic: str, msgtype: str, log_ns: int, pub_ns: int, data: bytes | memoryview) -> None:
        channel = self._channels.get(topic)
        if channel is None or channel[1] != msgtype:
            channel = self._channel(topic, msgtype)
        if log_ns >= self._chunk_end_ns:
            self._next_chunk(log_ns)
        self._w.add_message(channel[0], log_ns, pub_ns, data)

    def _next_chunk(self, log_ns: int) -> None:
        # Close the chunk every chunk_duration_s of log time, so that a killed run loses little.
        if self._chunk_end_ns >= 0:
            self._w.flush()
        self._chunk_end_ns = log_ns + self._chunk_ns

    def _channel(self, topic: str, msgtype: str) -> tuple[int, str]:
        """The channel of ``topic`` (registered with its schema on first use); a topic keeps one type."""
        channel = self._channels.get(topic)
        if channel is not None:
            if channel[1] != msgtype:
                raise LogError(f"{self.path}: topic {topic} has type {channel[1]}, cannot also log {msgtype} on it")
            return channel
        schema_id = self._schemas.get(msgtype)
        if schema_id is None:
            schema_id = self._w.register_schema(msgtype, "ros2msg", schema_text(msgtype).encode("utf-8"))
            self._schemas[msgtype] = schema_id
        channel = (self._w.register_channel(topic, "cdr", schema_id), msgtype)
        self._channels[topic] = channel
        return channel

    # -- closing

    def close(self, *, interrupted: str | None = None) -> None:
        """Finish the file (summary, statistics, footer), then rename ``.partial`` to the final path.

        ``interrupted`` (a reason) marks the log incomplete in metadata ``shipnav/status``.
        """
        if self._closed:
            return
        self._closed = True
        status = {"complete": "true"} if interrupted is None else {"complete": "false", "reason": interrupted}
        try:
            self._w.add_metadata("shipnav/status", status)
            self._w.finish()
            self._stream.flush()
            os.fsync(self._stream.fileno())
        except OSError as exc:
            raise LogError(f"{self.partial_path}: cannot finish the log: {exc.strerror}; data so far is in this file") from None
        finally:
            self._stream.close()
        try:
            if self._force:
                os.replace(self.partial_path, self.path)
            else:
                os.link(self.partial_path, self.path)  # fails if the path appeared meanwhile: never clobber
                os.unlink(self.partial_path)
        except FileExistsError:
            raise LogError(f"{self.path}: appeared while the log was written; the log is in {self.partial_path}") from None
        except OSError as exc:
            raise LogError(f"{self.path}: cannot rename {self.partial_path}: {exc.strerror}") from None

    def __enter__(self) -> LogWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: object) -> None:
        self.close(interrupted=None if exc_type is None else exc_type.__name__)


# ============================================================================= reading one file


@dataclass(slots=True)
class _Channel:
    id: int
    topic: str
    msgtype: str
    encoding: str
    count: int = 0
    first_ns: int | None = None
    last_ns: int | None = None


@dataclass(slots=True)
class _Chunk:
    order: int
    start_ns: int
    end_ns: int
    offset: int  # of the compressed records
    length: int
    compression: str
    uncompressed_size: int
    channel_ids: set[int] = field(default_factory=set)


def _str(buf: Any, pos: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    return bytes(buf[pos + 4 : pos + 4 + n]).decode("utf-8"), pos + 4 + n


def _str_map(buf: Any, pos: int) -> tuple[dict[str, str], int]:
    (n,) = _U32.unpack_from(buf, pos)
    end = pos + 4 + n
    pos += 4
    out: dict[str, str] = {}
    while pos < end:
        key, pos = _str(buf, pos)
        out[key], pos = _str(buf, pos)
    return out, end


def _first_line(exc: BaseException, limit: int = 160) -> str:
    """An exception's message on one line (multi-line parser messages joined), at most ``limit`` characters."""
    text = " ".join(line.strip() for line in str(exc).splitlines() if line.strip()) or type(exc).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."


class _McapFile:
    """One MCAP file, scanned once at open: schemas, channels, chunks, metadata, per-channel counts."""

    def __init__(self, path: Path) -> None:
        self.path = path
        try:
            self._file = open(path, "rb")  # noqa: SIM115 (closed in close())
        except FileNotFoundError:
            raise LogError(f"{path}: no such file") from None
        except IsADirectoryError:
            raise LogError(f"{path}: is a directory without MCAP files") from None
        except OSError as exc:
            raise LogError(f"{path}: cannot open: {exc.strerror}") from None
        size = os.fstat(self._file.fileno()).st_size
        if size < len(MCAP_MAGIC):
            self._file.close()
            raise LogError(f"{path}: not an MCAP file ({size} bytes, no MCAP magic)")
        self._buf = mmap.mmap(self._file.fileno(), 0, access=mmap.ACCESS_READ)
        self.size = size
        self.schemas: dict[int, tuple[str, str, bytes]] = {}  # id -> (name, encoding, data)
        self.channels: dict[int, _Channel] = {}
        self.chunks: list[_Chunk] = []
        self.loose: list[tuple[int, int, int]] = []  # messages outside chunks: (log_ns, record pos, length)
        self.metadata: dict[str, dict[str, str]] = {}
        self.problem: str | None = None  # why the file is truncated, if it is
        self.profile = ""
        self.library = ""
        try:
            self._scan()
        except BaseException:
            self.close()
            raise
        self.store = _typestore_for(path, tuple(self.schemas.values()))

    def close(self) -> None:
        if not self._buf.closed:
            self._buf.close()
        self._file.close()

    # -- pass 1

    def _scan(self) -> None:
        buf, size = self._buf, self.size
        if buf[:8] != MCAP_MAGIC:
            raise LogError(f"{self.path}: not an MCAP file (bad magic)")
        pos = 8
        if size < pos + 9 or buf[pos] != _OP_HEADER:
            raise LogError(f"{self.path}: truncated MCAP: no header record")
        _, length = _RECORD.unpack_from(buf, pos)
        if pos + 9 + length > size:
            raise LogError(f"{self.path}: truncated MCAP: header record cut off")
        try:
            self.profile, p = _str(buf, pos + 9)
            self.library, _ = _str(buf, p)
        except (struct.error, UnicodeDecodeError):
            raise LogError(f"{self.path}: corrupt MCAP header record") from None
        if self.profile != "ros2":
            raise LogError(f"{self.path}: MCAP profile is {self.profile!r}, expected 'ros2' (a ROS 2 log)")
        pos += 9 + length
        saw_data_end = False
        while pos < size:
            if pos + 9 > size:
                self.problem = f"cut off at byte {pos} of {size} (writer killed?)"
                break
            opcode, length = _RECORD.unpack_from(buf, pos)
            body = pos + 9
            end = body + length
            if end > size:
                self.problem = f"cut off inside a record at byte {pos} of {size} (writer killed?)"
                break
            try:
                if self._record(opcode, body, end, length):
                    saw_data_end = opcode == _OP_DATA_END
                    break
            except (LogError, struct.error, UnicodeDecodeError, ValueError) as exc:
                detail = str(exc) if isinstance(exc, LogError) else f"corrupt record at byte {pos}: {_first_line(exc)}"
                self.problem = detail.removeprefix(f"{self.path}: ")
                break
            pos = end
        else:
            self.problem = "ends without a data-end record (writer interrupted?)"
        if self.problem is None and not (saw_data_end and self._has_footer()):
            self.problem = "no footer at the end (writer interrupted?)"

    def _record(self, opcode: int, body: int, end: int, length: int) -> bool:
        """Take in one top-level record; True at the end of the data section."""
        buf = self._buf
        if opcode == _OP_CHUNK:
            self._scan_chunk(body, end)
        elif opcode in (_OP_SCHEMA, _OP_CHANNEL):
            self._schema_or_channel(opcode, buf, body)
        elif opcode == _OP_MESSAGE:
            cid, _, log_ns, _ = _MESSAGE.unpack_from(buf, body)
            self._count(cid, log_ns)
            self.loose.append((log_ns, body, length))
        elif opcode == _OP_METADATA:
            name, p = _str(buf, body)
            self.metadata.setdefault(name, _str_map(buf, p)[0])
        return opcode in (_OP_DATA_END, _OP_FOOTER)

    def _has_footer(self) -> bool:
        buf, size = self._buf, self.size
        tail = _FOOTER.size + len(MCAP_MAGIC)
        if size < 8 + tail or buf[size - 8 : size] != MCAP_MAGIC:
            return False
        opcode, length, _, _, _ = _FOOTER.unpack_from(buf, size - tail)
        return opcode == _OP_FOOTER and length == 20

    def _schema_or_channel(self, opcode: int, buf: Any, body: int) -> None:
        (rid,) = _U16.unpack_from(buf, body)
        if opcode == _OP_SCHEMA:
            name, p = _str(buf, body + 2)
            encoding, p = _str(buf, p)
            (n,) = _U32.unpack_from(buf, p)
            self.schemas.setdefault(rid, (name, encoding, bytes(buf[p + 4 : p + 4 + n])))
            return
        if rid in self.channels:
            return
        (schema_id,) = _U16.unpack_from(buf, body + 2)
        topic, p = _str(buf, body + 4)
        encoding, _ = _str(buf, p)
        schema = self.schemas.get(schema_id)
        self.channels[rid] = _Channel(rid, topic, schema[0] if schema else "", encoding)

    def _count(self, cid: int, log_ns: int) -> None:
        channel = self.channels.get(cid)
        if channel is None:
            raise LogError(f"{self.path}: message on unknown channel id {cid}")
        channel.count += 1
        if channel.first_ns is None or log_ns < channel.first_ns:
            channel.first_ns = log_ns
        if channel.last_ns is None or log_ns > channel.last_ns:
            channel.last_ns = log_ns

    def _scan_chunk(self, body: int, end: int) -> None:
        buf = self._buf
        start_ns, end_ns, usize, crc = _CHUNK.unpack_from(buf, body)
        compression, p = _str(buf, body + _CHUNK.size)
        (n,) = _U64.unpack_from(buf, p)
        if p + 8 + n > end:
            raise LogError(f"corrupt chunk at byte {body - 9}")
        chunk = _Chunk(len(self.chunks), start_ns, end_ns, p + 8, n, compression, usize)
        data = self._chunk_data(chunk, check_crc=crc)
        messages: list[tuple[int, int]] = []
        pos, size = 0, len(data)
        while pos < size:
            opcode, length = _RECORD.unpack_from(data, pos)
            rbody = pos + 9
            if rbody + length > size:
                raise LogError(f"corrupt chunk at byte {body - 9}: a record overruns it")
            if opcode == _OP_MESSAGE:
                cid, _, log_ns, _ = _MESSAGE.unpack_from(data, rbody)
                messages.append((cid, log_ns))
            elif opcode in (_OP_SCHEMA, _OP_CHANNEL):
                self._schema_or_channel(opcode, data, rbody)
            pos = rbody + length
        for cid, log_ns in messages:  # counted only once the whole chunk has been read
            self._count(cid, log_ns)
            chunk.channel_ids.add(cid)
        self.chunks.append(chunk)

    def _chunk_data(self, chunk: _Chunk, check_crc: int = 0) -> bytes:
        raw = self._buf[chunk.offset : chunk.offset + chunk.length]
        try:
            if chunk.compression == "zstd":
                data = zstandard.ZstdDecompressor().decompress(raw, max_output_size=chunk.uncompressed_size)
            elif chunk.compression == "lz4":
                import lz4.frame  # optional: only needed for lz4 logs

                data = lz4.frame.decompress(raw)
            elif chunk.compression == "":
                data = raw
            else:
                raise LogError(f"chunk compression {chunk.compression!r} not supported (zstd, lz4 or none)")
        except ImportError:
            raise LogError("lz4-compressed chunk: install the 'lz4' package to read it") from None
        except (zstandard.ZstdError, OverflowError, MemoryError) as exc:  # damaged bytes, or a damaged uncompressed size
            raise LogError(f"corrupt chunk at byte {chunk.offset}: {_first_line(exc)}") from None
        if len(data) != chunk.uncompressed_size or (check_crc and zlib.crc32(data) != check_crc):
            raise LogError(f"corrupt chunk at byte {chunk.offset} (size or CRC mismatch)")
        return data

    # -- pass 2

    def iter_raw(self, channel_ids: set[int] | None) -> Iterator[tuple[int, int, int, int, int, bytes]]:
        """``(log_ns, chunk order, index in chunk, channel_id, publish_ns, data)`` in log-time order.

        Chunks may overlap in time (a message is logged at its stamp, which can precede
        messages written before it), so chunks are opened in order of their start time
        and their messages merged through a heap: a message is yielded only once no
        chunk still unopened can hold an earlier one.
        """
        sources: list[tuple[int, int, Any]] = []
        if self.loose:
            sources.append((min(t for t, _, _ in self.loose), -1, None))
        sources.extend((c.start_ns, c.order, c) for c in self.chunks if channel_ids is None or not channel_ids.isdisjoint(c.channel_ids))
        sources.sort(key=lambda s: (s[0], s[1]))
        heap: list[tuple[int, int, int, int, int, bytes]] = []
        i = 0
        while i < len(sources) or heap:
            if i < len(sources) and (not heap or heap[0][0] >= sources[i][0]):
                self._load(sources[i], channel_ids, heap)
                i += 1
                continue
            yield heapq.heappop(heap)

    def _load(self, source: tuple[int, int, Any], channel_ids: set[int] | None, heap: list) -> None:
        _, order, chunk = source
        if chunk is None:
            items = [(self._buf, body, length) for _, body, length in self.loose]
        else:
            data = self._chunk_data(chunk)
            items = []
            pos, size = 0, len(data)
            while pos + 9 <= size:
                opcode, length = _RECORD.unpack_from(data, pos)
                if opcode == _OP_MESSAGE:
                    items.append((data, pos + 9, length))
                pos += 9 + length
        for seq, (buf, body, length) in enumerate(items):
            cid, _, log_ns, pub_ns = _MESSAGE.unpack_from(buf, body)
            if channel_ids is None or cid in channel_ids:
                heapq.heappush(heap, (log_ns, order + 1, seq, cid, pub_ns, bytes(buf[body + _MESSAGE.size : body + length])))


_TYPESTORES: dict[tuple, Typestore] = {}


def _typestore_for(path: Path, schemas: tuple[tuple[str, str, bytes], ...]) -> Typestore:
    """A typestore from the file's own schemas (cached: the files of one bag share them)."""
    key = tuple(sorted(schemas))
    store = _TYPESTORES.get(key)
    if store is not None:
        return store
    types: dict = {}
    sep = "=" * 80 + "\n"
    for name, encoding, data in schemas:
        try:
            text = data.decode("utf-8")
            if encoding == "ros2msg":
                types.update(get_types_from_msg(text, name))
            elif encoding == "ros2idl":
                parts = text.split(sep)[1:] if text.startswith(f"{sep}IDL: ") else [f"IDL: {name}\n{text}"]
                for part in parts:
                    types.update(get_types_from_idl(part.split("\n", 1)[1]))
            elif encoding == "" and name in typestore().fielddefs:
                types[name] = typestore().fielddefs[name]
            else:
                raise LogError(f"schema encoding {encoding!r} is not ros2msg or ros2idl")
        except LogError as exc:
            raise LogError(f"{path}: schema {name!r}: {exc}") from None
        except Exception as exc:  # rosbags' parser raises several types
            raise LogError(f"{path}: schema {name!r} cannot be parsed: {_first_line(exc)}") from None
    store = get_typestore(Stores.EMPTY)
    try:
        store.register(types)
    except Exception as exc:
        raise LogError(f"{path}: schemas cannot be parsed: {_first_line(exc)}") from None
    _TYPESTORES[key] = store
    return store


# ============================================================================= reader


@dataclass(frozen=True, slots=True)
class TopicInfo:
    """One topic of a log: type, message count, first and last log time."""

    msgtype: str
    count: int
    first_ns: int | None
    last_ns: int | None

    @property
    def rate_hz(self) -> float | None:
        """Mean rate ``(count - 1) / (last - first)``; None with fewer than two messages or no time span."""
        if self.count < 2 or self.first_ns is None or self.last_ns is None or self.last_ns <= self.first_ns:
            return None
        return (self.count - 1) * NS_PER_S / (self.last_ns - self.first_ns)


def _bag_files(path: Path) -> list[Path]:
    """The MCAP files of a rosbag2 directory: ``metadata.yaml``'s ``relative_file_paths``, else every ``*.mcap``."""
    meta = path / "metadata.yaml"
    if meta.is_file():
        from ruamel.yaml import YAML, YAMLError

        try:
            info = YAML(typ="safe").load(meta.read_text(encoding="utf-8"))
            names = info["rosbag2_bagfile_information"]["relative_file_paths"]
        except (YAMLError, OSError, KeyError, TypeError) as exc:
            raise LogError(f"{meta}: not a rosbag2 metadata file: {_first_line(exc)}") from None
        files = [path / str(n) for n in names]
        if missing := [f for f in files if not f.is_file()]:
            raise LogError(f"{meta}: lists {missing[0].name}, which does not exist")
        if files:
            return files
    files = sorted(path.glob("*.mcap"))
    if not files:
        raise LogError(f"{path}: directory holds no .mcap files")
    return files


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
            files = _bag_files(p) if p.is_dir() else [p]
            self.path = p
        else:
            files = [Path(f) for f in path]
            if not files:
                raise LogError("no log files given")
            self.path = files[0]
        self._files: list[_McapFile] = []
        try:
            for f in files:
                self._files.append(_McapFile(f))
        except BaseException:
            self.close()
            raise
        self.paths = tuple(files)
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

    def __enter__(self) -> LogReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def topics(self) -> dict[str, TopicInfo]:
        """Topic name -> :class:`TopicInfo`, over all files, sorted by name."""
        acc: dict[str, list[Any]] = {}
        for f in self._files:
            for ch in f.channels.values():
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

    def records(self, topics: Iterable[str] | None = None, topic_map: dict[str, str] | None = None) -> Iterator[Record]:
        """Records from the topics shipnav knows, in log-time order.

        ``topic_map`` maps a role (``imu``, ``gps``, ``ship_gps``, ``tag``, ``image``,
        ``camera_info``, ... see :data:`shipnav.io.ros_convert.ROLE_TOPICS`) to the topic
        that holds it, e.g. ``{"imu": "/mavros/imu/data"}``; ``topics`` restricts to
        those topic names. Derived views (``/tf``, ``/estimate/quad``...) are not read.
        """
        roles = dict(ROLE_TOPICS)
        for role, topic in (topic_map or {}).items():
            if role not in roles:
                raise LogError(f"topic_map: unknown role {role!r}; known roles: {', '.join(ROLE_TOPICS)}")
            roles[role] = topic
        by_topic = {topic: role for role, topic in roles.items()}
        wanted = set(by_topic) if topics is None else set(topics) & set(by_topic)
        present = self.topics()
        for topic in sorted(wanted & set(present)):
            msgtype = present[topic].msgtype
            accepted = ROLE_TYPES[by_topic[topic]]
            if msgtype not in accepted:
                raise LogError(f"{self.path}: topic {topic} ({by_topic[topic]}) has type {msgtype}, expected {' or '.join(accepted)}")
        for topic, msgtype, log_ns, pub_ns, data, store in self._raw(wanted):
            if msgtype == _IMU and _standard(store, _IMU) and (fast := decode_imu_cdr(data)) is not None:
                yield fast
                continue
            msg = self._deserialize(store, data, msgtype, topic, log_ns)
            try:
                yield decode_message(by_topic[topic], msg, log_ns, pub_ns)
            except LogError as exc:
                raise LogError(f"{self.path}: {topic} at log time {log_ns}: {exc}") from None

    def _raw(self, topics: Iterable[str] | None) -> Iterator[tuple[str, str, int, int, bytes, Typestore]]:
        wanted = None if topics is None else set(topics)
        streams = []
        for i, f in enumerate(self._files):
            ids = None if wanted is None else {cid for cid, ch in f.channels.items() if ch.topic in wanted}
            if ids is not None and not ids:
                continue
            streams.append(_tag_file(i, f.iter_raw(ids)))
        merged = heapq.merge(*streams) if len(streams) > 1 else (streams[0] if streams else iter(()))
        for log_ns, i, _, _, cid, pub_ns, data in merged:
            f = self._files[i]
            ch = f.channels[cid]
            yield ch.topic, ch.msgtype, log_ns, pub_ns, data, f.store

    def _deserialize(self, store: Typestore, data: bytes, msgtype: str, topic: str, log_ns: int) -> Any:
        try:
            return store.deserialize_cdr(data, msgtype)
        except Exception as exc:  # rosbags raises several types for bad data
            raise LogError(f"{self.path}: {topic}: message at log time {log_ns} is not a valid {msgtype}: {_first_line(exc)}") from None


_IMU = "sensor_msgs/msg/Imu"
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


# ============================================================================= info


@dataclass(frozen=True, slots=True)
class LogInfo:
    """What ``shipnav info`` prints: like ``ros2 bag info``, plus each topic's mean rate."""

    paths: tuple[str, ...]
    message_count: int
    start_ns: int | None
    end_ns: int | None
    topics: dict[str, TopicInfo]
    truncated: bool
    problems: tuple[str, ...]
    metadata: dict[str, dict[str, str]]
    size_bytes: int

    @property
    def duration_ns(self) -> int:
        return 0 if self.start_ns is None or self.end_ns is None else self.end_ns - self.start_ns

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (times in ns and s, rates in Hz)."""
        return {
            "files": list(self.paths),
            "size_bytes": self.size_bytes,
            "message_count": self.message_count,
            "start_ns": self.start_ns,
            "end_ns": self.end_ns,
            "duration_ns": self.duration_ns,
            "duration_s": self.duration_ns / NS_PER_S,
            "truncated": self.truncated,
            "problems": list(self.problems),
            "topics": [
                {
                    "name": name,
                    "type": t.msgtype,
                    "count": t.count,
                    "first_ns": t.first_ns,
                    "last_ns": t.last_ns,
                    "rate_hz": t.rate_hz,
                }
                for name, t in self.topics.items()
            ],
            "metadata": self.metadata,
        }


def log_info(path: str | os.PathLike[str] | Sequence[str | os.PathLike[str]]) -> LogInfo:
    """Summarise a ROS 2 MCAP log (any writer's): duration, start/end, per topic type, count and rate."""
    with LogReader(path) as reader:
        topics = reader.topics()
        firsts = [t.first_ns for t in topics.values() if t.first_ns is not None]
        lasts = [t.last_ns for t in topics.values() if t.last_ns is not None]
        return LogInfo(
            paths=tuple(str(p) for p in reader.paths),
            message_count=sum(t.count for t in topics.values()),
            start_ns=min(firsts) if firsts else None,
            end_ns=max(lasts) if lasts else None,
            topics=topics,
            truncated=reader.truncated,
            problems=tuple(reader.problems),
            metadata=reader.metadata,
            size_bytes=sum(p.stat().st_size for p in reader.paths),
        )
