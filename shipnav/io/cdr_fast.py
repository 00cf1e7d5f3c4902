"""Hand-packed CDR for the hot fixed-layout messages (sensor_msgs/msg/Imu).

rosbags' generic ``serialize_cdr`` builds a message object and walks its fields
(about 4-5 us a message); a sweep writes hundreds of thousands of IMU messages, so the
IMU message is packed here with one precompiled :class:`struct.Struct`. The bytes are
exactly rosbags' (checked byte for byte in tests/io/test_mcap_log.py).

CDR (XCDR1, little endian): a 4-byte encapsulation header ``00 01 00 00``, then each
primitive aligned to its own size, counted from the end of the encapsulation header;
a string is a uint32 length (including the terminating NUL), its bytes and the NUL.
"""

from __future__ import annotations

import functools
import struct

__all__ = ["CDR_LE_HEADER", "imu_packer", "imu_unpacker"]

CDR_LE_HEADER = b"\x00\x01\x00\x00"


def _align(offset: int, size: int) -> int:
    return (offset + size - 1) // size * size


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
