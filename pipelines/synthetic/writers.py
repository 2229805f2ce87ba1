"""Writers of synthetic recordings, chosen by suffix, with the truth and channel-map sidecars.

============  ==============================================================================
suffix        content
============  ==============================================================================
``.blf``      CAN frames, python-can ``BLFWriter`` (zlib level 6), header start time fixed
``.asc``      CAN frames, python-can ``ASCWriter``; header dates are the fixed start (UTC)
``.log``      CAN frames, python-can ``CanutilsLogWriter`` (candump ``-L``), interface can0
``.mcap``     JSON topics (see :func:`write_mcap`), zstd chunks, library ``ptoid-synthetic``
``.parquet``  the DAQ table (``Recording.table``)
``.csv``      the DAQ table
============  ==============================================================================

Beside every file ``F`` go ``F.truth.json`` and ``F.signals.toml`` (e.g. ``run.blf`` →
``run.blf.truth.json``, ``run.blf.signals.toml``). Nothing depends on the wall clock.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from pipelines.synthetic.recording import TELEMETRY, Recording
from pipelines.synthetic.truth import channel_map_toml, truth

__all__ = ["FORMATS", "sidecar_paths", "write_can", "write_mcap", "write_recording",
           "write_table"]

#: suffix -> format family
FORMATS = {".blf": "can", ".asc": "can", ".log": "can", ".mcap": "mcap",
           ".parquet": "table", ".pq": "table", ".csv": "table"}
#: MCAP library string (fixed: the files must not depend on the mcap version's string)
MCAP_LIBRARY = "ptoid-synthetic"


def sidecar_paths(path: Path) -> tuple[Path, Path]:
    """``(F.truth.json, F.signals.toml)`` of a recording file ``F``."""
    return path.with_name(path.name + ".truth.json"), path.with_name(path.name + ".signals.toml")


def _messages(rec: Recording, channel: int | str) -> Iterator[Any]:
    import can

    f = rec.frames()
    ts = (f.timestamp // 1000).tolist()  # whole µs since the epoch
    ids = f.arbitration_id.tolist()
    ext = f.is_extended.tolist()
    dlc = f.dlc.tolist()
    data = f.data
    for i in range(len(f)):
        yield can.Message(timestamp=ts[i] * 1e-6, arbitration_id=ids[i],
                          is_extended_id=ext[i], dlc=dlc[i], data=data[i, :dlc[i]].tobytes(),
                          channel=channel)


def _asc_writer(path: Path, start: datetime) -> Any:
    import can

    class FixedDateASCWriter(can.ASCWriter):  # type: ignore[misc]
        """ASCWriter whose header dates are the recording start (UTC), not ``now()``."""

        def _format_header_datetime(self, dt: datetime) -> str:
            # CANoe's form with three millisecond digits (python-can 4.6 writes ".0")
            return start.strftime("%a %b %d %H:%M:%S.") + f"{start.microsecond // 1000:03d}" \
                + start.strftime(" %Y")

    w = FixedDateASCWriter(str(path), channel=1)
    # open the trigger block at the recording start, so that relative times are from t = 0
    t0 = start.timestamp()
    w.file.write(f"Begin Triggerblock {w._format_header_datetime(start)}\n")
    w.header_written = True
    w.started = w.last_timestamp = t0
    w.log_event("Start of measurement", t0)
    return w


def write_can(rec: Recording, path: Path, suffix: str | None = None) -> None:
    """Write the CAN frames to ``.blf``, ``.asc`` or ``.log`` (python-can writers)."""
    import can

    suffix = (suffix or path.suffix).lower()
    start = rec.start.timestamp()
    writer: Any
    if suffix == ".blf":
        writer = can.BLFWriter(str(path), channel=1, compression_level=6)
        writer.start_timestamp = start  # header start = t 0 (else: the first frame, to ms)
        channel: int | str = 0
    elif suffix == ".asc":
        writer = _asc_writer(path, rec.start)
        channel = 0
    elif suffix == ".log":
        writer = can.CanutilsLogWriter(str(path), channel="can0")
        channel = "can0"
    else:
        raise ValueError(f"no CAN writer for {suffix!r}")
    try:
        for msg in _messages(rec, channel):
            writer.on_message_received(msg)
    finally:
        writer.stop()


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def _decimals(step: float) -> int:
    return 12 if step <= 0 else max(0, int(np.ceil(-np.log10(step))) + 3)


SCALAR_SCHEMA = {
    "type": "object",
    "properties": {
        "stamp": {"type": "object", "properties": {"sec": {"type": "integer"},
                                                   "nanosec": {"type": "integer"}}},
        "value": {"type": "number"},
    },
}


def write_mcap(rec: Recording, path: Path, *, layout: str = "both") -> None:
    """Write the MCAP recording (JSON message encoding, ``jsonschema`` schemas).

    Topics (``log_time`` = ``publish_time`` = ``stamp`` = the sample time):

    - ``/rig/<channel>`` for ``torque``, ``load_torque`` (N·m), ``speed_in``, ``speed_out``
      (rad/s, referred), ``angle_in``, ``angle_out`` (rad, continuous): one sample per
      message, ``{"stamp": {"sec", "nanosec"}, "value": v}`` (``layout`` "scalar"/"both");
    - ``/rig/telemetry``: blocks of ``SensorSpec.block_size`` samples, ``{"stamp": first
      sample, "time_ns": [...], "torque": [...], ...}`` with the same samples
      (``layout`` "block"/"both"); the message's times are those of its last sample;
    - ``/tractor/engine_speed``, ``/tractor/pto_speed`` (rev/min): scalar, 100 Hz.

    Parameters
    ----------
    layout : {"both", "scalar", "block"}
        Which rig telemetry topics to write.
    """
    from mcap.writer import CompressionType, Writer

    if layout not in ("both", "scalar", "block"):
        raise ValueError(f"layout must be 'both', 'scalar' or 'block', found {layout!r}")
    t0 = rec.start_ns
    events: list[tuple[int, int, int, bytes]] = []  # (time, channel order, seq, payload)
    topics: list[tuple[str, str]] = []  # (topic, schema name)

    def scalar(topic: str, times: np.ndarray, values: np.ndarray, step: float) -> None:
        idx = len(topics)
        topics.append((topic, "ptoid.Scalar"))
        v = np.round(values, _decimals(step)).tolist()
        for i, t in enumerate((times + t0).tolist()):
            payload = json.dumps({"stamp": _stamp(t), "value": v[i]}, separators=(",", ":"))
            events.append((t, idx, i, payload.encode()))

    tele = rec.stream("telemetry")
    tt = tele.times.time_ns
    if layout in ("both", "scalar"):
        for q in TELEMETRY:
            scalar(f"/rig/{q}", tt, tele.values[q], tele.steps[q])
    if layout in ("both", "block"):
        idx = len(topics)
        topics.append(("/rig/telemetry", "ptoid.TelemetryBlock"))
        rounded = {q: np.round(tele.values[q], _decimals(tele.steps[q])) for q in TELEMETRY}
        b = rec.sensors.block_size
        for k, i in enumerate(range(0, tt.size, b)):
            ts = (tt[i:i + b] + t0).tolist()
            body: dict[str, Any] = {"stamp": _stamp(ts[0]), "time_ns": ts}
            body.update({q: rounded[q][i:i + b].tolist() for q in TELEMETRY})
            events.append((ts[-1], idx, k, json.dumps(body, separators=(",", ":")).encode()))
    for group, q in (("engine", "engine_speed"), ("pto", "pto_speed")):
        st = rec.stream(group)
        scalar(f"/tractor/{q}", st.times.time_ns, st.values[q], st.steps[q])
    events.sort(key=lambda e: (e[0], e[1], e[2]))

    block_schema = {"type": "object", "properties": {
        "stamp": SCALAR_SCHEMA["properties"]["stamp"],  # type: ignore[index]
        "time_ns": {"type": "array", "items": {"type": "integer"}},
        **{q: {"type": "array", "items": {"type": "number"}} for q in TELEMETRY}}}
    with path.open("wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD)
        w.start(profile="", library=MCAP_LIBRARY)
        schema_ids = {
            "ptoid.Scalar": w.register_schema(
                "ptoid.Scalar", "jsonschema", json.dumps(SCALAR_SCHEMA).encode()),
            "ptoid.TelemetryBlock": w.register_schema(
                "ptoid.TelemetryBlock", "jsonschema", json.dumps(block_schema).encode()),
        }
        channel_ids = []
        for topic, schema in topics:
            unit = "" if topic == "/rig/telemetry" else (
                "rpm" if topic.startswith("/tractor") else tele.units[topic.rsplit("/", 1)[1]])
            meta = {"unit": unit} if unit else {"units": json.dumps(tele.units)}
            channel_ids.append(w.register_channel(topic, "json", schema_ids[schema], meta))
        for t, idx, seq, payload in events:
            w.add_message(channel_ids[idx], log_time=t, data=payload, publish_time=t,
                          sequence=seq % 2**32)
        w.add_metadata("ptoid.synthetic", {"name": rec.name, "seed": str(rec.seed),
                                           "start_time": rec.start.isoformat()})
        w.finish()


def write_table(rec: Recording, path: Path, csv: bool | None = None) -> None:
    """Write the DAQ table (``time`` in s, SI channels, engine/p.t.o. speed in rpm)."""
    if csv if csv is not None else path.suffix.lower() == ".csv":
        rec.table.to_csv(path, index=False, float_format="%.12g")
    else:
        rec.table.to_parquet(path, index=False)


def write_recording(rec: Recording, path: str | Path, *, sidecars: bool = True,
                    mcap_layout: str = "both", suffix: str | None = None) -> list[Path]:
    """Write a recording by suffix, with its ``.truth.json`` and ``.signals.toml``.

    Parameters
    ----------
    rec : Recording
        From :func:`~pipelines.synthetic.recording.make_recording`.
    path : str or Path
        Output file: ``.blf``, ``.asc``, ``.log``, ``.mcap``, ``.parquet`` or ``.csv``.
    sidecars : bool
        Also write ``<file>.truth.json`` and ``<file>.signals.toml``.
    mcap_layout : {"both", "scalar", "block"}
        Rig telemetry topics of an MCAP file (:func:`write_mcap`).
    suffix : str, optional
        Format to write whatever the file's suffix (e.g. ``".csv"``).

    Returns
    -------
    list of Path
        The files written.
    """
    p = Path(path)
    sfx = (suffix or p.suffix).lower()
    fmt = FORMATS.get(sfx)
    if fmt is None:
        raise ValueError(f"no write support for recording format {sfx or '(none)'!r}; "
                         f"use one of {', '.join(FORMATS)}")
    if fmt == "can":
        write_can(rec, p, suffix=sfx)
    elif fmt == "mcap":
        write_mcap(rec, p, layout=mcap_layout)
    else:
        write_table(rec, p, csv=sfx == ".csv")
    out = [p]
    if sidecars:
        tpath, spath = sidecar_paths(p)
        text = channel_map_toml(rec, fmt, p.parent, p.name)
        spath.write_text(text, encoding="utf-8")
        tpath.write_text(json.dumps(truth(rec, fmt, p, text), indent=1, ensure_ascii=False)
                         + "\n", encoding="utf-8")
        out += [tpath, spath]
    return out
