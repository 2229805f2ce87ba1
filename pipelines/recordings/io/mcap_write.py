"""Write MCAP files: JSON, protobuf and ROS 2 topics (tests, benchmarks, synthetic recordings).

Messages are given per topic as ``(log_time_ns, message)`` or
``(log_time_ns, publish_time_ns, message)`` tuples; all topics are merged into one file in
log-time order (as a logger writes them). Two helpers build message lists from sample arrays:

* :func:`scalars` — one message per sample: ``{"value": v}`` (plus a ``timestamp``);
* :func:`blocks` — one message per block of samples, in the block convention of
  ``docs/mcap.md``: ``{"t0_ns": start, "rate_hz": r, "samples": [...]}`` (or ``t_ns`` / ``t``
  offsets instead of ``rate_hz``).

Example::

    t = 1_700_000_000_000_000_000 + np.arange(10_000) * 1_000_000      # 1 kHz, ns
    write_mcap_json("rig.mcap", {
        "/rig/torque": blocks(t, {"samples": torque}, 100, rate_hz=1000.0, unit="N·m"),
        "/rig/speed": scalars(t[::10], {"value": speed[::10]}),
    })
    read_mcap("rig.mcap", ["/rig/torque.samples", "/rig/speed.value"])

For protobuf, :func:`protobuf_types` gives message classes built at run time (``ptoid.Scalar``,
``ptoid.SampleBlock``, ``ptoid.JointState``); :func:`write_mcap_protobuf` takes protobuf
messages or dicts plus the class. :func:`write_mcap_ros2` writes ROS 2 (CDR) messages from a
``.msg`` definition (:data:`JOINT_STATE_MSGDEF`, :data:`FLOAT64_MSGDEF`).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping, Sequence
from functools import lru_cache
from typing import Any, Literal

import numpy as np
from mcap.writer import CompressionType, IndexType, Writer

#: ``(log_time_ns, message)`` or ``(log_time_ns, publish_time_ns, message)``.
TimedMessage = tuple[int, Any] | tuple[int, int, Any]

_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE, "": CompressionType.NONE}


def _writer(path: str | os.PathLike[str], compression: str, chunk_size: int,
            summary: bool, profile: str = "") -> tuple[Writer, Any]:
    f = open(os.fspath(path), "wb")  # noqa: SIM115 - closed by _finish
    kw: dict[str, Any] = {}
    if not summary:
        kw = {"index_types": IndexType.NONE, "repeat_channels": False,
              "repeat_schemas": False, "use_statistics": False, "use_summary_offsets": False}
    w = Writer(f, chunk_size=chunk_size, compression=_COMPRESSION[compression],
               enable_crcs=True, enable_data_crcs=True, **kw)
    w.start(profile=profile, library="ptoid")
    return w, f


def _merged(topics: Mapping[str, Iterable[TimedMessage]]
            ) -> list[tuple[int, int, int, str, Any]]:
    """All messages as (log, order, publish, topic, msg), sorted by log time (stable)."""
    out: list[tuple[int, int, int, str, Any]] = []
    k = 0
    for topic, msgs in topics.items():
        for m in msgs:
            if len(m) == 3:
                log, pub, msg = m  # type: ignore[misc]
            else:
                log, msg = m  # type: ignore[misc]
                pub = log
            out.append((int(log), k, int(pub), topic, msg))
            k += 1
    out.sort(key=lambda r: (r[0], r[1]))
    return out


def _json_type(v: Any) -> str:
    if isinstance(v, bool):
        return "boolean"
    if isinstance(v, (int, float)):
        return "number"
    if isinstance(v, str):
        return "string"
    if isinstance(v, (list, tuple)):
        return "array"
    return "object"


def write_mcap_json(path: str | os.PathLike[str], topics: Mapping[str, Iterable[TimedMessage]],
                    *, compression: Literal["zstd", "lz4", "none"] = "zstd",
                    chunk_size: int = 1 << 20, summary: bool = True,
                    schema_names: Mapping[str, str] | None = None) -> None:
    """Write JSON-encoded topics.

    Parameters
    ----------
    path : path-like
        Output ``.mcap``.
    topics : mapping of topic to messages
        ``(log_time_ns, dict)`` or ``(log_time_ns, publish_time_ns, dict)`` per message (see
        :func:`scalars`, :func:`blocks`). NaN values are written as JSON ``NaN``.
    compression : {"zstd", "lz4", "none"}
        Chunk compression.
    chunk_size : int
        Chunk size, bytes (before compression).
    summary : bool
        Write the summary section (schemas, channels, statistics, chunk indexes). False gives
        a legal file that readers must scan linearly.
    schema_names : mapping, optional
        Schema name per topic (default: the topic without the leading "/", "/" → ".").
    """
    names = dict(schema_names or {})
    w, f = _writer(path, compression, chunk_size, summary)
    channels: dict[str, int] = {}
    try:
        for log, _k, pub, topic, msg in _merged(topics):
            cid = channels.get(topic)
            if cid is None:
                props = {k: {"type": _json_type(v)} for k, v in msg.items()}
                schema = json.dumps({"type": "object", "properties": props}).encode()
                sid = w.register_schema(names.get(topic, topic.strip("/").replace("/", ".")),
                                        "jsonschema", schema)
                cid = channels[topic] = w.register_channel(topic, "json", sid)
            w.add_message(cid, log_time=log, data=json.dumps(msg).encode(), publish_time=pub)
        w.finish()
    finally:
        f.close()


def scalars(time_ns: Sequence[int] | np.ndarray, columns: Mapping[str, np.ndarray], *,
            timestamp: bool = False, publish_offset_ns: int = 0) -> list[TimedMessage]:
    """One message per sample: ``{name: value, ...}`` for each column.

    Parameters
    ----------
    time_ns : array of int
        Sample times, ns: the messages' log time.
    columns : mapping of field name to array
        Values (same length as ``time_ns``).
    timestamp : bool
        Also write ``"timestamp": {"sec": s, "nsec": ns}`` (for ``time_source="header"``).
    publish_offset_ns : int
        publish_time = log_time + this (0: the same).
    """
    t = np.asarray(time_ns, dtype=np.int64)
    cols = {k: np.asarray(v).tolist() for k, v in columns.items()}
    out: list[TimedMessage] = []
    for i, ti in enumerate(t.tolist()):
        msg: dict[str, Any] = {}
        if timestamp:
            msg["timestamp"] = {"sec": ti // 1_000_000_000, "nsec": ti % 1_000_000_000}
        for k, v in cols.items():
            msg[k] = v[i]
        out.append((ti, ti + publish_offset_ns, msg))
    return out


def blocks(time_ns: Sequence[int] | np.ndarray, columns: Mapping[str, np.ndarray],
           block_size: int = 100, *, timing: Literal["rate", "t_ns", "t"] = "rate",
           rate_hz: float | None = None, unit: str | None = None,
           publish_offset_ns: int = 0) -> list[TimedMessage]:
    """Messages carrying blocks of samples, in the block convention of ``docs/mcap.md``.

    Parameters
    ----------
    time_ns : array of int
        Sample times, ns (shared by all columns).
    columns : mapping of field name to array
        Sample values per field (e.g. ``{"samples": torque}``).
    block_size : int
        Samples per message (the last block may be shorter).
    timing : {"rate", "t_ns", "t"}
        How sample times are stated: ``rate_hz`` (sample k at t0 + k/rate; exact only for
        uniformly sampled ``time_ns``), offsets ``t_ns`` (int ns, exact) or offsets ``t``
        (float s).
    rate_hz : float, optional
        Sample rate for ``timing="rate"``, Hz (default: from the median sample spacing).
    unit : str, optional
        Written as the block's ``unit`` field.
    publish_offset_ns : int
        publish_time = log_time + this.

    Each message is logged at its block's first sample time, which is also its ``t0_ns``.
    """
    t = np.asarray(time_ns, dtype=np.int64)
    if timing == "rate" and rate_hz is None:
        rate_hz = 1e9 / float(np.median(np.diff(t))) if t.size > 1 else 1.0
    cols = {k: np.asarray(v, dtype=np.float64) for k, v in columns.items()}
    out: list[TimedMessage] = []
    for a in range(0, t.size, block_size):
        tb = t[a:a + block_size]
        t0 = int(tb[0])
        msg: dict[str, Any] = {"t0_ns": t0}
        if timing == "rate":
            msg["rate_hz"] = rate_hz
        elif timing == "t_ns":
            msg["t_ns"] = (tb - t0).tolist()
        else:
            msg["t"] = ((tb - t0) * 1e-9).tolist()
        if unit is not None:
            msg["unit"] = unit
        for k, v in cols.items():
            msg[k] = v[a:a + block_size].tolist()
        out.append((t0, t0 + publish_offset_ns, msg))
    return out


# -- protobuf ------------------------------------------------------------------------------

@lru_cache(maxsize=1)
def protobuf_types() -> dict[str, type]:
    """Message classes of ``ptoid/signals.proto``, built at run time from a descriptor.

    ``ptoid.Time {int64 sec; uint32 nsec}``,
    ``ptoid.Scalar {Time timestamp; double value}``,
    ``ptoid.SampleBlock {int64 t0_ns; double rate_hz; repeated double samples;
    repeated int64 t_ns; repeated double t; string unit}``,
    ``ptoid.JointState {Time timestamp; repeated string name; repeated double position,
    velocity, effort}`` (rad, rad/s, N·m). Keys: "Time", "Scalar", "SampleBlock", "JointState".
    """
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    F = descriptor_pb2.FieldDescriptorProto
    fd = descriptor_pb2.FileDescriptorProto(name="ptoid/signals.proto", package="ptoid",
                                            syntax="proto3")

    def msg(name: str, fields: list[tuple[str, int, int, str]]) -> None:
        m = fd.message_type.add(name=name)
        for i, (fname, ftype, label, tname) in enumerate(fields, start=1):
            f = m.field.add(name=fname, number=i, type=ftype, label=label)  # type: ignore[arg-type]
            if tname:
                f.type_name = tname

    opt, rep = F.LABEL_OPTIONAL, F.LABEL_REPEATED
    msg("Time", [("sec", F.TYPE_INT64, opt, ""), ("nsec", F.TYPE_UINT32, opt, "")])
    msg("Scalar", [("timestamp", F.TYPE_MESSAGE, opt, ".ptoid.Time"),
                   ("value", F.TYPE_DOUBLE, opt, "")])
    msg("SampleBlock", [("t0_ns", F.TYPE_INT64, opt, ""), ("rate_hz", F.TYPE_DOUBLE, opt, ""),
                        ("samples", F.TYPE_DOUBLE, rep, ""), ("t_ns", F.TYPE_INT64, rep, ""),
                        ("t", F.TYPE_DOUBLE, rep, ""), ("unit", F.TYPE_STRING, opt, "")])
    msg("JointState", [("timestamp", F.TYPE_MESSAGE, opt, ".ptoid.Time"),
                       ("name", F.TYPE_STRING, rep, ""), ("position", F.TYPE_DOUBLE, rep, ""),
                       ("velocity", F.TYPE_DOUBLE, rep, ""), ("effort", F.TYPE_DOUBLE, rep, "")])
    pool = descriptor_pool.DescriptorPool()
    pool.Add(fd)
    return {name: message_factory.GetMessageClass(pool.FindMessageTypeByName(f"ptoid.{name}"))
            for name in ("Time", "Scalar", "SampleBlock", "JointState")}


def write_mcap_protobuf(path: str | os.PathLike[str],
                        topics: Mapping[str, tuple[type, Iterable[TimedMessage]]], *,
                        compression: Literal["zstd", "lz4", "none"] = "zstd",
                        chunk_size: int = 1 << 20, summary: bool = True) -> None:
    """Write protobuf topics: ``{topic: (message_class, messages)}``.

    Messages are instances of ``message_class`` or dicts (converted with
    ``google.protobuf.json_format.ParseDict``; e.g. the output of :func:`blocks` for
    ``ptoid.SampleBlock`` with the column named ``samples``). The schema is the class's
    ``FileDescriptorSet`` (as ``mcap_protobuf`` writes it).
    """
    from google.protobuf.json_format import ParseDict
    from mcap_protobuf.schema import register_schema

    w, f = _writer(path, compression, chunk_size, summary)
    classes = {topic: cls for topic, (cls, _m) in topics.items()}
    channels: dict[str, int] = {}
    try:
        for log, _k, pub, topic, msg in _merged({t: m for t, (_c, m) in topics.items()}):
            cls = classes[topic]
            if isinstance(msg, dict):
                msg = ParseDict(msg, cls())
            cid = channels.get(topic)
            if cid is None:
                sid = register_schema(w, cls)
                cid = channels[topic] = w.register_channel(topic, "protobuf", sid)
            w.add_message(cid, log_time=log, data=msg.SerializeToString(), publish_time=pub)
        w.finish()
    finally:
        f.close()


# -- ROS 2 ---------------------------------------------------------------------------------

_TIME_MSGDEF = "int32 sec\nuint32 nanosec\n"
_HEADER_MSGDEF = ("builtin_interfaces/Time stamp\nstring frame_id\n"
                  "================================================================================\n"
                  "MSG: builtin_interfaces/Time\n" + _TIME_MSGDEF)
#: ``sensor_msgs/msg/JointState`` with its dependencies (position rad, velocity rad/s,
#: effort N·m).
JOINT_STATE_MSGDEF = (
    "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
    "float64[] effort\n"
    "================================================================================\n"
    "MSG: std_msgs/Header\n" + _HEADER_MSGDEF)
#: ``std_msgs/msg/Float64``.
FLOAT64_MSGDEF = "float64 data\n"


def ros2_stamp(time_ns: int) -> dict[str, int]:
    """``builtin_interfaces/Time`` as a dict (``sec``, ``nanosec``)."""
    return {"sec": int(time_ns) // 1_000_000_000, "nanosec": int(time_ns) % 1_000_000_000}


def write_mcap_ros2(path: str | os.PathLike[str],
                    topics: Mapping[str, tuple[str, str, Iterable[TimedMessage]]], *,
                    compression: Literal["zstd", "lz4", "none"] = "zstd",
                    chunk_size: int = 1 << 20) -> None:
    """Write ROS 2 (CDR) topics: ``{topic: (datatype, msgdef_text, messages)}``.

    ``datatype`` e.g. ``"sensor_msgs/msg/JointState"`` with :data:`JOINT_STATE_MSGDEF`;
    messages are dicts of the message's fields (nested dicts for sub-messages).
    """
    from mcap_ros2.writer import Writer as Ros2Writer

    with open(os.fspath(path), "wb") as f:
        w = Ros2Writer(f, chunk_size=chunk_size, compression=_COMPRESSION[compression])
        schemas = {topic: w.register_msgdef(dt, text) for topic, (dt, text, _m) in topics.items()}
        for log, _k, pub, topic, msg in _merged({t: m for t, (_d, _x, m) in topics.items()}):
            w.write_message(topic, schemas[topic], msg, log_time=log, publish_time=pub)
        w.finish()
