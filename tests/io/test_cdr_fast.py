"""Hand-packed CDR and the lean MCAP writer: byte-identical to rosbags, files as mcap's own reader checks them."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
import zstandard
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

from shipnav.frames import Transform, so3_exp
from shipnav.io.cdr_fast import CDR_LE_HEADER, cdr_string, cdr_struct
from shipnav.io.mcap_log import LogWriter
from shipnav.io.ros_convert import encode_record
from shipnav.io.ros_types import typestore
from shipnav.records import (
    AttitudeCommand,
    GpsFix,
    GpsSource,
    GpsVelocity,
    NavEstimate,
    QuadTruth,
    SensorBiasTruth,
    ShipTruth,
    TagDetection,
    TagDetections,
    WindTruth,
)

finite = st.floats(-1e6, 1e6, allow_nan=False)
vec = st.tuples(finite, finite, finite).map(np.array)
rotation = st.tuples(*[st.floats(-4.0, 4.0, allow_nan=False)] * 3).map(lambda v: so3_exp(np.array(v)))
stamp = st.integers(0, 2**31 * 10**9 - 1)
matrix3 = st.lists(finite, min_size=9, max_size=9).map(lambda v: np.array(v).reshape(3, 3))
matrix6 = st.lists(finite, min_size=36, max_size=36).map(lambda v: np.array(v).reshape(6, 6))


def _assert_rosbags_bytes(data: bytes | memoryview, msgtype: str) -> None:
    """rosbags reads the bytes and, serialising what it read, writes the very same bytes."""
    store = typestore()
    data = bytes(data)
    assert bytes(store.serialize_cdr(store.deserialize_cdr(data, msgtype), msgtype)) == data


@st.composite
def tag_detections(draw: st.DrawFn) -> TagDetections:
    dets = []
    for _ in range(draw(st.integers(0, 3))):
        pose = draw(st.none() | st.tuples(rotation, vec).map(lambda rp: Transform(*rp)))
        dets.append(
            TagDetection(
                draw(st.sampled_from(["tag16h5", "tag36h11", "x"])),
                draw(st.integers(0, 586)),
                draw(st.lists(finite, min_size=8, max_size=8).map(lambda v: np.array(v).reshape(4, 2))),
                draw(st.floats(0.0, 1e4)),
                draw(st.integers(0, 2)),
                pose,
                center_px=draw(st.tuples(finite, finite).map(np.array)),
                homography=draw(matrix3),
            )
        )
    t = draw(st.integers(0, 2**31 * 10**9 - 10**9 - 1))
    return TagDetections(t, t + draw(st.integers(0, 10**9)), tuple(dets))


records = st.one_of(
    st.builds(QuadTruth, stamp, st.builds(Transform, rotation, vec), vec, vec),
    st.builds(ShipTruth, stamp, st.builds(Transform, rotation, vec), vec, vec),
    st.builds(WindTruth, stamp, vec),
    st.builds(SensorBiasTruth, stamp, finite, vec, vec, vec, vec),
    st.builds(AttitudeCommand, stamp, finite, finite, finite, finite),
    st.builds(GpsFix, stamp, st.sampled_from(list(GpsSource)), st.floats(-90, 90), st.floats(-180, 180), finite, matrix3),
    st.builds(GpsVelocity, stamp, st.sampled_from(list(GpsSource)), vec, matrix3),
    st.builds(
        NavEstimate,
        stamp,
        vec,
        vec,
        st.floats(-4.0, 4.0),
        vec,
        vec,
        vec,
        vec,
        st.booleans(),
        heading_bias_rad=finite,
        gps_bias_quad_E_m=vec,
        gps_bias_ship_E_m=vec,
        cov_quad=matrix6,
        cov_ship=matrix6,
        cov_relative=matrix6,
        heading_bias_var_rad2=st.floats(0.0, 1e3),
        R_Qp_M=rotation,
        inertial_valid=st.booleans(),
        deck_model=st.booleans(),
        v_deck_mps=finite,
        a_deck_mps2=finite,
        omega_Qp_M=vec,
        alpha_Qp_M=vec,
        cov_deck=matrix3,
    ),
    tag_detections(),
)


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(records)
def test_every_hand_packed_message_is_byte_identical_to_rosbags(record) -> None:
    """Each message of each record (its own topic and the derived views) is exactly what rosbags writes for it."""
    encoded = encode_record(record)
    assert encoded
    for _, msgtype, _, _, data in encoded:
        _assert_rosbags_bytes(data, msgtype)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(st.sampled_from(["", "enu", "base_link", "long_frame_ü"]), st.sampled_from(["", "pad", "camera"])), max_size=3),
    st.lists(finite, min_size=21, max_size=21),
    st.integers(0, 2**31 - 1),
    st.integers(0, 999_999_999),
)
def test_compiled_layout_matches_rosbags_for_any_strings_and_lengths(frames: list, values: list, sec: int, nanosec: int) -> None:
    """A TFMessage of 0-3 transforms with arbitrary frame names: alignment after odd-length strings and sequences."""
    store = typestore()
    T = store.types
    transforms, fields = [], []
    for k, (parent, child) in enumerate(frames):
        v = values[7 * k : 7 * k + 7]
        transforms.append(
            T["geometry_msgs/msg/TransformStamped"](
                header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id=parent),
                child_frame_id=child,
                transform=T["geometry_msgs/msg/Transform"](
                    translation=T["geometry_msgs/msg/Vector3"](x=v[0], y=v[1], z=v[2]),
                    rotation=T["geometry_msgs/msg/Quaternion"](x=v[3], y=v[4], z=v[5], w=v[6]),
                ),
            )
        )
        fields += [sec, nanosec, cdr_string(parent), cdr_string(child), *v]
    layout = cdr_struct("tf2_msgs/msg/TFMessage", tuple(s for pair in frames for s in pair), (len(frames),))
    fast = layout.pack(CDR_LE_HEADER, len(frames), *fields)
    msg = T["tf2_msgs/msg/TFMessage"](transforms=transforms)
    assert fast == bytes(store.serialize_cdr(msg, "tf2_msgs/msg/TFMessage"))


def test_layout_refuses_missing_or_extra_strings_and_lengths() -> None:
    with pytest.raises(ValueError, match="string values"):
        cdr_struct("nav_msgs/msg/Odometry", ("enu",))
    with pytest.raises(ValueError, match="left unused"):
        cdr_struct("nav_msgs/msg/Odometry", ("enu", "base_link", "extra"))
    with pytest.raises(ValueError, match="sequence lengths"):
        cdr_struct("tf2_msgs/msg/TFMessage")
    assert cdr_struct("nav_msgs/msg/Odometry", ("enu", "base_link")).size == 4 + 8 + 8 + 14 + 2 + 85 * 8  # 2 bytes pad to 8


# ----------------------------------------------------------------------------- the writer's file layout


def _mixed_records(n: int) -> list:
    rng = np.random.default_rng(3)
    out: list = []
    for k in range(n):
        t = k * 5_000_000
        out.append(QuadTruth(t, Transform(so3_exp(rng.normal(size=3)), rng.normal(size=3)), rng.normal(size=3), rng.normal(size=3)))
        out.append(WindTruth(t, rng.normal(size=3)))
        if k % 7 == 0:
            det = TagDetection("tag16h5", 0, rng.normal(size=(4, 2)), 50.0, 0, Transform.identity())
            out.append(TagDetections(t, t + 300_000_000, (det,)))  # logged at exposure: times go back across chunks
    return out


def test_writer_file_passes_mcaps_own_checks_and_indexes_point_at_their_messages(tmp_path: Path) -> None:
    path = tmp_path / "w.mcap"
    records = _mixed_records(600)
    with LogWriter(path, chunk_duration_s=0.2) as writer:
        for r in records:
            writer.write(r)
    expected = [m for r in records for m in encode_record(r)]
    with path.open("rb") as f:
        streamed = [r for r in StreamReader(f, validate_crcs=True).records]  # chunk, summary and footer CRCs checked
    kinds = [type(r).__name__ for r in streamed]
    assert kinds.count("Message") == len(expected)
    assert kinds.count("ChunkIndex") >= 15 and kinds.count("Footer") == 1
    with path.open("rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        got = [(ch.topic, m.log_time, m.publish_time, m.data) for _, ch, m in reader.iter_messages(log_time_order=False)]
    stats = summary.statistics
    assert stats.message_count == len(expected)
    assert stats.chunk_count == len(summary.chunk_indexes)
    assert (stats.message_start_time, stats.message_end_time) == (0, max(m[2] for m in expected))
    per_topic = {ch.topic: stats.channel_message_counts[cid] for cid, ch in summary.channels.items()}
    assert per_topic == {t: sum(m[0] == t for m in expected) for t in {m[0] for m in expected}}
    assert sorted(got) == sorted((t, log, pub, bytes(d)) for t, _, log, pub, d in expected)
    # every message-index entry names a message of its channel at its log time
    raw = path.read_bytes()
    checked = 0
    for index in summary.chunk_indexes:
        # chunk record: opcode, length, start, end, uncompressed size, crc, compression string, records (u64 length + bytes)
        at = index.chunk_start_offset
        opcode, _, start_ns, end_ns, usize, _, n = struct.unpack_from("<BQQQQII", raw, at)
        assert opcode == 0x06 and raw[at + 41 : at + 41 + n] == b"zstd"
        (size,) = struct.unpack_from("<Q", raw, at + 41 + n)
        compressed = raw[at + 49 + n : at + 49 + n + size]
        assert at + 49 + n + size == at + index.chunk_length
        data = zstandard.ZstdDecompressor().decompress(compressed, max_output_size=usize)
        assert (start_ns, end_ns) == (index.message_start_time, index.message_end_time)
        for channel_id, offset in index.message_index_offsets.items():
            opcode, _, cid, n = struct.unpack_from("<BQHI", raw, offset)
            assert (opcode, cid) == (0x07, channel_id)
            entries = struct.unpack_from(f"<{n // 8}Q", raw, offset + 15)
            for log_ns, at in zip(entries[::2], entries[1::2], strict=True):
                opcode, _, cid, _, at_ns = struct.unpack_from("<BQHIQ", data, at)
                assert (opcode, cid, at_ns) == (0x05, channel_id, log_ns)
                checked += 1
    assert checked == len(expected)
