"""MCAP logs: round trips, the ros2 profile as rosbag2 writes it, interrupted writes, bad input, third-party readers."""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import textwrap
import typing
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.writer import Writer as McapWriter

from shipnav.errors import LogError
from shipnav.frames import GRAVITY_MPS2, Transform, so3_exp
from shipnav.io.cdr_fast import imu_packer
from shipnav.io.mcap_log import LogReader, LogWriter, log_info, read_records
from shipnav.io.ros_convert import decode_imu_cdr, decode_message, encode_record, ns_from_time
from shipnav.io.ros_types import schema_text, typestore
from shipnav.records import (
    CameraImage,
    EstimatorEvent,
    GpsFix,
    GpsSource,
    ImuSample,
    MissionPhase,
    NavEstimate,
    Phase,
    QuadTruth,
    Record,
    ShipTruth,
    TagDetection,
    TagDetections,
    records_equal,
)

MS = 1_000_000
DERIVED = {"/tf", "/tf_static", "/estimate/quad", "/estimate/ship", "/estimate/relative"}


def _sorted(records: list) -> list:
    return sorted(records, key=lambda r: r.stamp_ns)  # stable: ties keep write order


def _write(path: Path, records: list, **kwargs) -> Path:
    with LogWriter(path, **kwargs) as writer:
        for r in records:
            writer.write(r)
    return path


def _assert_same(got: list, expected: list, atol: float = 1e-12) -> None:
    assert len(got) == len(expected)
    for i, (a, b) in enumerate(zip(got, expected, strict=True)):
        assert records_equal(a, b, atol=atol), f"record {i}: {a!r} != {b!r}"


# ----------------------------------------------------------------------------- round trips


def test_round_trip_every_record_type(tmp_path: Path, records: list) -> None:
    path = _write(tmp_path / "run.mcap", records)
    got = read_records(path)
    _assert_same(got, _sorted(records))
    assert {type(r).__name__ for r in got} == {type(r).__name__ for r in records}
    assert {type(r) for r in records} == set(typing.get_args(Record))  # every record type of shipnav.records


def test_tag_decision_margin_keeps_float32_precision(tmp_path: Path) -> None:
    det = TagDetection("tag36h11", 7, np.arange(8.0).reshape(4, 2), decision_margin=0.1, T_C_M=None)
    path = _write(tmp_path / "tag.mcap", [TagDetections(10, 20, (det,))])
    (back,) = read_records(path)
    assert back.detections[0].decision_margin == float(np.float32(0.1)) != 0.1
    assert back.detections[0].T_C_M is None
    assert back.arrival_ns == 20


rotation = st.tuples(*[st.floats(-4.0, 4.0, allow_nan=False)] * 3).map(lambda v: so3_exp(np.array(v)))
vec = st.tuples(*[st.floats(-1e4, 1e4, allow_nan=False)] * 3).map(np.array)
stamp = st.integers(0, 2**31 * 10**9 - 1)  # ROS 2 time: int32 seconds


@settings(max_examples=60, deadline=None)
@given(stamp, rotation, vec, vec)
def test_imu_and_truth_round_trip_property(stamp_ns: int, R: np.ndarray, a: np.ndarray, b: np.ndarray) -> None:
    """record -> CDR -> message -> record for any rotation (quaternion path) and stamp (sec/nanosec split)."""
    store = typestore()
    for record, role in (
        (ImuSample(stamp_ns, a, b, R, np.diag(a), np.diag(b), np.outer(a, b)), "imu"),
        (QuadTruth(stamp_ns, Transform(R, a), b, a), "quad_truth"),
        (ShipTruth(stamp_ns, Transform(R, b), a, b), "ship_truth"),
    ):
        _, msgtype, log_ns, _, data = encode_record(record)[0]
        msg = store.deserialize_cdr(data, msgtype)
        assert ns_from_time(msg.header.stamp) == log_ns == stamp_ns
        back = decode_message(role, msg, log_ns, log_ns)
        scale = 1.0 + float(np.max(np.abs(np.concatenate([a, b]))))
        assert records_equal(back, record, atol=1e-14 * scale), (record, back)


