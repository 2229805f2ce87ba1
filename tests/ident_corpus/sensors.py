"""The corpus's own sensor chain and file writers (no ptoid writer or sensor model is used).

What a field set-up on a tractor's J1939 bus records, frame by frame:

* **EEC1** (PGN 0xF004, from the engine, SA 0x00) at 100 or 200 Hz: engine speed SPN 190
  (bytes 4-5, 0.125 rpm/bit, Intel) = p.t.o. speed × 3.52, sampled at the message instant;
  actual engine percent torque SPN 513 (byte 3, 1 %/bit, offset −125) from the governed
  engine torque and a reference torque of 700 N·m (not mapped by the channel maps).
* **Machine-side speed**, either a 60-tooth wheel on the machine input shaft (tooth instants
  solved from the integrated machine angle, tooth spacing errors of 1e-4 pitch RMS, edge
  jitter, a 2 MHz capture timer; speed = nominal pitch / tooth period, valid at the tooth
  instant, i.e. the mean speed over the last tooth) sent per tooth (irregular instants) or
  latest-value at a fixed 500 Hz (Proprietary B PGN 0xFF11, SA 0xA3, 0.02 rpm/bit), or the
  ISOBUS rear p.t.o. output shaft speed (PGN 0xFE43, SA 0xF0, 0.125 rpm/bit) at 50-100 Hz.
* **Torque telemetry** (Proprietary B PGN 0xFF10, SA 0xA2) at 500 or 1000 Hz: shaft torque
  and load torque, 0.2 N·m/bit, each with its own zero offset (±1-3 % of the record's span
  of that signal) and ONE common gain error (±0.1-0.5 %, the same factor on both
  transducers, e.g. one calibration of the DAQ's excitation: a shunt-calibrated class-0.5
  telemetry: ±0.5 % limits, which ``ident.fit``'s default torque calibration uncertainty
  reads as a rectangular distribution, 0.5 %/√3 = 0.29 % standard). The truth stays the
  physical values: the gain error scales every torque-derived parameter (k, c, T_s, k1, I1,
  I2) by the gain, so a fit can be no closer to the truth than |gain − 1| on those; f_n and
  angles are not affected.
* every channel carries stationary AR(1) noise (ρ 0.5-0.9), values are quantised to the DBC
  resolution; the torque messages leave the DAQ 1-5 ms later or earlier than the speed
  messages (a constant skew per case); each frame reaches the logger after a random bus
  delay (exponential, mean 60 µs) plus a logger time-stamp noise of 3 µs; 0.1-1 % of the
  frames are dropped at random, and long records lose everything in a few 0.05-2 s logger
  gaps; background J1939 traffic (EEC2, CCVS, ET1) not in the DBC is on the bus.

Files are written with python-can's ``BLFWriter``, ``ASCWriter`` and ``CanutilsLogWriter``
(candump ``.log``) and with the ``mcap`` package's ``Writer`` (JSON messages, as a gateway
logger that stores the decoded signals would: same resolution, same timing). ASCWriter
stamps its header with the wall clock; the two header date lines are rewritten from the
recording's start time so that the corpus is reproducible bit for bit.
"""

from __future__ import annotations

import datetime as dt
import json
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import can
import numpy as np
from scipy.signal import lfilter

RPM = 60.0 / (2.0 * math.pi)
ENGINE_RATIO = 3.52
ENGINE_REF_TORQUE = 700.0  # N·m at the crankshaft (EC1 SPN 544 of this engine)
TEETH = 60
TIMER_S = 0.5e-6

SA_ENGINE, SA_TECU, SA_TORQUE, SA_WHEEL = 0x00, 0xF0, 0xA2, 0xA3
ID_EEC1 = 0x0CF00400 | SA_ENGINE
ID_REAR_PTO = 0x0CFE4300 | SA_TECU
ID_TORQUE = 0x0CFF1000 | SA_TORQUE
ID_WHEEL = 0x0CFF1100 | SA_WHEEL
BACKGROUND = ((0x0CF00300, 20.0), (0x18FEF100, 10.0), (0x18FEEE00, 1.0))

TORQUE_STEP = 0.2
WHEEL_STEP = 0.02
J1939_SPEED_STEP = 0.125


def ar1(rng: np.random.Generator, n: int, sigma: float, rho: float) -> np.ndarray:
    """Stationary AR(1) noise of standard deviation ``sigma`` and lag-1 correlation ``rho``."""
    e = rng.standard_normal(n) * sigma * math.sqrt(1.0 - rho * rho)
    e[0] = rng.standard_normal() * sigma
    return lfilter([1.0], [1.0, -rho], e)


