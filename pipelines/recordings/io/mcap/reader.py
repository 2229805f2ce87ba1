"""Read signals out of MCAP files: :func:`read_mcap` and :func:`mcap_contents`.

A source names a topic and a field path, ``"/topic.field.path"`` — e.g.
``"/pto/joint_states.effort[0]"`` (one sample per message) or ``"/rig/torque.samples"`` (a
block of samples per message, timed by the block convention of ``docs/mcap.md``). Several
sources of one topic decode each message once.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import pandas as pd
from mcap.records import Channel, Schema

from ..frames import ReadReport, RecordingError, SignalSeries
from .decoders import Decoder, decoder_for, default_factories
from .fields import (
    KNOWN_UNITS,
    TIMING_NAMES,
    FieldMissing,
    Step,
    block_timing,
    close_first,
    flatten,
    format_path,
    header_time_ns,
    is_number,
    is_sequence,
    lookup,
    parse_path,
    resolve,
)
from .scan import NO_SUMMARY, Handler, ScanDamage, ScanLog, Scanner

TimeSource = Literal["log_time", "publish_time", "header"]
_TIME_SOURCES = ("log_time", "publish_time", "header")
#: Times at or after 2000-01-01 are taken as Unix-epoch (absolute UTC) times.
_EPOCH_2000_NS = 946_684_800 * 1_000_000_000
#: mcap_contents lists the elements of short arrays without sample times (joint arrays).
_LIST_ELEMENTS = 16
#: bytes a decoded sample holds while the file is read (a Python float and its time in
#: lists, the chunk and its messages, then the arrays; measured: 115 reading the 1.8 M samples
#: of a 5-minute ``ptoid simulate`` MCAP): the memory budget's frame share bounds their number
SAMPLE_BYTES = 120
#: messages between two checks of the decoded samples against the memory budget
BUDGET_EVERY = 4096


class _Skip(Exception):
    """A message that cannot give a sample (reported as garbled when salvaging)."""


@dataclass
class _Target:
    """Accumulates the samples of one source."""

    source: str
    path: str
    steps: tuple[Step, ...]
    topic: str = ""
    kind: str = ""  # "", "scalar" or "block"
    unit: str = ""
    times: list[int] = field(default_factory=list)  # scalar: one per sample
    values: list[Any] = field(default_factory=list)
    raw: list[Any] = field(default_factory=list)  # block: stated offsets (raw units)
    has_offsets: list[bool] = field(default_factory=list)  # block: per message
    starts: list[int] = field(default_factory=list)  # block: one per message
    counts: list[int] = field(default_factory=list)
    mult: list[float] = field(default_factory=list)
    div: list[float] = field(default_factory=list)

    def series(self) -> SignalSeries:
        value = np.array(self.values, dtype=np.float64)
        if self.kind == "block":
            counts = np.array(self.counts, dtype=np.int64)
            first = np.cumsum(counts) - counts
            # position in the block (rate_hz blocks), replaced by the stated offsets elsewhere
            raw = (np.arange(value.size) - np.repeat(first, counts)).astype(np.float64)
            has = np.array(self.has_offsets, dtype=bool)
            if has.any():
                raw[np.repeat(has, counts)] = np.array(self.raw, dtype=np.float64)
            mult = np.repeat(np.array(self.mult), counts)
            div = np.repeat(np.array(self.div), counts)
            time = np.repeat(np.array(self.starts, dtype=np.int64), counts)
            time += np.rint(raw * mult / div).astype(np.int64)
        else:
            time = np.array(self.times, dtype=np.int64)
        nan = np.isnan(value)
        flag = nan.astype(np.uint8) if nan.any() else None
        return SignalSeries(self.source, time, value, self.unit, flag)


class _TopicHandler:
    """Decodes the messages of one channel and hands each target its samples."""

    def __init__(self, reader: _Reader, channel: Channel, schema: Schema | None,
                 decode: Decoder, targets: list[_Target]):
        self.reader = reader
        self.topic = channel.topic
        self.schema_name = schema.name if schema else ""
        self.decode = decode
        self.targets = targets
        self.received = 0
        self.time_source = reader.time_source

    def __call__(self, log_time: int, publish_time: int, data: bytes, offset: int) -> None:
        self.received += 1
        if self.received % BUDGET_EVERY == 0:
            self.reader.check_budget()
        try:
            obj = self.decode(data)
        except Exception as exc:  # noqa: BLE001 - any decoder's failure
            self.reader.bad_message(self.topic, log_time, offset,
                                    f"the message does not decode ({type(exc).__name__}: {exc})")
            return
        self.reader.decoded += 1
        for tg in self.targets:
            try:
                self._add(tg, obj, log_time, publish_time)
            except _Skip as why:
                self.reader.bad_message(self.topic, log_time, offset, f"{tg.source}: {why}")

    def _add(self, tg: _Target, obj: Any, log_time: int, publish_time: int) -> None:
        try:
            parent, v = resolve(obj, tg.steps)
        except FieldMissing as miss:
            if not tg.kind:
                raise RecordingError(self.reader.missing_field(tg, miss)) from None
            raise _Skip(f"field {miss.at!r} missing") from None
        if self.time_source == "log_time":
            t0 = log_time
        elif self.time_source == "publish_time":
            t0 = publish_time
        else:
            h = header_time_ns(parent, obj)
            if h is None:
                if not tg.kind:
                    raise RecordingError(
                        f"{self.reader.path}: {tg.source}: time_source='header' but the message"
                        " has no header time (t0_ns, header.stamp, timestamp or stamp; see"
                        " docs/mcap.md); use time_source='log_time' or 'publish_time'")
                raise _Skip("no header time in the message")
            t0 = h
        if v is None or isinstance(v, bool) or is_number(v):
            if not tg.kind:
                self._first(tg, "scalar", parent)
            elif tg.kind != "scalar":
                raise _Skip("the field is a scalar here but an array in earlier messages")
            tg.times.append(t0)
            tg.values.append(v)
            return
        if not is_sequence(v):
            msg = (f"{self.reader.path}: {tg.source}: field is a {type(v).__name__}, not a"
                   " number or an array of numbers")
            if not tg.kind:
                raise RecordingError(msg)
            raise _Skip(msg)
        timing = block_timing(parent, obj)
        if timing is None:
            if not tg.kind:
                raise RecordingError(
                    f"{self.reader.path}: {tg.source}: array field without sample times; index"
                    f" one element ({tg.source}[0]) or give the block t_ns, t or rate_hz"
                    " (block convention, docs/mcap.md)")
            raise _Skip("array without sample times (t_ns, t or rate_hz)")
        if not tg.kind:
            self._first(tg, "block", parent)
        elif tg.kind != "block":
            raise _Skip("the field is an array here but a scalar in earlier messages")
        raw, mult, div = timing
        n = len(v)
        if raw is not None:
            if len(raw) != n:
                raise _Skip(f"{n} samples but {len(raw)} sample times")
            tg.raw.extend(raw)
        tg.has_offsets.append(raw is not None)
        tg.values.extend(v)
        tg.starts.append(t0)
        tg.counts.append(n)
        tg.mult.append(mult)
        tg.div.append(div)

    def _first(self, tg: _Target, kind: str, parent: Any) -> None:
        tg.kind = kind
        leaf = next((s for s in reversed(tg.steps) if isinstance(s, str)), "")
        first = next((s for s in tg.steps if isinstance(s, str)), "")
        unit = KNOWN_UNITS.get(self.schema_name, {}).get(first, "")
        for name in (f"{leaf}_unit", "unit"):
            u = lookup(parent, (name,))
            if isinstance(u, str) and u:
                unit = u
                break
        tg.unit = unit


class _Reader:
    def __init__(self, path: str, sources: list[str], time_source: str, salvage: bool):
        self.path = path
        self.time_source = time_source
        self.salvage = salvage
        self.factories = default_factories()
        self.decoded = 0
        self.garbled: list[tuple[int, str]] = []
        self.targets: dict[str, _Target] = {}
        self.bound: dict[str, str] = {}  # source -> topic
        self.handlers: dict[int, _TopicHandler] = {}
        self.topics: dict[str, Channel] = {}
        self.first_msgs: dict[str, Any] = {}
        for src in sources:
            if not src.startswith("/") or "." not in src:
                raise RecordingError(
                    f"{path}: bad MCAP source {src!r}: expected '/topic.field.path', e.g."
                    " '/pto/joint_states.effort[0]' or '/rig/torque.samples'")
            self.targets[src] = _Target(src, "", ())

    # -- scanner callbacks -------------------------------------------------------------------
    def on_channel(self, channel: Channel, schema: Schema | None) -> Handler | None:
        topic = channel.topic
        self.topics.setdefault(topic, channel)
        mine: list[_Target] = []
        for src, tg in self.targets.items():
            if not src.startswith(topic + "."):
                continue
            old = self.bound.get(src)
            if old is not None and old != topic:
                if len(old) >= len(topic) or any(
                        h.received for h in self.handlers.values() if h.topic == old):
                    continue
                for h in self.handlers.values():
                    if h.topic == old and tg in h.targets:
                        h.targets.remove(tg)
            try:
                tg.steps = parse_path(src[len(topic) + 1:])
            except ValueError as exc:
                raise RecordingError(f"{self.path}: source {src!r}: {exc}") from None
            tg.path = src[len(topic) + 1:]
            tg.topic = topic
            self.bound[src] = topic
            mine.append(tg)
        if not mine:
            return None
        try:
            decode = decoder_for(self.factories, channel.message_encoding, schema)
        except Exception as exc:  # noqa: BLE001 - schema parse errors of the support packages
            raise RecordingError(
                f"{self.path}: topic {topic}: cannot build a decoder for schema"
                f" {schema.name if schema else '(none)'!r} ({exc})") from exc
        if decode is None:
            raise RecordingError(
                f"{self.path}: topic {topic}: no decoder for message encoding"
                f" {channel.message_encoding!r} (schema encoding"
                f" {schema.encoding if schema else '(none)'!r}); supported: json, protobuf,"
                " cdr (ROS 2)")
        h = _TopicHandler(self, channel, schema, decode, mine)
        self.handlers[channel.id] = h
        return h

    def check_budget(self) -> None:
        """Refuse a file whose decoded samples would not fit the memory budget (many small
        chunks each under the chunk cap can still hold billions of samples).

        Raises
        ------
        MemoryBudgetError
            Naming the file, the samples so far and the budget.
        """
        from pipelines.recordings import budget

        n = sum(len(tg.values) for tg in self.targets.values())
        cap = budget.current()
        if n * SAMPLE_BYTES > cap.frame_bytes:
            raise cap.refuse(self.path, f"its decoded samples ({n:,} so far, about "
                             f"{SAMPLE_BYTES} bytes each while read)",
                             f"{budget.format_size(cap.frame_bytes)} of samples",
                             "read fewer sources, or give more memory")

    def check_bound(self) -> None:
        for src in self.targets:
            if src not in self.bound:
                avail = close_first(src.split(".", 1)[0], sorted(self.topics))
                raise RecordingError(
                    f"{self.path}: no topic for source {src!r}; topics in the file:"
                    f" {', '.join(avail) or '(none)'}")

    def bad_message(self, topic: str, log_time: int, offset: int, what: str) -> None:
        text = f"{topic} message at log time {log_time} ns (record at byte {offset}): {what}"
        if not self.salvage:
            raise RecordingError(f"{self.path}: {text}; salvage=True skips such messages")
        self.garbled.append((offset, text))

    def missing_field(self, tg: _Target, miss: FieldMissing) -> str:
        avail = close_first(miss.at, miss.available)
        return (f"{self.path}: topic {tg.topic} has no field {miss.at!r} (source {tg.source!r});"
                f" fields there: {', '.join(avail) or '(none)'}")


def read_mcap(path: str | os.PathLike[str], sources: list[str], *,
              time_source: TimeSource | str = "log_time", salvage: bool = False
              ) -> tuple[dict[str, SignalSeries], ReadReport]:
    """Read signals from an MCAP file (JSON, protobuf or ROS 2 messages).

    Parameters
    ----------
    path : path-like
        The ``.mcap`` file.
    sources : list of str
        ``"/topic.field.path"`` per signal, e.g. ``"/pto/joint_states.effort[0]"``. A scalar
        field gives one sample per message; an array field gives a block of samples per
        message, timed by the block convention (``t_ns``/``t``/``rate_hz``, ``docs/mcap.md``).
    time_source : {"log_time", "publish_time", "header"}
        The clock of every returned series: the record's log or publish time, or a time in the
        message (``t0_ns``, ``header.stamp``, ``timestamp`` or ``stamp``). For blocks it is the
        time of the block's first sample.
    salvage : bool
        Instead of raising on damage (file cut short, bad CRC, undecompressable chunk,
        undecodable message), skip it, read all the rest and say what was lost in the report.

    Returns
    -------
    signals : dict of str to SignalSeries
        Keyed by source; times int64 ns on the chosen clock (as recorded: Unix epoch ns for the
        usual loggers), values float64 (NaN, flag 1, where the message had null), in message
        order. Units: the block's ``unit`` field, or the known units of
        ``sensor_msgs/JointState`` / ``foxglove.JointState`` (rad, rad/s, N·m), else "".
    report : ReadReport
        ``frames`` = messages decoded from the requested topics; ``damage`` / ``garbled`` /
        ``truncated_at`` (start of the incomplete record) describe what was lost;
        ``start_time_ns`` = earliest sample time when it is a Unix-epoch time.

    Raises
    ------
    RecordingError
        Damage (unless ``salvage``), a topic or field not in the file (the message lists those
        that are, close matches first), an array field without sample times, no decoder.
    """
    if time_source not in _TIME_SOURCES:
        raise ValueError(f"time_source must be one of {_TIME_SOURCES}, not {time_source!r}")
    p = os.fspath(path)
    rd = _Reader(p, list(sources), time_source, salvage)
    log = _scan(p, rd.on_channel, salvage, rd.check_bound)
    rd.check_bound()
    signals = {src: tg.series() for src, tg in rd.targets.items()}
    report = _report(p, log, rd.decoded, rd.garbled)
    firsts = [int(s.time.min()) for s in signals.values() if len(s)]
    if firsts and min(firsts) >= _EPOCH_2000_NS:
        report.start_time_ns = min(firsts)
    return signals, report


def _scan(path: str, on_channel: Callable[[Channel, Schema | None], Handler | None],
          salvage: bool, on_ready: Callable[[], None] | None = None) -> ScanLog:
    try:
        f = open(path, "rb")  # noqa: SIM115 - closed below
    except OSError as exc:
        raise RecordingError(f"{path}: cannot open ({exc.strerror})") from exc
    with f:
        sc = Scanner(f, salvage=salvage)
        try:
            return sc.scan(on_channel, on_ready)
        except ScanDamage as dmg:
            if dmg.fatal:
                raise RecordingError(f"{path}: {dmg.what}") from None
            if salvage and dmg.truncated:
                sc.log.damage.append(dmg)
                return sc.log
            hint = ("; salvage=True reads the "
                    f"{sc.log.messages} message(s) before it" if dmg.truncated else
                    "; salvage=True skips the damaged part and reads the rest")
            raise RecordingError(f"{path}: {dmg.what}{hint}") from None


def _report(path: str, log: ScanLog, decoded: int, garbled: list[tuple[int, str]]
            ) -> ReadReport:
    parts = [d.what for d in log.damage]
    if log.recovered_partial:
        parts.append(f"{log.recovered_partial} message(s) recovered from the chunk cut short"
                     " (its CRC cannot be checked)")
    if log.summary_problem and log.summary_problem != NO_SUMMARY:
        lost = "" if log.damage else " (no message lost)"
        parts.append(f"{log.summary_problem}; read by linear scan{lost}")
    gl = [(d.offset, d.what) for d in log.damage if not d.truncated] + garbled
    return ReadReport(source=path, frames=decoded, garbled=sorted(gl),
                      truncated_at=log.truncated_at, damage="; ".join(parts))


def mcap_contents(path: str | os.PathLike[str]) -> pd.DataFrame:
    """What an MCAP file holds, one row per numeric field of every topic.

    Columns: ``topic``, ``schema``, ``encoding``, ``messages``, ``rate_hz`` (messages per second
    of log time), ``field`` (path inside the message), ``source`` (``"/topic.field"`` for
    :func:`read_mcap`), ``kind`` (``"scalar"``, ``"array"`` or ``"time"`` for the fields of the
    block convention), ``length`` (elements, in the first message), ``block`` (an array with
    sample times: a block of samples), ``samples_per_s``. Fields are taken from each topic's
    first message; a topic whose messages do not decode gets one row with ``field`` "".
    A damaged file is listed as far as it reads; ``df.attrs["report"]`` holds the report.
    """
    p = os.fspath(path)
    factories = default_factories()
    stats: dict[int, list[Any]] = {}  # channel id -> [channel, schema, n, first, last, msg]

    def on_channel(ch: Channel, schema: Schema | None) -> Handler:
        st: list[Any] = [ch, schema, 0, 0, 0, None]
        stats[ch.id] = st

        def count(log_time: int, _pub: int, data: bytes, _off: int) -> None:
            if st[2] == 0:
                st[3] = log_time
                st[5] = data
            st[2] += 1
            st[4] = log_time
        return count

    log = _scan(p, on_channel, salvage=True)
    rows: list[dict[str, Any]] = []
    for ch, schema, n, first, last, data in stats.values():
        rate = (n - 1) / ((last - first) * 1e-9) if n > 1 and last > first else float("nan")
        base = {"topic": ch.topic, "schema": schema.name if schema else "",
                "encoding": ch.message_encoding, "messages": n, "rate_hz": rate}
        fields: list[dict[str, Any]] = []
        if data is not None:
            try:
                dec = decoder_for(factories, ch.message_encoding, schema)
                msg = dec(data) if dec else None
            except Exception:  # noqa: BLE001 - listed without fields
                msg = None
            if msg is not None:
                for steps, kind, length, parent in flatten(msg):
                    name = format_path(steps)
                    is_block = kind == "array" and block_timing(parent, msg) is not None
                    if steps[-1] in TIMING_NAMES:
                        kind = "time"
                        is_block = False
                    fields.append({"field": name, "source": f"{ch.topic}.{name}", "kind": kind,
                                   "length": length, "block": is_block,
                                   "samples_per_s": rate * (length if is_block else 1)})
                    if kind == "array" and not is_block and 0 < length <= _LIST_ELEMENTS:
                        fields.extend({"field": f"{name}[{i}]", "source": f"{ch.topic}.{name}[{i}]",
                                       "kind": "scalar", "length": 1, "block": False,
                                       "samples_per_s": rate} for i in range(length))
        if not fields:
            fields = [{"field": "", "source": "", "kind": "", "length": 0, "block": False,
                       "samples_per_s": float("nan")}]
        rows.extend({**base, **f} for f in fields)
    df = pd.DataFrame(rows, columns=["topic", "schema", "encoding", "messages", "rate_hz",
                                     "field", "source", "kind", "length", "block",
                                     "samples_per_s"])
    df.attrs["report"] = _report(p, log, sum(s[2] for s in stats.values()), []).to_dict()
    return df
