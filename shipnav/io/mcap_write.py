"""A lean chunked MCAP writer: the file layout of ``mcap.writer.Writer``, without its per-message cost.

mcap's ``Writer.add_message`` builds a ``Message`` object and writes it field by field
into a ``BytesIO`` (about 25 us a message under load); a closed-loop run writes over a
hundred thousand messages. Here a message is one :class:`struct.Struct` pack appended to
the open chunk's ``bytearray``, and its message-index entry two integers appended to a
list; everything written once per chunk or once per file (chunk, chunk and message
indexes, schemas, channels, metadata, statistics, summary, summary offsets, footer)
uses mcap's own record classes, so the layout is the one ``mcap.writer.Writer``
writes (``IndexType.ALL``, repeated schemas and channels, statistics, summary offsets,
summary CRC; no data-section CRC):

- schema and channel records go into the chunk that is open when they are registered,
  before the first message that uses them, so every chunk is readable on its own;
- a chunk is compressed with zstd and written, followed by one message index per
  channel (in the order the channels first appear in the chunk), when :meth:`flush` is
  called or the chunk passes ``chunk_size`` bytes.
"""

from __future__ import annotations

import struct
import zlib
from typing import BinaryIO

import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

__all__ = ["ChunkedMcapWriter"]

MCAP_MAGIC = b"\x89MCAP0\r\n"
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")  # opcode, record length, channel id, sequence, log time, publish time
_MESSAGE_FIXED = 2 + 4 + 8 + 8
_MESSAGE_INDEX_HEAD = struct.Struct("<BQHI")  # opcode, record length, channel id, byte length of the entries
_FOOTER_HEAD = struct.Struct("<BQQQ")


