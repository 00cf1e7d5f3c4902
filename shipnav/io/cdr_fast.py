"""Hand-packed CDR for the hot messages of shipnav logs: one precompiled :class:`struct.Struct` per layout.

rosbags' generic ``serialize_cdr`` builds a message object and walks its fields
(about 5-40 us a message); a closed-loop run writes over a hundred thousand messages,
so the messages the simulator writes at high rate are packed here instead. A layout is
compiled once from the typestore's own field definitions (:func:`cdr_struct`), for
given string values and sequence lengths, so alignment follows the same definitions
rosbags serialises from; the bytes are exactly rosbags' (checked byte for byte, type by
type, in tests/io/test_cdr_fast.py and tests/io/test_mcap_log.py).

CDR (XCDR1, little endian): a 4-byte encapsulation header ``00 01 00 00``, then each
primitive aligned to its own size, counted from the end of the encapsulation header
(nested messages add no alignment of their own); a string is a uint32 length
(including the terminating NUL), its bytes and the NUL; a sequence is a uint32 count
followed by its elements; a fixed array is its elements.
"""

from __future__ import annotations

import functools
import struct

from shipnav.io.ros_types import typestore

__all__ = ["CDR_LE_HEADER", "cdr_string", "cdr_struct", "imu_packer", "imu_unpacker"]

CDR_LE_HEADER = b"\x00\x01\x00\x00"

#: ROS primitive -> (struct code, size = alignment).
_PRIMITIVES: dict[str, tuple[str, int]] = {
    "bool": ("?", 1),
    "byte": ("B", 1),
    "char": ("B", 1),
    "int8": ("b", 1),
    "uint8": ("B", 1),
    "int16": ("h", 2),
    "uint16": ("H", 2),
    "int32": ("i", 4),
    "uint32": ("I", 4),
    "int64": ("q", 8),
    "uint64": ("Q", 8),
    "float32": ("f", 4),
    "float64": ("d", 8),
}
_BASE, _NAME, _ARRAY, _SEQUENCE = 1, 2, 3, 4  # rosbags' Nodetype values


def _align(offset: int, size: int) -> int:
    return (offset + size - 1) // size * size


@functools.cache
def cdr_string(text: str) -> bytes:
    """A CDR string as one packed field: uint32 length (with the NUL), the UTF-8 bytes, the NUL."""
    encoded = text.encode("utf-8")
    return struct.pack("<I", len(encoded) + 1) + encoded + b"\x00"


class _Compiler:
    """Walks a message definition, appending struct codes with explicit padding."""

    def __init__(self, strings: tuple[str, ...], lengths: tuple[int, ...]) -> None:
        self.fmt: list[str] = ["<4s"]
        self.offset = 0
        self.strings = list(strings)
        self.lengths = list(lengths)
        self.fielddefs = typestore().fielddefs

    def _pad(self, size: int) -> None:
        aligned = _align(self.offset, size)
        if aligned > self.offset:
            self.fmt.append(f"{aligned - self.offset}x")
        self.offset = aligned

    def primitive(self, name: str) -> None:
        if name == "string":
            if not self.strings:
                raise ValueError("more string fields than string values given")
            n = len(cdr_string(self.strings.pop(0)))
            self._pad(4)
            self.fmt.append(f"{n}s")
            self.offset += n
            return
        if name not in _PRIMITIVES:
            raise ValueError(f"primitive {name!r} is not supported")
        code, size = _PRIMITIVES[name]
        self._pad(size)
        self.fmt.append(code)
        self.offset += size

    def node(self, desc: tuple) -> None:
        kind, detail = int(desc[0]), desc[1]
        if kind == _BASE:
            self.primitive(detail[0])
        elif kind == _NAME:
            self.message(detail)
        elif kind == _ARRAY:
            for _ in range(detail[1]):
                self.node(detail[0])
        elif kind == _SEQUENCE:
            if not self.lengths:
                raise ValueError("more sequence fields than sequence lengths given")
            count = self.lengths.pop(0)
            self.primitive("uint32")
            for _ in range(count):
                self.node(detail[0])
        else:
            raise ValueError(f"field kind {desc[0]!r} is not supported")

    def message(self, msgtype: str) -> None:
        for _, desc in self.fielddefs[msgtype][1]:
            self.node(desc)


@functools.cache
def cdr_struct(msgtype: str, strings: tuple[str, ...] = (), lengths: tuple[int, ...] = ()) -> struct.Struct:
    """The :class:`struct.Struct` of ``msgtype`` (shipnav's typestore) with the given string values and sequence lengths.

    ``strings`` and ``lengths`` are the values of the message's string fields and the
    counts of its sequences, in the order the fields appear (depth first). Pack with
    ``S.pack(CDR_LE_HEADER, *fields)``, where ``fields`` are the message's primitives in
    the same order: each string as one argument ``cdr_string(value)`` (the same values
    it was compiled with), each sequence as its count followed by its elements, each
    fixed array as its elements.
    """
    compiler = _Compiler(strings, lengths)
    compiler.message(msgtype)
    if compiler.strings or compiler.lengths:
        raise ValueError(f"{msgtype}: {len(compiler.strings)} string values and {len(compiler.lengths)} lengths left unused")
    return struct.Struct("".join(compiler.fmt))


def _header_format(frame_id: str) -> tuple[str, bytes, int]:
    """Struct format of ``std_msgs/Header`` with a fixed ``frame_id``, its encoded string, and the end offset.

    Layout: int32 sec, uint32 nanosec, uint32 length, the bytes and NUL.
    """
    encoded = frame_id.encode("utf-8")
    n = len(encoded) + 1
    return f"iII{n}s", encoded, 12 + n


@functools.cache
def imu_packer(frame_id: str) -> tuple[struct.Struct, bytes]:
    """``(Struct, frame bytes)`` of a sensor_msgs/msg/Imu with ``frame_id``.

    Pack with ``S.pack(CDR_LE_HEADER, sec, nanosec, len(frame) + 1, frame, *37 doubles)``
    where the doubles are orientation (x, y, z, w), its 9 covariances, angular velocity
    (3), its 9 covariances, linear acceleration (3), its 9 covariances.
    """
    header_fmt, encoded, end = _header_format(frame_id)
    pad = _align(end, 8) - end
    return struct.Struct(f"<4s{header_fmt}{pad}x37d"), encoded


@functools.cache
def imu_unpacker(frame_len: int) -> struct.Struct:
    """Struct that unpacks the 37 doubles of an Imu message whose frame_id has ``frame_len`` bytes (no NUL)."""
    end = 12 + frame_len + 1
    return struct.Struct(f"<{4 + _align(end, 8)}x37d")