@settings(max_examples=40, deadline=None)
@given(
    st.tuples(*[st.floats(-1e6, 1e6, allow_nan=False)] * 37),
    st.sampled_from(["", "b", "base_link", "imu_link_with_a_long_name"]),
    st.integers(0, 2**31 - 1),
    st.integers(0, 999_999_999),
)
def test_hand_packed_imu_cdr_is_byte_identical_to_rosbags(values: tuple, frame_id: str, sec: int, nanosec: int) -> None:
    store = typestore()
    T = store.types
    V3 = T["geometry_msgs/msg/Vector3"]
    msg = T["sensor_msgs/msg/Imu"](
        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id=frame_id),
        orientation=T["geometry_msgs/msg/Quaternion"](x=values[0], y=values[1], z=values[2], w=values[3]),
        orientation_covariance=np.array(values[4:13]),
        angular_velocity=V3(x=values[13], y=values[14], z=values[15]),
        angular_velocity_covariance=np.array(values[16:25]),
        linear_acceleration=V3(x=values[25], y=values[26], z=values[27]),
        linear_acceleration_covariance=np.array(values[28:37]),
    )
    packer, frame = imu_packer(frame_id)
    fast = packer.pack(b"\x00\x01\x00\x00", sec, nanosec, len(frame) + 1, frame, *values)
    assert fast == bytes(store.serialize_cdr(msg, "sensor_msgs/msg/Imu"))


@settings(max_examples=40, deadline=None)
@given(stamp, rotation, vec, vec, st.sampled_from(["base_link", "imu_link", ""]))
def test_fast_imu_decoder_matches_the_generic_one(stamp_ns: int, R: np.ndarray, a: np.ndarray, b: np.ndarray, frame_id: str) -> None:
    store = typestore()
    record = ImuSample(stamp_ns, a, b, R, np.outer(a, b), np.diag(b), np.outer(b, a))
    _, msgtype, log_ns, _, data = encode_record(record)[0]
    msg = store.deserialize_cdr(data, msgtype)
    msg.header.frame_id = frame_id  # another driver's frame name shifts the layout
    data = bytes(store.serialize_cdr(msg, msgtype))
    fast = decode_imu_cdr(data)
    assert fast is not None
    assert records_equal(fast, decode_message("imu", msg, log_ns, log_ns), atol=1e-15)
    assert records_equal(fast, record, atol=1e-14 * (1.0 + float(np.max(np.abs(np.concatenate([a, b]))))))


def test_records_come_back_in_log_time_order_across_overlapping_chunks(tmp_path: Path) -> None:
    """Detections logged at exposure but written on arrival land in later chunks; the reader still merges by time."""
    imu = [ImuSample(k * 10 * MS, np.zeros(3), np.ones(3), np.eye(3)) for k in range(200)]
    late = [TagDetections(k * 10 * MS + 5 * MS, 1_900 * MS, ()) for k in range(0, 200, 20)]  # all written at the end
    path = _write(tmp_path / "overlap.mcap", imu + late, chunk_duration_s=0.1)
    summary = make_reader(path.open("rb")).get_summary()
    assert summary is not None and summary.statistics.chunk_count >= 20
    got = read_records(path)
    assert [r.stamp_ns for r in got] == sorted(r.stamp_ns for r in imu + late)
    with LogReader(path) as reader:
        tags = list(reader.messages(["/camera/tag_detections"]))
    assert [pub for _, _, _, pub, _ in tags] == [1_900 * MS] * len(late)  # publish time = arrival


