"""MCAP round trips: write JSON / protobuf / ROS 2 topics → read_mcap → identical samples.

Values must come back bit-for-bit (JSON writes floats with repr, protobuf and CDR carry
float64), times to the nanosecond (all time conventions are integer ns or exact in float64
for the offsets used).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from mcap.reader import make_reader

from pipelines.recordings.io.frames import RecordingError
from pipelines.recordings.io.mcap import JsonDecoderFactory, mcap_contents, read_mcap
from pipelines.recordings.io.mcap_write import (
    FLOAT64_MSGDEF,
    JOINT_STATE_MSGDEF,
    blocks,
    protobuf_types,
    ros2_stamp,
    scalars,
    write_mcap_json,
    write_mcap_protobuf,
    write_mcap_ros2,
)

T0 = 1_700_000_000_000_000_000  # as in conftest.py (not imported: conftest names collide)


def _same(s, t, v):
    np.testing.assert_array_equal(s.time, t)
    np.testing.assert_array_equal(s.value, v)


def test_json_scalar_topics_and_time_sources(tmp_path, samples):
    t, torque, speed = samples
    p = tmp_path / "scalar.mcap"
    write_mcap_json(p, {"/rig/torque": scalars(t, {"value": torque}, timestamp=True,
                                               publish_offset_ns=250_000),
                        "/rig/speed": scalars(t[::10], {"value": speed[::10]})})
    sig, rep = read_mcap(p, ["/rig/torque.value", "/rig/speed.value"])
    _same(sig["/rig/torque.value"], t, torque)
    _same(sig["/rig/speed.value"], t[::10], speed[::10])
    assert rep.frames == t.size + t[::10].size and rep.damage == "" and not rep.garbled
    assert rep.start_time_ns == int(t[0])
    sig, _ = read_mcap(p, ["/rig/torque.value"], time_source="publish_time")
    _same(sig["/rig/torque.value"], t + 250_000, torque)
    sig, _ = read_mcap(p, ["/rig/torque.value"], time_source="header")
    _same(sig["/rig/torque.value"], t, torque)


@pytest.mark.parametrize("timing", ["rate", "t_ns", "t"])
def test_json_block_topics(tmp_path, samples, timing):
    t, torque, speed = samples
    if timing == "rate":  # rate_hz states a uniform clock: use one
        t = T0 + np.arange(t.size, dtype=np.int64) * 1_000_000
    p = tmp_path / f"blocks_{timing}.mcap"
    write_mcap_json(p, {"/rig/block": blocks(t, {"torque": torque, "speed": speed}, 100,
                                             timing=timing, unit="N·m")})
    for ts in ("log_time", "publish_time", "header"):
        sig, rep = read_mcap(p, ["/rig/block.torque", "/rig/block.speed"], time_source=ts)
        _same(sig["/rig/block.torque"], t, torque)
        _same(sig["/rig/block.speed"], t, speed)
        assert sig["/rig/block.torque"].unit == "N·m"
        assert rep.frames == 30


def test_block_offsets_relative_to_the_message_clock(tmp_path):
    """Block start = the message time on the chosen clock (docs/mcap.md)."""
    p = tmp_path / "clock.mcap"
    msg = {"t0_ns": 5_000, "t_ns": [0, 10, 30], "samples": [1.0, 2.0, 3.0]}
    write_mcap_json(p, {"/b": [(1_000, 2_000, msg)]})
    for ts, start in (("log_time", 1_000), ("publish_time", 2_000), ("header", 5_000)):
        sig, _ = read_mcap(p, ["/b.samples"], time_source=ts)
        np.testing.assert_array_equal(sig["/b.samples"].time, start + np.array([0, 10, 30]))


def test_nested_fields_and_indexing(tmp_path):
    p = tmp_path / "nested.mcap"
    msgs = [(T0 + i * 10_000_000,
             {"header": {"stamp": {"sec": 1_700_000_000, "nanosec": i * 10_000_000}},
              "rig": {"shaft": [{"torque": {"rate_hz": 1000.0, "samples": [i, i + 0.5]}}],
                      "speeds": [i * 1.0, -i * 1.0]}})
            for i in range(5)]
    write_mcap_json(p, {"/n": msgs})
    sig, _ = read_mcap(p, ["/n.rig.shaft[0].torque.samples", "/n.rig.speeds[1]"],
                       time_source="header")
    s = sig["/n.rig.shaft[0].torque.samples"]
    np.testing.assert_array_equal(s.value, np.ravel([[i, i + 0.5] for i in range(5)]))
    np.testing.assert_array_equal(
        s.time, np.ravel([[T0 + i * 10_000_000, T0 + i * 10_000_000 + 1_000_000]
                          for i in range(5)]))
    np.testing.assert_array_equal(sig["/n.rig.speeds[1]"].value, -np.arange(5.0))


def test_protobuf_blocks_scalars_joint_state(tmp_path, samples):
    t, torque, speed = samples
    P = protobuf_types()
    p = tmp_path / "pb.mcap"
    js = [(int(ti), {"timestamp": {"sec": int(ti) // 10**9, "nsec": int(ti) % 10**9},
                     "name": ["pto"], "position": [0.0], "velocity": [float(w)],
                     "effort": [float(q)]}) for ti, w, q in zip(t[:500], speed[:500], torque[:500],
                                                             strict=True)]
    write_mcap_protobuf(p, {
        "/pb/torque": (P["SampleBlock"], blocks(t, {"samples": torque}, 100, timing="t_ns")),
        "/pb/speed": (P["Scalar"], scalars(t, {"value": speed}, timestamp=True)),
        "/pb/joint_states": (P["JointState"], js)})
    sig, rep = read_mcap(p, ["/pb/torque.samples", "/pb/speed.value",
                             "/pb/joint_states.effort[0]", "/pb/joint_states.velocity[0]"],
                         time_source="header")
    _same(sig["/pb/torque.samples"], t, torque)
    _same(sig["/pb/speed.value"], t, speed)
    _same(sig["/pb/joint_states.effort[0]"], t[:500], torque[:500])
    assert sig["/pb/joint_states.effort[0]"].unit == "N·m"
    assert sig["/pb/joint_states.velocity[0]"].unit == "rad/s"
    assert rep.frames == 30 + 3000 + 500


def test_ros2_joint_state_and_float64(tmp_path, samples):
    t, torque, speed = samples
    t, torque, speed = t[:400], torque[:400], speed[:400]
    p = tmp_path / "ros2.mcap"
    js = [(int(ti) + 7_000, {"header": {"stamp": ros2_stamp(int(ti)), "frame_id": "pto"},
                             "name": ["in", "out"], "position": [0.0, 0.0],
                             "velocity": [float(w), float(w) / 2], "effort": [float(q), -1.0]})
          for ti, w, q in zip(t, speed, torque, strict=True)]
    write_mcap_ros2(p, {
        "/pto/joint_states": ("sensor_msgs/msg/JointState", JOINT_STATE_MSGDEF, js),
        "/pto/torque": ("std_msgs/msg/Float64", FLOAT64_MSGDEF,
                        [(int(ti), {"data": float(q)}) for ti, q in zip(t, torque, strict=True)])})
    srcs = ["/pto/joint_states.effort[0]", "/pto/joint_states.velocity[1]", "/pto/torque.data"]
    sig, _ = read_mcap(p, srcs)
    _same(sig["/pto/joint_states.effort[0]"], t + 7_000, torque)
    _same(sig["/pto/joint_states.velocity[1]"], t + 7_000, speed / 2)
    _same(sig["/pto/torque.data"], t, torque)
    assert sig["/pto/joint_states.effort[0]"].unit == "N·m"
    sig, _ = read_mcap(p, ["/pto/joint_states.effort[0]"], time_source="header")
    _same(sig["/pto/joint_states.effort[0]"], t, torque)
    with pytest.raises(RecordingError, match="no header time"):
        read_mcap(p, ["/pto/torque.data"], time_source="header")


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
@pytest.mark.parametrize("summary", [True, False])
def test_file_layouts(tmp_path, samples, compression, summary):
    """Chunk compression, small chunks, with and without a summary: same samples."""
    t, torque, _ = samples
    p = tmp_path / "layout.mcap"
    write_mcap_json(p, {"/b": blocks(t, {"samples": torque}, 50, timing="t_ns"),
                        "/s": scalars(t[::7], {"value": torque[::7]})},
                    compression=compression, summary=summary, chunk_size=8192)
    sig, rep = read_mcap(p, ["/b.samples", "/s.value"])
    _same(sig["/b.samples"], t, torque)
    _same(sig["/s.value"], t[::7], torque[::7])
    assert rep.damage == ""


def test_null_values_are_nan_with_flag(tmp_path):
    p = tmp_path / "null.mcap"
    write_mcap_json(p, {"/s": [(1, {"v": 1.0}), (2, {"v": None}), (3, {"v": 3.0})],
                        "/b": [(1, {"rate_hz": 10.0, "x": [1.0, None]})]})
    sig, _ = read_mcap(p, ["/s.v", "/b.x"])
    np.testing.assert_array_equal(sig["/s.v"].flag, [0, 1, 0])
    assert np.isnan(sig["/s.v"].value[1]) and np.isnan(sig["/b.x"].value[1])


def test_missing_topic_and_field_name_alternatives(tmp_path, samples):
    t, torque, _ = samples
    p = tmp_path / "m.mcap"
    write_mcap_json(p, {"/rig/torque": blocks(t, {"samples": torque}, 100),
                        "/rig/speed": scalars(t, {"value": torque})})
    with pytest.raises(RecordingError, match=r"no topic .*'/rig/torq\.samples'.*"
                                             r"topics in the file: /rig/torque"):
        read_mcap(p, ["/rig/torq.samples"])
    with pytest.raises(RecordingError, match=r"no field 'sample'.*fields there: samples"):
        read_mcap(p, ["/rig/torque.sample"])
    with pytest.raises(RecordingError, match=r"m\.mcap.*bad MCAP source"):
        read_mcap(p, ["rig/torque"])


def test_array_without_sample_times_asks_for_an_index(tmp_path):
    p = tmp_path / "a.mcap"
    write_mcap_json(p, {"/js": [(1, {"effort": [1.0, 2.0]})]})
    with pytest.raises(RecordingError, match=r"without sample times.*/js\.effort\[0\]"):
        read_mcap(p, ["/js.effort"])
    sig, _ = read_mcap(p, ["/js.effort[1]"])
    assert sig["/js.effort[1]"].value.tolist() == [2.0]


def test_unknown_encoding_is_named(tmp_path):
    from mcap.writer import Writer

    p = tmp_path / "cbor.mcap"
    with open(p, "wb") as f:
        w = Writer(f)
        w.start()
        cid = w.register_channel("/x", "cbor", 0)
        w.add_message(cid, log_time=1, data=b"\xa0", publish_time=1)
        w.finish()
    with pytest.raises(RecordingError, match="no decoder for message encoding 'cbor'"):
        read_mcap(p, ["/x.v"])


def test_contents_lists_topics_fields_kinds(tmp_path, samples):
    t, torque, _ = samples
    p = tmp_path / "c.mcap"
    write_mcap_json(p, {"/rig/torque": blocks(t, {"samples": torque}, 100, rate_hz=1000.0),
                        "/js": [(int(ti), {"effort": [1.0, 2.0]}) for ti in t[::10]]})
    df = mcap_contents(p)
    row = df[df.source == "/rig/torque.samples"].iloc[0]
    assert (row.kind, row.length, bool(row.block), row.messages) == ("array", 100, True, 30)
    assert row.samples_per_s == pytest.approx(1000.0, rel=0.01)  # 30 blocks, jittered clock
    assert set(df[df.topic == "/rig/torque"].kind) == {"array", "time"}
    js = df[df.topic == "/js"]
    assert {"/js.effort", "/js.effort[0]", "/js.effort[1]"} <= set(js.source)
    assert js[js.source == "/js.effort"].iloc[0].block == False  # noqa: E712 - numpy bool
    assert js.iloc[0].rate_hz == pytest.approx(100.0, rel=0.01)


def test_json_decoder_factory_with_mcap_reader(tmp_path):
    p = tmp_path / "j.mcap"
    write_mcap_json(p, {"/s": [(1, {"v": 1.5})]})
    with open(p, "rb") as f:
        r = make_reader(f, decoder_factories=[JsonDecoderFactory()])
        (m,) = list(r.iter_decoded_messages())
    assert m.decoded_message == {"v": 1.5}
    assert json.loads(m.message.data) == {"v": 1.5}