@dataclass
class Stream:
    """Frames of one message: logged times (s, Unix), ids, payloads (n, 8), bus index."""

    name: str
    time: np.ndarray
    arbitration_id: int
    data: np.ndarray
    bus: int = 0

    def __len__(self) -> int:
        return int(self.time.size)


def _u16(data: np.ndarray, byte: int, raw: np.ndarray) -> None:
    raw = np.asarray(raw, dtype=np.int64) & 0xFFFF
    data[:, byte] = raw & 0xFF
    data[:, byte + 1] = raw >> 8


def _uniform_instants(rng: np.random.Generator, t0: float, t1: float, rate: float
                      ) -> np.ndarray:
    return t0 + rng.uniform(0.0, 1.0 / rate) + np.arange(int((t1 - t0) * rate) - 1) / rate


@dataclass
class SensorSetup:
    """Every sensor error of one case (drawn by :func:`draw_setup`)."""

    gain: float
    offset_shaft_frac: float
    offset_load_frac: float
    skew_s: float
    latency_speed_s: float
    latency_torque_s: float
    rho: dict
    sigma: dict
    drop: float
    jitter_mean_s: float
    stamp_noise_s: float
    gaps: list

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def draw_setup(rng: np.random.Generator, duration: float, n_gaps: int) -> SensorSetup:
    sign = lambda: 1.0 if rng.random() < 0.5 else -1.0  # noqa: E731
    skew = sign() * rng.uniform(1e-3, 5e-3)
    base = rng.uniform(0.2e-3, 0.6e-3)
    lat_s, lat_t = (base, base + skew) if skew >= 0 else (base - skew, base)
    chans = ("shaft", "load", "eec1", "isobus", "edge")
    rho = {c: float(rng.uniform(0.5, 0.9)) for c in chans}
    sigma = {"shaft": float(rng.uniform(1.0, 3.0)), "load": float(rng.uniform(1.0, 3.0)),
             "eec1": float(rng.uniform(0.2, 0.5)), "isobus": float(rng.uniform(0.05, 0.15)),
             "edge": float(rng.uniform(0.15e-6, 0.4e-6))}
    sigma_units = {"shaft": "N·m", "load": "N·m", "eec1": "rpm (engine)", "isobus": "rpm",
                   "edge": "s (tooth edge time)"}
    gaps = []
    for _ in range(n_gaps):
        d = float(math.exp(rng.uniform(math.log(0.05), math.log(2.0))))
        a = float(rng.uniform(0.1, 0.9) * duration)
        gaps.append((a, d))
    gaps.sort()
    s = SensorSetup(gain=1.0 + sign() * rng.uniform(0.001, 0.005),
                    offset_shaft_frac=sign() * rng.uniform(0.01, 0.03),
                    offset_load_frac=sign() * rng.uniform(0.01, 0.03),
                    skew_s=skew, latency_speed_s=lat_s, latency_torque_s=lat_t, rho=rho,
                    sigma=sigma, drop=float(rng.uniform(0.001, 0.01)), jitter_mean_s=60e-6,
                    stamp_noise_s=3e-6, gaps=gaps)
    s.sigma_units = sigma_units  # type: ignore[attr-defined]
    return s


@dataclass
class TruthSignals:
    """The physical signals the sensors see (record time, s; SI, p.t.o.-referred)."""

    shaft_torque: Callable[[np.ndarray], np.ndarray]
    load_torque: Callable[[np.ndarray], np.ndarray]
    omega_in: Callable[[np.ndarray], np.ndarray]
    omega_out: Callable[[np.ndarray], np.ndarray]
    #: (θ2 − ω̄·t, ω2) of the machine shaft
    machine_angle: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
    engine_torque: Callable[[np.ndarray], np.ndarray]
    omega_mean: float