def test_topic_filter_and_topic_map(tmp_path: Path, records: list) -> None:
    path = tmp_path / "mapped.mcap"
    with LogWriter(path) as writer:
        for r in records:
            writer.write(r, topic="/mavros/imu/data" if isinstance(r, ImuSample) else None)
    imu = [r for r in records if isinstance(r, ImuSample)]
    assert read_records(path, topics=["/imu/data"]) == []
    _assert_same(read_records(path, topic_map={"imu": "/mavros/imu/data"}, topics=["/mavros/imu/data"]), imu)
    gps = read_records(path, topics=["/gps/fix", "/ship/gps/fix"])
    assert {r.source for r in gps} == {GpsSource.QUAD, GpsSource.SHIP}


# ----------------------------------------------------------------------------- what is in the file


def test_file_follows_the_ros2_profile_as_rosbag2_writes_it(tmp_path: Path, records: list) -> None:
    path = _write(tmp_path / "run.mcap", records, scenario_toml="[wind]\nmean_mps = 3.0\n", metadata={"seed": "7"})
    reader = make_reader(path.open("rb"))
    assert reader.get_header().profile == "ros2"
    summary = reader.get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == sum(len(encode_record(r)) for r in records)
    assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
    for channel in summary.channels.values():
        schema = summary.schemas[channel.schema_id]
        assert channel.message_encoding == "cdr"
        assert schema.encoding == "ros2msg"
        assert schema.data.decode() == typestore().generate_msgdef(schema.name, ros_version=2)[0]
    assert "MSG: std_msgs/Header\n" in schema_text("sensor_msgs/msg/Imu")  # dependencies concatenated
    # header.stamp equals the log time on every message that has a header
    with LogReader(path) as log:
        n = 0
        for topic, _, log_ns, pub_ns, msg in log.messages():
            header = getattr(msg, "header", None) or (msg.transforms[0].header if topic in ("/tf", "/tf_static") else None)
            if header is not None:
                assert ns_from_time(header.stamp) == log_ns, topic
                n += 1
            if topic != "/camera/tag_detections":
                assert pub_ns == log_ns
        assert n > 300
        assert log.scenario_toml == "[wind]\nmean_mps = 3.0\n"
        assert log.metadata["shipnav/run"]["seed"] == "7"
        assert log.metadata["shipnav/status"] == {"complete": "true"}
        assert not log.truncated


def test_derived_views_and_frames(tmp_path: Path, records: list) -> None:
    path = _write(tmp_path / "run.mcap", records)
    with LogWriter(tmp_path / "static.mcap") as writer:
        writer.write_static_tf(0, Transform.from_euler_zyx(math.pi, 0.0, -math.pi / 2, np.array([0.1, 0.0, -0.05])))
    topics = log_info(path).topics
    n_truth = sum(isinstance(r, (QuadTruth, ShipTruth)) for r in records)
    estimates = [r for r in records if isinstance(r, NavEstimate)]
    assert topics["/tf"].count == n_truth
    assert topics["/estimate/quad"].count == topics["/estimate/ship"].count == len(estimates)
    assert topics["/estimate/relative"].count == sum(r.relative_valid for r in estimates)
    assert topics["/estimate/relative"].msgtype == "geometry_msgs/msg/PoseWithCovarianceStamped"
    with LogReader(path) as log:
        frames = {}
        for topic, _, _, _, msg in log.messages(["/imu/data", "/gps/fix", "/ship/gps/fix", "/truth/quad", "/truth/ship", "/tf"]):
            if topic == "/tf":
                frames.setdefault(topic, set()).add((msg.transforms[0].header.frame_id, msg.transforms[0].child_frame_id))
            else:
                frames[topic] = (msg.header.frame_id, getattr(msg, "child_frame_id", None))
    assert frames["/imu/data"] == ("base_link", None)
    assert frames["/gps/fix"] == ("gps", None)
    assert frames["/ship/gps/fix"] == ("ship_gps", None)
    assert frames["/truth/quad"] == ("enu", "base_link")
    assert frames["/truth/ship"] == ("enu", "pad")
    assert frames["/tf"] == {("enu", "base_link"), ("enu", "pad")}
    with LogReader(tmp_path / "static.mcap") as log:
        ((topic, msgtype, _, _, msg),) = list(log.messages())
    assert (topic, msgtype) == ("/tf_static", "tf2_msgs/msg/TFMessage")
    assert (msg.transforms[0].header.frame_id, msg.transforms[0].child_frame_id) == ("base_link", "camera")
    assert msg.transforms[0].transform.translation.x == 0.1