class ChunkedMcapWriter:
    """Writes an MCAP file to ``stream``: :meth:`start`, registrations and messages, :meth:`finish`.

    ``add_message`` takes the channel id returned by :meth:`register_channel`; log times
    are unsigned nanoseconds (any order). The stream is only written and flushed, never
    closed.
    """

    def __init__(self, stream: BinaryIO, *, chunk_size: int = 1 << 20, compression_level: int = 3) -> None:
        self._stream = stream
        self._pos = 0  # bytes written to the stream
        self._chunk_size = chunk_size
        self._compressor = zstandard.ZstdCompressor(level=compression_level)
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._channel_counts: dict[int, int] = {}
        self._metadata_count = 0
        self._start_ns: int | None = None
        self._end_ns = 0
        self._new_chunk()

    # -- chunk in progress

    def _new_chunk(self) -> None:
        self._chunk = bytearray()
        self._index: dict[int, list[int]] = {}  # channel id -> [log_ns, offset, log_ns, offset, ...]
        self._chunk_start_ns: int | None = None
        self._chunk_end_ns = 0

    def add_message(self, channel_id: int, log_ns: int, publish_ns: int, data: bytes | bytearray | memoryview) -> None:
        """Append one message record to the open chunk (and close the chunk once it passes ``chunk_size``)."""
        chunk = self._chunk
        entries = self._index.get(channel_id)
        if entries is None:
            entries = self._index[channel_id] = []
        entries.append(log_ns)
        entries.append(len(chunk))
        chunk += _MESSAGE_HEAD.pack(Opcode.MESSAGE, _MESSAGE_FIXED + len(data), channel_id, 0, log_ns, publish_ns)
        chunk += data
        start = self._chunk_start_ns
        if start is None:
            self._chunk_start_ns = self._chunk_end_ns = log_ns
        elif log_ns > self._chunk_end_ns:
            self._chunk_end_ns = log_ns
        elif log_ns < start:
            self._chunk_start_ns = log_ns
        if len(chunk) > self._chunk_size:
            self._finish_chunk()

    def _finish_chunk(self) -> None:
        if self._chunk_start_ns is None:  # no message yet: schemas and channels stay for the next chunk
            return
        raw = bytes(self._chunk)
        compressed = self._compressor.compress(raw)
        chunk = Chunk(
            compression="zstd",
            data=compressed,
            message_start_time=self._chunk_start_ns,
            message_end_time=self._chunk_end_ns,
            uncompressed_crc=zlib.crc32(raw),
            uncompressed_size=len(raw),
        )
        chunk_offset = self._pos
        self._write_record(chunk)
        chunk_length = self._pos - chunk_offset
        index_start = self._pos
        offsets: dict[int, int] = {}
        parts: list[bytes] = []
        at = index_start
        for channel_id, entries in self._index.items():
            offsets[channel_id] = at
            n = len(entries)
            part = _MESSAGE_INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 6 + 8 * n, channel_id, 8 * n) + struct.pack(f"<{n}Q", *entries)
            parts.append(part)
            at += len(part)
            self._channel_counts[channel_id] = self._channel_counts.get(channel_id, 0) + n // 2
        self._write(b"".join(parts))
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=self._chunk_start_ns,
                message_end_time=self._chunk_end_ns,
                chunk_start_offset=chunk_offset,
                chunk_length=chunk_length,
                message_index_offsets=offsets,
                message_index_length=self._pos - index_start,
                compression="zstd",
                compressed_size=len(compressed),
                uncompressed_size=len(raw),
            )
        )
        if self._start_ns is None or self._chunk_start_ns < self._start_ns:
            self._start_ns = self._chunk_start_ns
        self._end_ns = max(self._end_ns, self._chunk_end_ns)
        self._new_chunk()

    # -- stream

    def _write(self, data: bytes) -> None:
        self._stream.write(data)
        self._pos += len(data)

    def _write_record(self, record: Header | Metadata | Chunk | DataEnd) -> None:
        builder = RecordBuilder()
        record.write(builder)
        self._write(builder.end())

    # -- public API

    def start(self, profile: str, library: str) -> None:
        """The magic and the header record."""
        self._write(MCAP_MAGIC)
        self._write_record(Header(profile=profile, library=library))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """A schema (ids from 1), written into the open chunk."""
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        builder = RecordBuilder()
        schema.write(builder)
        self._chunk += builder.end()
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        """A channel (ids from 1), written into the open chunk."""
        channel = Channel(id=len(self._channels) + 1, topic=topic, message_encoding=message_encoding, metadata={}, schema_id=schema_id)
        self._channels.append(channel)
        builder = RecordBuilder()
        channel.write(builder)
        self._chunk += builder.end()
        return channel.id

    def add_metadata(self, name: str, values: dict[str, str]) -> None:
        """A metadata record, between chunks (the open chunk stays open)."""
        offset = self._pos
        self._write_record(Metadata(name=name, metadata=values))
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=self._pos - offset, name=name))
        self._metadata_count += 1

    def flush(self) -> None:
        """Close the open chunk (if it holds a message) and flush the stream to the operating system."""
        self._finish_chunk()
        self._stream.flush()

    def finish(self) -> None:
        """Close the open chunk; write data end, summary, summary offsets, footer and the closing magic.

        Schemas and channels registered after the last message are only in the summary.
        """
        self._finish_chunk()
        self._write_record(DataEnd(data_section_crc=0))
        summary_start = self._pos
        builder = RecordBuilder()
        offsets: list[SummaryOffset] = []

        def group(opcode: int, records: list) -> None:
            start = builder.count
            for record in records:
                record.write(builder)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start, group_length=builder.count - start))

        statistics = Statistics(
            message_count=sum(self._channel_counts.values()),
            schema_count=len(self._schemas),
            channel_count=len(self._channels),
            attachment_count=0,
            metadata_count=self._metadata_count,
            chunk_count=len(self._chunk_indexes),
            message_start_time=self._start_ns or 0,
            message_end_time=self._end_ns,
            channel_message_counts={c.id: self._channel_counts[c.id] for c in self._channels if c.id in self._channel_counts},
        )
        group(Opcode.SCHEMA, self._schemas)
        group(Opcode.CHANNEL, self._channels)
        group(Opcode.STATISTICS, [statistics])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, [])
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + builder.count
        for offset in offsets:
            offset.write(builder)
        summary = builder.end()
        crc = zlib.crc32(_FOOTER_HEAD.pack(Opcode.FOOTER, 20, summary_start, summary_offset_start), zlib.crc32(summary))
        self._write(summary)
        self._write_record(Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc))
        self._write(MCAP_MAGIC)
        self._stream.flush()