def tooth_instants(truth: TruthSignals, rng: np.random.Generator, t0: float, t1: float
                   ) -> np.ndarray:
    """True instants (s) at which the (imperfect) teeth pass the pickup in [t0, t1]."""
    pitch = 2.0 * math.pi / TEETH
    errors = rng.standard_normal(TEETH) * 1e-4 * pitch
    errors -= errors.mean()
    om = truth.omega_mean
    p0, _ = truth.machine_angle(np.array([t0, t1]))
    th0 = om * t0 + float(p0[0])
    th1 = om * t1 + float(p0[1])
    k = np.arange(int((th1 - th0) / pitch) - 1)
    target = th0 + rng.uniform(0.0, pitch) + k * pitch + errors[k % TEETH]
    # start from the inverse of the angle on a 1 ms grid (θ2 is monotone), then Newton
    tg = np.linspace(t0, t1, int((t1 - t0) * 1000) + 2)
    pg, _ = truth.machine_angle(tg)
    t = np.interp(target, om * tg + pg, tg)
    for _ in range(8):
        ph, w = truth.machine_angle(t)
        res = om * t + ph - target
        if np.max(np.abs(res)) < 1e-10:  # rad (about 2e-12 s)
            break
        t = t - res / w
    assert np.max(np.abs(res)) < 1e-10, "tooth instants did not converge"
    return t[t <= t1]


def make_streams(truth: TruthSignals, rng: np.random.Generator, setup: SensorSetup, *,
                 t_start: float, duration: float, start_unix: float, eec1_hz: float,
                 machine: str, machine_hz: float, torque_hz: float, bus2: bool
                 ) -> tuple[list[Stream], dict]:
    """Every stream's frames (logger times, payloads); also per-stream counts."""
    t_end = t_start + duration
    streams: list[Stream] = []
    lat_s, lat_t = setup.latency_speed_s, setup.latency_torque_s

    def logged(t_send: np.ndarray) -> np.ndarray:
        d = rng.exponential(setup.jitter_mean_s, t_send.size).clip(max=1e-3)
        d += rng.standard_normal(t_send.size) * setup.stamp_noise_s
        return start_unix + (t_send - t_start) + np.abs(d)

    # --- EEC1 -------------------------------------------------------------------------
    ti = _uniform_instants(rng, t_start, t_end, eec1_hz)
    rpm = truth.omega_in(ti) * RPM * ENGINE_RATIO + ar1(rng, ti.size, setup.sigma["eec1"],
                                                         setup.rho["eec1"])
    data = np.full((ti.size, 8), 0xFF, dtype=np.uint8)
    pct = truth.engine_torque(ti) / ENGINE_RATIO / ENGINE_REF_TORQUE * 100.0
    data[:, 0] = 0xF0  # torque mode 0 (low-idle governor / no request), spare bits set
    data[:, 1] = np.clip(np.round(pct + 2.0 + 125.0), 0, 250).astype(np.uint8)
    data[:, 2] = np.clip(np.round(pct + 125.0), 0, 250).astype(np.uint8)
    _u16(data, 3, np.clip(np.round(rpm / J1939_SPEED_STEP), 0, 0xFAFF))
    data[:, 5] = SA_ENGINE
    data[:, 7] = data[:, 1]
    streams.append(Stream("EEC1", logged(ti + lat_s), ID_EEC1, data))

    # --- machine-side speed -------------------------------------------------------------
    if machine == "isobus":
        ti = _uniform_instants(rng, t_start, t_end, machine_hz)
        rpm = truth.omega_out(ti) * RPM + ar1(rng, ti.size, setup.sigma["isobus"],
                                             setup.rho["isobus"])
        data = np.full((ti.size, 8), 0xFF, dtype=np.uint8)
        _u16(data, 0, np.clip(np.round(rpm / J1939_SPEED_STEP), 0, 0xFAFF))
        _u16(data, 2, np.full(ti.size, int(round(540.0 / J1939_SPEED_STEP))))
        data[:, 4] = (0b01 << 6) | (0b00 << 4) | (0b00 << 2) | 0b11  # engaged, 540, eco off
        streams.append(Stream("PTO_RearShaft", logged(ti + lat_s), ID_REAR_PTO, data))
    else:
        edges = tooth_instants(truth, rng, t_start - 0.01, t_end)
        meas = edges + ar1(rng, edges.size, setup.sigma["edge"], setup.rho["edge"])
        meas = np.round(meas / TIMER_S) * TIMER_S
        period = np.diff(meas)
        at = meas[1:]
        rpm = (2.0 * math.pi / TEETH) / period * RPM
        raw_speed = np.clip(np.round(rpm / WHEEL_STEP), 0, 0xFAFF).astype(np.int64)
        raw_period = np.clip(np.round(period / TIMER_S), 0, 0xFAFF).astype(np.int64)
        idx = np.arange(at.size) % TEETH
        if machine == "tooth":
            sel = np.nonzero((at >= t_start) & (at < t_end))[0]
            send = at[sel]
        else:  # latest value at a fixed 500 Hz
            send = _uniform_instants(rng, t_start, t_end, 500.0)
            sel = np.searchsorted(at, send, side="right") - 1
            ok = sel >= 0
            send, sel = send[ok], sel[ok]
        data = np.full((sel.size, 8), 0xFF, dtype=np.uint8)
        _u16(data, 0, raw_speed[sel])
        _u16(data, 2, raw_period[sel])
        data[:, 4] = idx[sel]
        data[:, 5] = np.arange(sel.size) % 251
        streams.append(Stream("MachineSpeed", logged(send + 40e-6 + lat_s), ID_WHEEL, data))

    # --- torque telemetry -------------------------------------------------------------
    ti = _uniform_instants(rng, t_start, t_end, torque_hz)
    shaft = truth.shaft_torque(ti)
    load = truth.load_torque(ti)
    off_s = setup.offset_shaft_frac * float(np.ptp(shaft))
    off_l = setup.offset_load_frac * float(np.ptp(load))
    ms = setup.gain * shaft + off_s + ar1(rng, ti.size, setup.sigma["shaft"],
                                          setup.rho["shaft"])
    ml = setup.gain * load + off_l + ar1(rng, ti.size, setup.sigma["load"], setup.rho["load"])
    data = np.full((ti.size, 8), 0xFF, dtype=np.uint8)
    for v in (ms, ml):
        assert np.max(np.abs(v)) < 32767 * TORQUE_STEP, "torque beyond the DBC range"
    _u16(data, 0, np.round(ms / TORQUE_STEP))
    _u16(data, 2, np.round(ml / TORQUE_STEP))
    data[:, 4] = np.arange(ti.size) % 256
    data[:, 5] = 0xF0  # status 0 (ok), upper nibble not used
    streams.append(Stream("TorqueTelemetry", logged(ti + lat_t), ID_TORQUE, data,
                          bus=1 if bus2 else 0))

    # --- background traffic -------------------------------------------------------------
    for fid, rate in BACKGROUND:
        ti = _uniform_instants(rng, t_start, t_end, rate)
        data = np.tile(rng.integers(0, 251, 8).astype(np.uint8), (ti.size, 1))
        data[:, 7] = np.arange(ti.size) % 16
        streams.append(Stream(f"0x{fid:08X}", logged(ti), fid, data))

    # --- losses -------------------------------------------------------------------------
    counts = {}
    out = []
    for s in streams:
        keep = rng.random(len(s)) >= setup.drop
        for a, d in setup.gaps:
            ga = start_unix + a
            keep &= ~((s.time >= ga) & (s.time < ga + d))
        counts[s.name] = {"sent": len(s), "logged": int(keep.sum()),
                          "id": f"0x{s.arbitration_id:08X}", "bus": s.bus}
        out.append(Stream(s.name, s.time[keep], s.arbitration_id, s.data[keep], s.bus))
    return out, {"streams": counts, "torque_offsets_Nm": {"shaft": off_s, "load": off_l}}