def test_truth_twist_is_in_the_child_frame(tmp_path: Path) -> None:
    R_E_Q = so3_exp(np.array([0.2, -0.1, 1.0]))
    v_E_Q = np.array([3.0, -1.0, 0.5])
    path = _write(tmp_path / "t.mcap", [QuadTruth(5, Transform(R_E_Q, np.zeros(3)), v_E_Q, np.array([0.1, 0.2, 0.3]))])
    with LogReader(path) as log:
        msg = next(m for t, _, _, _, m in log.messages() if t == "/truth/quad")
    lin = msg.twist.twist.linear
    assert np.allclose([lin.x, lin.y, lin.z], R_E_Q.T @ v_E_Q, atol=1e-14)


def test_chunks_hold_about_chunk_duration_of_data(tmp_path: Path) -> None:
    imu = [ImuSample(k * 5 * MS, np.zeros(3), np.ones(3), np.eye(3)) for k in range(2000)]  # 10 s at 200 Hz
    path = _write(tmp_path / "imu.mcap", imu, chunk_duration_s=1.0)
    summary = make_reader(path.open("rb")).get_summary()
    assert summary is not None
    spans = [(c.message_end_time - c.message_start_time) / 1e9 for c in summary.chunk_indexes]
    assert len(spans) == 10
    assert all(0.99 <= s <= 1.0 for s in spans)


# ----------------------------------------------------------------------------- interrupted writes


@pytest.mark.parametrize("exc_type", [RuntimeError, KeyboardInterrupt])
def test_exception_inside_writer_keeps_everything_and_marks_the_log(tmp_path: Path, records: list, exc_type: type) -> None:
    path = tmp_path / "run.mcap"
    written = records[:200]
    with pytest.raises(exc_type), LogWriter(path) as writer:
        for r in written:
            writer.write(r)
        raise exc_type("stop")
    assert path.is_file() and not (tmp_path / "run.mcap.partial").exists()
    with LogReader(path) as log:
        assert log.truncated
        assert log.problems == [f"{path}: writer interrupted ({exc_type.__name__})"]
        _assert_same(list(log.records()), _sorted(written))


_KILLED_WRITER = textwrap.dedent(
    """
    import os, signal, sys
    import numpy as np
    from shipnav.io.mcap_log import LogWriter
    from shipnav.records import ImuSample
    w = LogWriter(sys.argv[1], chunk_duration_s=1.0)
    for k in range(500):  # 4.99 s at 100 Hz
        w.write(ImuSample(k * 10_000_000, np.full(3, float(k)), np.ones(3), np.eye(3)))
    os.kill(os.getpid(), signal.SIGKILL)
    """
)


