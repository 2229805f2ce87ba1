"""The ``*.truth.json`` sidecar and the ``*.signals.toml`` channel map of a recording."""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from pipelines.synthetic.recording import TELEMETRY, Recording, unit_factor
from sim.driveline import Driveline
from sim.modal import TwoInertia, modal_analysis

__all__ = ["channel_map", "channel_map_toml", "driveline_truth", "truth"]

#: Canonical channels fed by each format family, in the order written.
CHANNELS = ("torque", "speed_in", "speed_out", "angle_in", "angle_out", "load_torque")


def _json_value(v: Any) -> Any:
    if isinstance(v, float | np.floating):
        f = float(v)
        return f if math.isfinite(f) else ("inf" if f > 0 else "-inf" if f < 0 else "nan")
    if isinstance(v, np.ndarray):
        return [_json_value(x) for x in v.tolist()]
    if isinstance(v, dict):
        return {str(k): _json_value(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_json_value(x) for x in v]
    if isinstance(v, np.integer):
        return int(v)
    return v


def driveline_truth(d: Driveline) -> dict[str, Any]:
    """Exact referred parameters of a driveline, its elements and its modes."""
    shafts = []
    for s in d.shafts:
        el: dict[str, Any] = {}
        if s.backlash is not None:
            el["backlash"] = {"gap": s.backlash.gap, "gap_referred": s.gap_referred,
                              "total_play_referred": 2 * s.gap_referred}
        if s.freeplay is not None:
            el["freeplay"] = {"gap": s.freeplay.gap, "gap_referred": s.gap_referred}
        if s.overrun is not None:
            el["overrun"] = {"pitch": s.overrun.pitch, "pitch_referred": s.pitch_referred}
        if s.slip is not None:
            ts, tb = s.slip_torque_referred
            el["slip"] = {"torque": s.slip.torque, "breakaway": s.slip.breakaway_torque,
                          "torque_referred": ts, "breakaway_referred": tb}
        if s.hardening is not None:
            el["hardening"] = {"k1": s.hardening.k1, "k1_referred": s.k1_referred}
        if s.hooke is not None:
            h = s.hooke
            el["hooke"] = {"angle": h.angle, "angle_deg": math.degrees(h.angle),
                           "arrangement": h.arrangement, "angle2": h.angle2, "phase": h.phase,
                           "split": h.split, "ratio_parameter": h.ratio_parameter}
        shafts.append({"name": s.name, "form": s.form, "ratio": s.ratio, "k": s.k, "c": s.c,
                       "segments": [dataclasses.asdict(g) for g in s.segments],
                       "elements": el})
    out: dict[str, Any] = {
        "name": d.name, "speed": d.speed, "speed_rpm": d.speed * 30.0 / math.pi,
        "drive": d.inertias[d.drive].name, "engine_ratio": d.inertias[d.drive].ratio,
        "measured_shaft": d.shafts[d.measured_shaft].name,
        "inertias": [{"name": i.name, "inertia": i.inertia, "ratio": i.ratio,
                      "referred": i.referred} for i in d.inertias],
        "shafts": shafts,
    }
    if d.n == 2:
        two = TwoInertia.from_driveline(d)
        out["two_inertia"] = {"I1": two.i1, "I2": two.i2, "k": two.k, "c": two.c,
                              "natural_frequency_hz": two.natural_frequency,
                              "damping_ratio": two.damping_ratio}
    # the eigen-decomposition's last bits depend on the CPU's LAPACK kernels: 12 significant
    # digits keep the file the same on every machine (bit-for-bit regeneration)
    out["modal"] = _significant(modal_analysis(d).to_dict(), MODAL_DIGITS)
    return out


#: significant digits of the modal results in the truth file
MODAL_DIGITS = 12


def _significant(v: Any, digits: int) -> Any:
    """Floats (in nested dicts and lists) rounded to ``digits`` significant digits."""
    if isinstance(v, float) and math.isfinite(v) and v != 0.0:
        return float(f"{v:.{digits - 1}e}")
    if isinstance(v, dict):
        return {k: _significant(x, digits) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_significant(x, digits) for x in v]
    return v


def _excitation(rec: Recording) -> list[dict[str, Any]]:
    out = []
    for e in rec.config.excitation:
        item = {"type": type(e).__name__}
        item.update(dataclasses.asdict(e))
        out.append(item)
    return out


def _unit(u: str) -> str:
    try:
        return u.encode("cp1252").decode("utf-8")
    except (UnicodeDecodeError, UnicodeEncodeError):
        return u


def _dbc_ref(rec: Recording, out_dir: Path) -> str:
    rel = os.path.relpath(rec.dbc_path.resolve(), out_dir.resolve())
    return rel if rel.count("..") <= 2 else str(rec.dbc_path.resolve())


def channel_map(rec: Recording, fmt: str, out_dir: Path) -> dict[str, Any]:
    """The channel map (``signals.toml`` content) that ingests a recording.

    Parameters
    ----------
    rec : Recording
        The recording.
    fmt : {"can", "mcap", "table"}
        Format family of the written file.
    out_dir : Path
        Directory of the map (the DBC path is written relative to it).
    """
    d = rec.config.driveline
    m: dict[str, Any] = {"description": f"synthetic recording {rec.name} ({fmt})"}
    ch: dict[str, dict[str, Any]] = {}
    if fmt == "can":
        m["dbc"] = [_dbc_ref(rec, out_dir)]
        for st in rec.can:
            for q, sig in st.signals.items():
                if q in CHANNELS and not q.startswith("angle"):  # CAN angles wrap at a turn
                    ch[q] = {"source": f"{st.name}.{sig}", "unit": _unit(st.units[q])}
                    if q.startswith("speed"):
                        ch[q]["ratio"] = 1.0
    elif fmt == "mcap":
        m["mcap"] = {"time_source": "publish_time"}
        for q in CHANNELS:
            ch[q] = {"source": f"/rig/{q}.value", "unit": rec.stream("telemetry").units[q]}
            if q.startswith("speed"):
                ch[q]["ratio"] = 1.0
    else:
        m["table"] = {"time_column": "time"}
        for q in CHANNELS:
            ch[q] = {"source": q, "unit": rec.stream("telemetry").units[q]}
            if q.startswith("speed"):
                ch[q]["ratio"] = 1.0
    m["resample"] = {"rate_hz": rec.sensors.telemetry_rate_hz}
    m["channels"] = {q: ch[q] for q in CHANNELS if q in ch}
    m["alternatives"] = {"engine_speed_ratio": d.inertias[d.drive].ratio}
    return m


def _toml_value(v: Any) -> str:
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return str(v)


def channel_map_toml(rec: Recording, fmt: str, out_dir: Path, recording_name: str) -> str:
    """``signals.toml`` text of :func:`channel_map`, with the alternatives as comments."""
    m = channel_map(rec, fmt, out_dir)
    n_e = m.pop("alternatives")["engine_speed_ratio"]
    lines = [f"# Channel map of {recording_name}: synthetic recording of {rec.name!r}",
             "# (written by ptoid simulate / ptoid synth; see docs/synthetic.md)",
             f"description = {_toml_value(m.pop('description'))}"]
    if "dbc" in m:
        lines.append(f"dbc = {_toml_value(m.pop('dbc'))}")
    for table in ("mcap", "table", "resample"):
        if table in m:
            lines += ["", f"[{table}]"]
            lines += [f"{k} = {_toml_value(v)}" for k, v in m.pop(table).items()]
    for q, spec in m["channels"].items():
        lines += ["", f"[channels.{q}]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in spec.items()]
    eng = _engine_source(rec, fmt)
    if eng is not None:
        lines += ["", "# Drive-side speed from the engine instead (engine speed / n_e):",
                  "# [channels.speed_in]", f"# source = {_toml_value(eng[0])}",
                  f"# unit = {_toml_value(eng[1])}", f"# ratio = {n_e!r}"]
    if fmt == "can":
        lines += ["", "# The CAN angle signals wrap at one turn (DBC range); not mapped:"]
        for st in rec.can:
            for q, sig in st.signals.items():
                if q.startswith("angle"):
                    lines.append(f"#   {q}: {st.name}.{sig} [{_unit(st.units[q])}]")
    return "\n".join(lines) + "\n"


def _engine_source(rec: Recording, fmt: str) -> tuple[str, str] | None:
    if fmt == "can":
        for st in rec.can:
            if "engine_speed" in st.signals:
                return f"{st.name}.{st.signals['engine_speed']}", _unit(st.units["engine_speed"])
        return None
    if fmt == "mcap":
        return "/tractor/engine_speed.value", "rpm"
    return "engine_speed", "rpm"


def truth(rec: Recording, fmt: str, path: Path, signals_toml: str) -> dict[str, Any]:
    """The ``*.truth.json`` content of a written recording.

    Parameters
    ----------
    rec : Recording
        The recording.
    fmt : {"can", "mcap", "table"}
        Format family.
    path : Path
        The recording file (only its name is stored).
    signals_toml : str
        The channel map text written beside it.
    """
    streams = []
    for st in (rec.can if fmt == "can" else rec.mcap if fmt == "mcap" else []):
        item: dict[str, Any] = {"name": st.name, "frames": len(st), "sent": st.times.sent,
                                "dropped": st.times.dropped}
        if st.frame_id is not None:
            item.update(frame_id=st.frame_id, frame_id_hex=f"0x{st.frame_id:X}",
                        is_extended=st.is_extended)
        item["signals"] = {q: {"signal": st.signals.get(q, q), "unit": _unit(st.units[q]),
                               "step": st.steps[q], "noise": rec.sensors.sigma(q)
                               / (1.0 if fmt != "can" and st.units[q] != "rpm" else
                                  unit_factor(st.units[q], q))} for q in st.values}
        streams.append(item)
    return _json_value({
        "format": fmt,
        "file": path.name,
        "name": rec.name,
        "config_source": rec.config.source if rec.config.source.startswith("preset:")
        else Path(rec.config.source).name,
        "description": rec.config.description,
        "duration": rec.duration,
        "seed": rec.seed,
        "start_time": rec.start.isoformat().replace("+00:00", "Z"),
        "start_ns": rec.start_ns,
        "driveline": driveline_truth(rec.config.driveline),
        "excitation": _excitation(rec),
        "sensors": rec.sensors.to_dict(),
        "telemetry_signals": {q: f"{a}.{b}" for q, (a, b) in TELEMETRY.items()},
        "streams": streams,
        "dbc": rec.dbc_path.name if fmt == "can" else None,
        "signals_toml": signals_toml,
    })