# ------------------------------------------------------------------------------------------
# writers
# ------------------------------------------------------------------------------------------
def merged(streams: list[Stream]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    t = np.concatenate([s.time for s in streams])
    ids = np.concatenate([np.full(len(s), s.arbitration_id, dtype=np.int64) for s in streams])
    bus = np.concatenate([np.full(len(s), s.bus, dtype=np.int64) for s in streams])
    data = np.concatenate([s.data for s in streams])
    order = np.argsort(t, kind="stable")
    return t[order], ids[order], bus[order], data[order]


def _messages(streams: list[Stream], channel: Callable[[int], object]):
    t, ids, bus, data = merged(streams)
    for i in range(t.size):
        yield can.Message(timestamp=float(t[i]), arbitration_id=int(ids[i]),
                          is_extended_id=True, data=data[i].tobytes(),
                          channel=channel(int(bus[i])), is_rx=True)


def write_can(path: Path, streams: list[Stream], fmt: str) -> int:
    """Write a BLF, ASC or candump file with python-can's writers; returns the frame count."""
    n = 0
    if fmt == "blf":
        with can.BLFWriter(str(path)) as w:
            for m in _messages(streams, lambda b: b):
                w.on_message_received(m)
                n += 1
    elif fmt == "asc":
        with can.ASCWriter(str(path)) as w:
            for m in _messages(streams, lambda b: b):
                w.on_message_received(m)
                n += 1
        _fix_asc_header(path, float(min(s.time[0] for s in streams if len(s))))
    elif fmt == "log":
        with can.CanutilsLogWriter(str(path)) as w:
            for m in _messages(streams, lambda b: f"can{b}"):
                w.on_message_received(m)
                n += 1
    else:
        raise ValueError(fmt)
    return n


def _fix_asc_header(path: Path, start_unix: float) -> None:
    """Replace the wall-clock ``date`` line and the local-time trigger-block date (both
    written by ASCWriter) by the recording's start, formatted as the logging PC (on UTC)
    would."""
    d = dt.datetime.fromtimestamp(start_unix, tz=dt.UTC)
    stamp = d.strftime(f"%a %b %d %H:%M:%S.{d.microsecond // 1000:03d} %Y")
    text = path.read_text()
    text = re.sub(r"^date .*$", f"date {stamp}", text, count=1, flags=re.M)
    text = re.sub(r"^Begin Triggerblock .*$", f"Begin Triggerblock {stamp}", text, count=1,
                  flags=re.M)
    path.write_text(text)


def write_mcap(path: Path, streams: list[Stream], block: int = 50) -> int:
    """A gateway logger's MCAP: decoded signals as JSON (speeds one message per frame with
    the sample's ``t0_ns``; torques in blocks of ``block`` samples with ``t_ns`` offsets),
    ``log_time`` = when the logger stored the message (a block after its last sample)."""
    from mcap.writer import CompressionType, Writer

    by = {s.name: s for s in streams}
    msgs: list[tuple[int, str, dict]] = []

    def ns(x: float) -> int:
        return int(round(x * 1e9))

    s = by["EEC1"]
    raw = s.data[:, 3].astype(np.int64) | (s.data[:, 4].astype(np.int64) << 8)
    pct = s.data[:, 2].astype(np.int64) - 125
    for t, r, p in zip(s.time.tolist(), raw.tolist(), pct.tolist(), strict=True):
        msgs.append((ns(t), "/j1939/eec1", {"t0_ns": ns(t), "engine_speed_rpm": r * 0.125,
                                            "actual_engine_torque_pct": p}))
    if "PTO_RearShaft" in by:
        s = by["PTO_RearShaft"]
        raw = s.data[:, 0].astype(np.int64) | (s.data[:, 1].astype(np.int64) << 8)
        for t, r in zip(s.time.tolist(), raw.tolist(), strict=True):
            msgs.append((ns(t), "/isobus/rear_pto", {"t0_ns": ns(t), "speed_rpm": r * 0.125}))
    if "MachineSpeed" in by:
        s = by["MachineSpeed"]
        raw = s.data[:, 0].astype(np.int64) | (s.data[:, 1].astype(np.int64) << 8)
        for t, r in zip(s.time.tolist(), raw.tolist(), strict=True):
            msgs.append((ns(t), "/machine/wheel_speed",
                         {"t0_ns": ns(t), "speed_rpm": round(r * WHEEL_STEP, 2)}))
    s = by["TorqueTelemetry"]
    sh = (s.data[:, 0].astype(np.int64) | (s.data[:, 1].astype(np.int64) << 8)).astype(np.uint16)
    lo = (s.data[:, 2].astype(np.int64) | (s.data[:, 3].astype(np.int64) << 8)).astype(np.uint16)
    sh = sh.view(np.int16).astype(np.int64)
    lo = lo.view(np.int16).astype(np.int64)
    tn = np.round(s.time * 1e9).astype(np.int64)
    for a in range(0, tn.size, block):
        tb = tn[a:a + block]
        t0 = int(tb[0])
        msg = {"t0_ns": t0, "t_ns": (tb - t0).tolist(),
               "shaft_torque": [round(v * TORQUE_STEP, 1) for v in sh[a:a + block].tolist()],
               "load_torque": [round(v * TORQUE_STEP, 1) for v in lo[a:a + block].tolist()],
               "unit": "N·m"}
        msgs.append((int(tb[-1]) + 200_000, "/daq/torque", msg))
    msgs.sort(key=lambda m: m[0])
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="", library="ident-corpus")
        chans: dict[str, int] = {}
        for log, topic, msg in msgs:
            if topic not in chans:
                props = {k: {"type": "array" if isinstance(v, list) else
                             ("string" if isinstance(v, str) else "number")}
                         for k, v in msg.items()}
                sid = w.register_schema(topic.strip("/").replace("/", "."), "jsonschema",
                                        json.dumps({"type": "object",
                                                    "properties": props}).encode())
                chans[topic] = w.register_channel(topic, "json", sid)
            w.add_message(chans[topic], log_time=log, publish_time=log,
                          data=json.dumps(msg).encode())
        w.finish()
    return len(msgs)