@pytest.mark.slow
def test_killed_writer_leaves_a_partial_file_readable_up_to_the_last_complete_chunk(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    proc = subprocess.run([sys.executable, "-c", _KILLED_WRITER, str(path)], capture_output=True, timeout=60)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()
    partial = tmp_path / "killed.mcap.partial"
    assert partial.is_file() and not path.exists()
    with LogReader(partial) as log:
        assert log.truncated and "writer" in log.problems[0]
        got = list(log.records())
    # Chunks [0, 1), [1, 2), [2, 3), [3, 4) s were closed and flushed; the open one, [4, 5) s, is lost.
    assert [r.stamp_ns for r in got] == [k * 10 * MS for k in range(400)]
    assert float(got[-1].gyro_Q_radps[0]) == 399.0
    info = log_info(partial)
    assert info.truncated and info.topics["/imu/data"].count == 400


def test_file_cut_anywhere_yields_the_messages_of_its_complete_chunks(tmp_path: Path) -> None:
    imu = [ImuSample(k * 10 * MS, np.full(3, float(k)), np.ones(3), np.eye(3)) for k in range(300)]
    path = _write(tmp_path / "full.mcap", imu, chunk_duration_s=1.0)
    data = path.read_bytes()
    summary = make_reader(path.open("rb")).get_summary()
    assert summary is not None
    chunk_ends = [c.chunk_start_offset + c.chunk_length for c in summary.chunk_indexes]
    for cut in [chunk_ends[0] - 10, chunk_ends[1] + 3, chunk_ends[2] - 1, len(data) - 20, summary.chunk_indexes[-1].chunk_start_offset + 1]:
        cut_path = tmp_path / f"cut{cut}.mcap"
        cut_path.write_bytes(data[:cut])
        complete = sum(end <= cut for end in chunk_ends)
        with LogReader(cut_path) as log:
            assert log.truncated, cut
            got = list(log.records())
        assert len(got) == 100 * complete, cut
        _assert_same(got, imu[: len(got)])


# ----------------------------------------------------------------------------- refusing and failing


def test_existing_output_is_refused_unless_forced(tmp_path: Path, records: list) -> None:
    path = _write(tmp_path / "run.mcap", records[:10])
    before = path.read_bytes()
    with pytest.raises(LogError, match=r"run\.mcap: exists; refusing to overwrite it \(use --force\)"):
        LogWriter(path)
    assert path.read_bytes() == before
    _write(path, records[:3], force=True)
    assert len(read_records(path)) == 3


def test_leftover_partial_is_refused_unless_forced(tmp_path: Path) -> None:
    (tmp_path / "run.mcap.partial").write_bytes(b"left by a killed run")
    with pytest.raises(LogError, match=r"run\.mcap\.partial: exists \(left by an interrupted run\?\)"):
        LogWriter(tmp_path / "run.mcap")
    assert (tmp_path / "run.mcap.partial").read_bytes() == b"left by a killed run"
    LogWriter(tmp_path / "run.mcap", force=True).close()
    assert (tmp_path / "run.mcap").is_file() and not (tmp_path / "run.mcap.partial").exists()


def test_writer_refuses_bad_arguments(tmp_path: Path) -> None:
    with pytest.raises(LogError, match=r"directory .*nope does not exist"):
        LogWriter(tmp_path / "nope" / "run.mcap")
    with pytest.raises(LogError, match="chunk_duration_s must be > 0, got 0"):
        LogWriter(tmp_path / "a.mcap", chunk_duration_s=0)
    with pytest.raises(LogError, match="metadata must map str to str"):
        LogWriter(tmp_path / "a.mcap", metadata={"seed": 7})  # type: ignore[dict-item]
    with LogWriter(tmp_path / "b.mcap") as writer:
        with pytest.raises(LogError, match="ImuSample: stamp_ns must be >= 0"):
            writer.write(ImuSample(-1, np.zeros(3), np.zeros(3), np.eye(3)))
        with pytest.raises(LogError, match=r"ImuSample: stamp_ns must be < 2\*\*31 s \(ROS 2 time has int32 seconds\)"):
            writer.write(ImuSample(2**31 * 10**9, np.zeros(3), np.zeros(3), np.eye(3)))
        with pytest.raises(LogError, match="kind must be a non-empty word without ': '"):
            writer.write(EstimatorEvent(1, "fgo", "gate: x"))
        writer.write(CameraImage(1, "png", b"x"), topic="/a")
        with pytest.raises(LogError, match="topic /a has type sensor_msgs/msg/CompressedImage, cannot also log sensor_msgs/msg/Imu"):
            writer.write(ImuSample(2, np.zeros(3), np.zeros(3), np.eye(3)), topic="/a")
        with pytest.raises(LogError, match="cannot log a str"):
            writer.write("hello")  # type: ignore[arg-type]
    with pytest.raises(LogError, match="write after close"):
        writer.write(CameraImage(1, "png", b"x"))


def _mcap(path: Path, profile: str = "ros2", schema: bytes | None = None, name: str = "std_msgs/msg/String") -> Path:
    with path.open("wb") as f:
        w = McapWriter(f)
        w.start(profile=profile)
        sid = w.register_schema(name, "ros2msg", schema if schema is not None else b"string data\n")
        cid = w.register_channel("/chatter", "cdr", sid)
        w.add_message(cid, 5, b"\x00\x01\x00\x00\x03\x00\x00\x00hi\x00", 5)
        w.finish()
    return path


def test_bad_input_fails_with_one_line_naming_the_file(tmp_path: Path) -> None:
    (tmp_path / "text.mcap").write_text("not an mcap\n")
    (tmp_path / "empty.mcap").write_bytes(b"")
    (empty_dir := tmp_path / "empty").mkdir()
    full = _mcap(tmp_path / "ok.mcap").read_bytes()
    (tmp_path / "head.mcap").write_bytes(full[:12])
    (tmp_path / "head2.mcap").write_bytes(full[:30])
    cases = {
        tmp_path / "missing.mcap": "missing.mcap: no such file or directory",
        tmp_path / "text.mcap": r"text.mcap: not an MCAP file \(bad magic\)",
        tmp_path / "empty.mcap": r"empty.mcap: not an MCAP file \(0 bytes, no MCAP magic\)",
        tmp_path / "head.mcap": "head.mcap: truncated MCAP: no header record",
        tmp_path / "head2.mcap": "head2.mcap: truncated MCAP: header record cut off",
        _mcap(tmp_path / "json.mcap", profile=""): r"json.mcap: MCAP profile is '', expected 'ros2'",
        empty_dir: "empty: directory holds no .mcap files",
    }
    for path, message in cases.items():
        with pytest.raises(LogError, match=message) as info:
            LogReader(path)
        assert "\n" not in str(info.value)
    with LogReader(tmp_path / "ok.mcap") as ok:
        assert next(ok.messages())[4].data == "hi"
    # A schema that does not parse leaves out its topics only, named with the reason.
    with LogReader(_mcap(tmp_path / "bad_schema.mcap", schema=b"strin@g data ::: 3\n")) as bad:
        assert bad.topics() == {}
        assert list(bad.messages()) == []
        assert "schema 'std_msgs/msg/String' (ros2msg) cannot be parsed" in bad.skipped_topics["/chatter"]


def test_reader_refuses_a_mapped_topic_of_the_wrong_type(tmp_path: Path) -> None:
    path = _mcap(tmp_path / "chatter.mcap")
    with pytest.raises(LogError, match=r"topic /chatter \(imu\) has type std_msgs/msg/String, expected sensor_msgs/msg/Imu"):
        read_records(path, topic_map={"imu": "/chatter"})
    with pytest.raises(LogError, match="unknown role 'lidar'"):
        read_records(path, topic_map={"lidar": "/chatter"})
    with pytest.raises(LogError, match=r"/chatter at log time 5: unknown mission phase 'hi'"):
        read_records(path, topic_map={"phase": "/chatter"})


@settings(max_examples=150, deadline=None)
@given(st.data())
def test_damaged_files_give_log_errors_never_tracebacks(tmp_path_factory: pytest.TempPathFactory, data: st.DataObject) -> None:
    """Cut or corrupted bytes anywhere: the reader reads what it can or raises LogError, nothing else."""
    base = tmp_path_factory.getbasetemp() / "damage_base.mcap"
    if not base.exists():
        imu = [ImuSample(k * 10 * MS, np.full(3, float(k)), np.ones(3), np.eye(3)) for k in range(120)]
        _write(base, [*imu, MissionPhase(5, Phase.TRACK, "x")], chunk_duration_s=0.3)
    raw = bytearray(base.read_bytes())
    cut = data.draw(st.integers(0, len(raw)))
    flips = data.draw(st.lists(st.tuples(st.integers(0, len(raw) - 1), st.integers(1, 255)), max_size=4))
    for pos, x in flips:
        raw[pos] ^= x
    path = tmp_path_factory.mktemp("damaged") / "d.mcap"
    path.write_bytes(bytes(raw[:cut]))
    try:
        with LogReader(path) as log:
            log.topics()
            for _ in log.records():
                pass
    except LogError as exc:
        assert "\n" not in str(exc)


def test_inputs_are_never_modified(tmp_path: Path, records: list) -> None:
    path = _write(tmp_path / "run.mcap", records)
    before = path.read_bytes(), path.stat().st_mtime_ns
    read_records(path)
    log_info(path)
    assert (path.read_bytes(), path.stat().st_mtime_ns) == before


# ----------------------------------------------------------------------------- other writers, other readers


def test_plain_apriltag_detection_array_reads_as_detections_without_pose(tmp_path: Path) -> None:
    T = typestore().types
    P = T["apriltag_msgs/msg/Point"]
    det = T["apriltag_msgs/msg/AprilTagDetection"](
        family="36h11",
        id=4,
        hamming=1,
        goodness=0.0,
        decision_margin=55.5,
        centre=P(x=10.0, y=20.0),
        corners=[P(x=float(i), y=float(-i)) for i in range(4)],
        homography=np.arange(9.0),
    )
    header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=3, nanosec=40), frame_id="camera")
    msg = T["apriltag_msgs/msg/AprilTagDetectionArray"](header=header, detections=[det])
    path = tmp_path / "apriltag.mcap"
    with LogWriter(path) as writer:
        writer.write_message("/apriltag/detections", "apriltag_msgs/msg/AprilTagDetectionArray", msg, log_time_ns=3_000_000_100)
    (rec,) = read_records(path, topic_map={"tag": "/apriltag/detections"})
    assert (rec.stamp_ns, rec.arrival_ns) == (3_000_000_040, 3_000_000_100)
    (d,) = rec.detections
    assert (d.family, d.tag_id, d.hamming, d.decision_margin, d.T_C_M) == ("36h11", 4, 1, 55.5, None)
    assert np.array_equal(d.corners_px, [[0, 0], [1, -1], [2, -2], [3, -3]]) and np.array_equal(d.center_px, [10, 20])
    assert np.array_equal(d.homography, np.arange(9.0).reshape(3, 3))


def test_rosbags_anyreader_reads_shipnav_logs(tmp_path: Path, records: list) -> None:
    from rosbags.highlevel import AnyReader

    path = _write(tmp_path / "run.mcap", records)
    expected = log_info(path).topics
    with AnyReader([path]) as reader:
        counts: dict[str, int] = {}
        imu = []
        for connection, timestamp, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
            if connection.topic == "/imu/data":
                imu.append((timestamp, msg))
        types = {c.topic: c.msgtype for c in reader.connections}
    assert counts == {name: t.count for name, t in expected.items()}
    assert types == {name: t.msgtype for name, t in expected.items()}
    first = next(r for r in records if isinstance(r, ImuSample))
    t0, m0 = imu[0]
    assert t0 == first.stamp_ns
    assert np.array_equal([m0.angular_velocity.x, m0.angular_velocity.y, m0.angular_velocity.z], first.gyro_Q_radps)
    assert np.array_equal(m0.linear_acceleration_covariance, first.accel_cov.ravel())


def test_shipnav_reads_a_ros2_mcap_bag_written_by_rosbags(tmp_path: Path) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = typestore()
    t0 = 1_700_000_000 * 10**9  # wall-clock stamps, as a real recording has
    imu = [
        ImuSample(t0 + k * 5 * MS, np.full(3, 0.1 * k), np.array([0, 0, GRAVITY_MPS2]), so3_exp(np.array([0, 0, 0.01 * k])))
        for k in range(50)
    ]
    fix = GpsFix(t0 + 7, GpsSource.QUAD, 43.47, -80.54, 320.0, np.diag([4.0, 4.0, 9.0]))
    phase = MissionPhase(t0 + 9, Phase.TRACK, "tag locked")
    bag = tmp_path / "bag"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {
            "/imu/data": writer.add_connection("/imu/data", "sensor_msgs/msg/Imu", typestore=store),
            "/gps/fix": writer.add_connection("/gps/fix", "sensor_msgs/msg/NavSatFix", typestore=store),
            "/mission/phase": writer.add_connection("/mission/phase", "std_msgs/msg/String", typestore=store),
        }
        for record in [*imu, fix, phase]:
            ((topic, msgtype, log_ns, _, data),) = encode_record(record)
            msg = store.deserialize_cdr(data, msgtype)  # a message object, serialised below by rosbags itself
            writer.write(conns[topic], log_ns, bytes(store.serialize_cdr(msg, msgtype)))
    info = log_info(bag)
    assert {k: v.count for k, v in info.topics.items()} == {"/imu/data": 50, "/gps/fix": 1, "/mission/phase": 1}
    assert not info.truncated
    _assert_same(read_records(bag), _sorted([*imu, fix, phase]))


def test_shared_sample_bags_list_their_topics_and_counts(shared_ros2: Path) -> None:
    talker = log_info(shared_ros2 / "talker")
    assert {k: (v.msgtype, v.count) for k, v in talker.topics.items()} == {
        "/parameter_events": ("rcl_interfaces/msg/ParameterEvent", 0),
        "/rosout": ("rcl_interfaces/msg/Log", 10),
        "/topic": ("std_msgs/msg/String", 10),
    }
    assert talker.duration_ns == 4_531_096_768 and talker.start_ns == 1_585_866_235_112_411_371
    wbag = log_info(shared_ros2 / "wbag")
    assert len(wbag.paths) == 5
    assert wbag.message_count == 6074
    assert {k: v.count for k, v in wbag.topics.items()} == {
        "AAA": 804, "BBB": 742, "CCC": 742, "DDD": 753, "EEE": 804, "FFF": 772, "GGG": 731, "HHH": 726,
    }  # fmt: skip
    with LogReader(shared_ros2 / "wbag") as reader:
        stamps = [t for _, _, t, _, _ in reader.messages()]
        texts = [m.data for _, _, _, _, m in reader.messages(["AAA"])]
    assert len(stamps) == 6074 and stamps == sorted(stamps)
    assert len(texts) == 804 and all(t.startswith("Hello, world!") for t in texts)


def test_a_directory_without_metadata_is_one_file_or_the_parts_of_one_split_bag(tmp_path: Path) -> None:
    """Without metadata.yaml a folder is read as a bag only when its files are named as rosbag2 names
    the parts of one (``DIR_0.mcap``, ``DIR_1.mcap``...); a folder of unrelated logs is refused, not merged."""
    (single := tmp_path / "single").mkdir()
    _mcap(single / "anything.mcap")
    with LogReader(single) as one:
        assert len(list(one.messages())) == 1
    (split := tmp_path / "bag").mkdir()
    for i in range(12):  # bag_10 and bag_11 come after bag_9, not after bag_1
        _mcap(split / f"bag_{i}.mcap")
    with LogReader(split) as parts:
        assert [f.name for f in parts.paths] == [f"bag_{i}.mcap" for i in range(12)]
    (runs := tmp_path / "runs").mkdir()
    _mcap(runs / "seed0.mcap")
    _mcap(runs / "seed1.mcap")
    with pytest.raises(LogError, match=r"runs: directory holds 2 .mcap files \(seed0.mcap, seed1.mcap, ...\) and no metadata.yaml") as info:
        LogReader(runs)
    assert "\n" not in str(info.value)
