"""``make_recording``: what a rig would record from a simulated driveline.

The driveline is simulated at a fine rate (:attr:`SensorSpec.fine_rate_hz`); each *stream*
(a CAN message, an MCAP topic group, the DAQ table) samples its quantities at its own send
times (:func:`~pipelines.synthetic.sensors.sample_times`: rate, jitter, drops), adds sensor
noise and quantises to the resolution of the quantity's DBC signal. The value of a sample
is the simulated signal at the sample's own (jittered) time — the sensor task runs late, not
only the bus — so every timestamp in every format is exact for its value.

Quantities (all from :func:`sim.simulate.simulate`'s frame)

================  ==========================================================  =========
quantity          meaning                                                     SI unit
================  ==========================================================  =========
``torque``        measured shaft torque, positive driving the machine          N·m
``load_torque``   machine load torque                                          N·m
``speed_in``      drive-side speed of the measured shaft (referred)            rad/s
``speed_out``     machine-side speed (referred)                                rad/s
``angle_in/out``  angles of those inertias (referred, continuous)              rad
``engine_speed``  drive inertia speed × its ratio n_e (the crankshaft)         rad/s
``pto_speed``     tractor's rear p.t.o. output shaft = drive side, ratio 1     rad/s
================  ==========================================================  =========
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pipelines.recordings.io.frames import FrameTable
from pipelines.synthetic.encode import encode_frames
from pipelines.synthetic.sensors import (
    SampleTimes,
    SensorSpec,
    add_noise,
    quantise,
    rng_for,
    sample_times,
)
from sim.config import DrivelineConfig
from sim.errors import ConfigError
from sim.simulate import simulate

__all__ = ["DEFAULT_DBC", "START_TIME", "Recording", "Stream", "make_recording"]

#: Absolute start time of every synthetic recording (no wall-clock time in any file).
START_TIME = datetime(2026, 6, 1, 8, 0, 0, tzinfo=UTC)
#: The shipped DBC of the synthetic recordings.
DEFAULT_DBC = Path(__file__).resolve().parents[2] / "data" / "dbc" / "ptoid_synthetic.dbc"

#: Rig telemetry: quantity -> (message, signal) in the synthetic DBC.
TELEMETRY: dict[str, tuple[str, str]] = {
    "torque": ("PtoTorque", "ShaftTorque"),
    "load_torque": ("PtoTorque", "LoadTorque"),
    "speed_in": ("PtoSpeed", "SpeedIn"),
    "speed_out": ("PtoSpeed", "SpeedOut"),
    "angle_in": ("PtoSpeed", "AngleIn"),     # not in ptoid_synthetic.dbc 1: MCAP/table only
    "angle_out": ("PtoSpeed", "AngleOut"),
}
#: Quantities the DBC must carry.
REQUIRED = ("torque", "speed_in", "speed_out", "engine_speed", "pto_speed")
#: J1939 quantities, found by PGN and SPN position: (quantity, PGN, start bit, length, rate
#: setting of SensorSpec or None for the DBC's cycle time).
J1939: tuple[tuple[str, int, int, int, str | None], ...] = (
    ("engine_speed", 61444, 24, 16, "engine_rate_hz"),   # EEC1, SPN 190, bytes 4-5
    ("pto_speed", 65091, 0, 16, "pto_rate_hz"),          # ISOBUS rear p.t.o. output shaft
    ("pto_speed", 65264, 8, 16, None),                   # J1939 PTO information, SPN 186
)
#: Fixed values of other signals, by (message, signal), where the DBC has them.
CONSTANTS: dict[tuple[str, str], float] = {
    ("PtoTorque", "TorqueSensorState"): 0.0,     # ok
    ("RearPTO", "RearPTOEngagement"): 1.0,       # engaged
    ("RearPTO", "RearPTOEconomyMode"): 0.0,      # off
    ("PTO", "PTOOilTemp"): 60.0,                 # degC
}
#: Set-speed signals: the driveline's nominal p.t.o. speed, rev/min.
SET_SPEEDS = {("RearPTO", "RearPTOSetPoint"), ("PTO", "PTOSetSpeed")}
#: Rolling counters 0-255, advanced per frame sent (a gap in the count is a dropped frame).
COUNTERS = {("PtoTorque", "TorqueCounter")}
#: The multiplexed rig status message: pages sent in turn at its cycle time each.
STATUS = "RigStatus"
#: Other bus traffic (ids not in the DBC): (arbitration id, rate Hz, payload).
BACKGROUND: tuple[tuple[int, float, bytes], ...] = (
    (0x0CF00300, 20.0, bytes([0xFF, 0x40, 0x19, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF])),  # EEC2
    (0x18FEF100, 10.0, bytes([0xFF, 0x00, 0x08, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF])),  # CCVS
    (0x18FEEE00, 1.0, bytes([0x80, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF])),   # ET1
)
#: Units known to the converter: name -> SI factor (value_SI = value · factor).
UNITS: dict[str, float] = {
    "rpm": math.pi / 30.0, "rev/min": math.pi / 30.0, "1/min": math.pi / 30.0,
    "rad/s": 1.0, "deg/s": math.pi / 180.0, "rad": 1.0, "deg": math.pi / 180.0,
    "N·m": 1.0, "Nm": 1.0, "N.m": 1.0, "N m": 1.0, "kN·m": 1e3, "kNm": 1e3,
}
SI_UNIT = {"torque": "N·m", "load_torque": "N·m", "speed_in": "rad/s", "speed_out": "rad/s",
           "angle_in": "rad", "angle_out": "rad", "engine_speed": "rad/s", "pto_speed": "rad/s"}


def unit_factor(unit: str | None, where: str) -> float:
    """SI factor of a DBC unit (cantools reads DBCs as cp1252: 'N·m' may come as 'NÂ·m')."""
    u = (unit or "").strip()
    try:
        u = u.encode("cp1252").decode("utf-8")
    except (UnicodeDecodeError, UnicodeEncodeError):
        pass
    if u not in UNITS:
        raise ConfigError(f"unit {unit!r} of {where} is not known to the synthetic recorder; "
                          f"known: {', '.join(UNITS)}")
    return UNITS[u]


@dataclass
class Stream:
    """One group of quantities sampled together (a CAN message, an MCAP topic group, a table).

    Attributes
    ----------
    name : str
        DBC message name, MCAP group or ``"table"``.
    times : SampleTimes
        Send times (ns from the start).
    values : dict
        Quantity -> recorded values (noise, quantisation) in ``units``.
    truth : dict
        Quantity -> noise-free simulated values at the same times, same unit (CAN angles
        wrapped like the values; not quantised).
    units : dict
        Quantity -> unit of ``values``.
    steps : dict
        Quantity -> quantisation step in ``units`` (0: none).
    signals : dict
        Quantity -> DBC signal name (CAN streams).
    frame_id : int or None
        Arbitration id on the bus (CAN streams).
    is_extended : bool
        29-bit id.
    data : ndarray or None
        Payloads, uint8 (n, length) (CAN streams).
    """

    name: str
    times: SampleTimes
    values: dict[str, np.ndarray] = field(default_factory=dict)
    truth: dict[str, np.ndarray] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    steps: dict[str, float] = field(default_factory=dict)
    signals: dict[str, str] = field(default_factory=dict)
    frame_id: int | None = None
    is_extended: bool = False
    data: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.times.time_ns.size)


@dataclass
class Recording:
    """A synthetic recording: the simulation, its CAN, MCAP and table streams.

    Attributes
    ----------
    name : str
        Recording name (the driveline's by default).
    config : DrivelineConfig
        The simulated driveline and excitation.
    duration : float
        Length, s.
    seed : int
        Seed of every random draw.
    sensors : SensorSpec
        Sensor and bus settings.
    dbc_path : Path
        The DBC the CAN frames are encoded with.
    simulation : DataFrame
        The simulation at ``sensors.fine_rate_hz`` (measured channels and drive speed).
    can : list of Stream
        One per CAN message (DBC messages first, then background traffic).
    mcap : list of Stream
        ``telemetry`` (rig channels, SI), ``engine`` and ``pto`` (rpm).
    table : DataFrame
        DAQ export: ``time`` (s) and the rig channels in SI at the telemetry rate (no
        jitter, no drops), plus ``engine_speed`` and ``pto_speed`` in rpm.
    start : datetime
        Absolute UTC time of t = 0.
    """

    name: str
    config: DrivelineConfig
    duration: float
    seed: int
    sensors: SensorSpec
    dbc_path: Path
    simulation: pd.DataFrame
    can: list[Stream]
    mcap: list[Stream]
    table: pd.DataFrame
    start: datetime = START_TIME

    @property
    def start_ns(self) -> int:
        """Start time, ns since the Unix epoch."""
        return int(round(self.start.timestamp())) * 1_000_000_000

    def stream(self, name: str) -> Stream:
        """The CAN stream of a message (or MCAP group) by name."""
        for s in (*self.can, *self.mcap):
            if s.name == name:
                return s
        raise KeyError(f"no stream {name!r}; have {[s.name for s in (*self.can, *self.mcap)]}")

    def frames(self) -> FrameTable:
        """Every CAN frame in bus order (time, then stream order), absolute ns."""
        ts = np.concatenate([s.times.time_ns for s in self.can])
        order = np.argsort(ts, kind="stable")
        n = ts.size
        ids = np.concatenate([np.full(len(s), s.frame_id, np.uint32) for s in self.can])
        ext = np.concatenate([np.full(len(s), s.is_extended) for s in self.can])
        data = np.zeros((n, 8), np.uint8)
        dlc = np.zeros(n, np.uint8)
        i = 0
        for s in self.can:
            assert s.data is not None
            m, w = s.data.shape
            data[i:i + m, :w] = s.data
            dlc[i:i + m] = w
            i += m
        z = np.zeros(n, bool)
        return FrameTable(self.start_ns + ts[order], np.zeros(n, np.int16), ids[order],
                          ext[order], z, z.copy(), z.copy(), dlc[order], data[order],
                          channels=("0",), absolute=True, source=self.name)


def _quantities(frame: pd.DataFrame, cfg: DrivelineConfig) -> dict[str, np.ndarray]:
    d = cfg.driveline
    drive = d.inertias[d.drive]
    q = {k: frame[k].to_numpy() for k in ("torque", "load_torque", "speed_in", "speed_out",
                                          "angle_in", "angle_out")}
    q["engine_speed"] = frame[f"speed_{drive.name}"].to_numpy() * drive.ratio
    q["pto_speed"] = frame["speed_in"].to_numpy().copy()
    shaft = d.shafts[d.measured_shaft].name
    q["engaged"] = frame[f"engaged_{shaft}"].to_numpy()
    q["slip_state"] = frame[f"slip_state_{shaft}"].to_numpy()
    return q


def _pgn(frame_id: int) -> int:
    pf = (frame_id >> 16) & 0xFF
    pgn = (frame_id >> 8) & 0x3FFFF
    return pgn & 0x3FF00 if pf < 240 else pgn


def _can_plan(db: Any, spec: SensorSpec) -> dict[str, tuple[dict[str, str], float]]:
    """Message name -> ({quantity: signal name}, rate in Hz) of the DBC."""
    plan: dict[str, tuple[dict[str, str], float]] = {}
    names = {m.name for m in db.messages}
    for q, (msg, sig) in TELEMETRY.items():
        if msg in names and sig in {s.name for s in db.get_message_by_name(msg).signals}:
            plan.setdefault(msg, ({}, spec.telemetry_rate_hz))[0][q] = sig
    for q, pgn, start, length, rate_key in J1939:
        for m in db.messages:
            if not (m.is_extended_frame and _pgn(m.frame_id) == pgn):
                continue
            for s in m.signals:
                if s.start == start and s.length == length:
                    rate = (getattr(spec, rate_key) if rate_key else
                            1000.0 / m.cycle_time if m.cycle_time else spec.pto_rate_hz)
                    plan.setdefault(m.name, ({}, rate))[0][q] = s.name
    missing = [q for q in REQUIRED if not any(q in p for p, _ in plan.values())]
    if missing:
        raise ConfigError(f"the DBC has no signal for {missing}: expected rig telemetry "
                          f"{TELEMETRY} and J1939 (PGN, start bit) "
                          f"{[(q, p, b) for q, p, b, _, _ in J1939]}")
    return plan


def _status(db: Any, rec_q: dict[str, np.ndarray], time: np.ndarray, duration: float,
            cfg: DrivelineConfig, spec: SensorSpec, seed: int) -> Stream | None:
    """The multiplexed rig status stream (state, temperatures, excitation frequency)."""
    try:
        m = db.get_message_by_name(STATUS)
    except KeyError:
        return None
    pages = sorted({i for s in m.signals for i in (s.multiplexer_ids or ())})
    rate = (1000.0 / m.cycle_time if m.cycle_time else 10.0) * len(pages)
    times = sample_times(duration, rate, rng_for(seed, f"bus:{STATUS}"),
                         jitter_s=spec.jitter_s, drop=spec.drop, phase_s=0.003)
    idx = np.clip(np.searchsorted(time, times.time_ns * 1e-9, side="right") - 1, 0, None)
    slipping = rec_q["slip_state"][idx] != 0
    has_overrun = cfg.driveline.shafts[cfg.driveline.measured_shaft].overrun is not None
    open_ = (rec_q["engaged"][idx] == 0) & has_overrun
    page = np.array(pages, dtype=np.float64)[times.index % len(pages)]
    freq = next((float(e.frequency) for e in cfg.excitation if hasattr(e, "frequency")), 0.0)
    values = {"StatusPage": page,
              "RigState": np.where(slipping, 3.0, np.where(open_, 2.0, 1.0)),
              "ClutchState": np.where(slipping, 2.0, np.where(open_, 0.0, 1.0)),
              "SupplyVoltage": np.full(len(page), 13.8), "BearingTemp": np.full(len(page), 45.0),
              "OilTemp": np.full(len(page), 60.0), "ExcitationFrequency": np.full(len(page), freq)}
    on_page = {s.name: s.multiplexer_ids for s in m.signals}
    values = {k: np.where(np.isin(page, on_page[k]), v, np.nan) if on_page.get(k) else v
              for k, v in values.items() if k in on_page}
    st = Stream(STATUS, times, frame_id=m.frame_id, is_extended=m.is_extended_frame)
    st.data = encode_frames(m, values, len(page))
    return st


class _Sampler:
    """Noise-free and noisy values of the quantities at arbitrary times."""

    def __init__(self, time: np.ndarray, quantities: dict[str, np.ndarray],
                 spec: SensorSpec, seed: int) -> None:
        self.time, self.q, self.spec, self.seed = time, quantities, spec, seed

    def __call__(self, quantity: str, t_ns: np.ndarray, key: str) -> tuple[np.ndarray, ...]:
        truth = np.interp(t_ns * 1e-9, self.time, self.q[quantity])
        noisy = add_noise(truth, self.spec.sigma(quantity),
                          rng_for(self.seed, f"noise:{key}:{quantity}"))
        return truth, noisy


def _wrap(v: np.ndarray, turn: float, signed: bool) -> np.ndarray:
    return (v + turn / 2) % turn - turn / 2 if signed else v % turn


def make_recording(config: DrivelineConfig, duration: float, *, seed: int = 0,
                   sensors: SensorSpec | None = None, dbc: str | Path | None = None,
                   name: str | None = None) -> Recording:
    """Simulate a driveline and record it the way a rig would.

    Parameters
    ----------
    config : DrivelineConfig
        Driveline and excitation (:func:`pipelines.config.load_config`).
    duration : float
        Recording length, s.
    seed : int
        Seed of the noise, jitter and drops (≥ 0).
    sensors : SensorSpec, optional
        Sensor and bus settings (default :class:`SensorSpec()`).
    dbc : path, optional
        DBC to encode with (default :data:`DEFAULT_DBC`).
    name : str, optional
        Recording name (default the driveline's).

    Returns
    -------
    Recording
    """
    import cantools

    spec = sensors if sensors is not None else SensorSpec()
    if not (math.isfinite(duration) and duration > 0):
        raise ConfigError(f"must be a positive number of s, found {duration}", field="duration")
    if seed < 0:
        raise ConfigError(f"must be ≥ 0, found {seed}", field="seed")
    dbc_path = Path(dbc) if dbc is not None else DEFAULT_DBC
    if not dbc_path.exists():
        raise FileNotFoundError(f"DBC of the synthetic recordings not found: {dbc_path}")
    db: Any = cantools.database.load_file(str(dbc_path))
    plan = _can_plan(db, spec)
    res = simulate(config.driveline, config.excitation, duration + 2.0 / spec.fine_rate_hz
                   + spec.jitter_s, rate=spec.fine_rate_hz)
    frame = res.frame
    quantities = _quantities(frame, config)
    sample = _Sampler(frame["time"].to_numpy(), quantities, spec, seed)

    can: list[Stream] = []
    nominal_rpm = config.driveline.speed * 30.0 / math.pi
    for k, (msg_name, (qs, rate)) in enumerate(plan.items()):
        m = db.get_message_by_name(msg_name)
        phase = (k * 37e-6) % (0.5 / rate)  # stagger the messages by whole µs
        times = sample_times(duration, rate, rng_for(seed, f"bus:{msg_name}"),
                             jitter_s=spec.jitter_s, drop=spec.drop, phase_s=phase)
        st = Stream(msg_name, times, frame_id=m.frame_id, is_extended=m.is_extended_frame)
        if msg_name in spec.source_addresses and m.is_extended_frame:
            st.frame_id = (m.frame_id & ~0xFF) | (int(spec.source_addresses[msg_name]) & 0xFF)
        for q, sig_name in qs.items():
            s = m.get_signal_by_name(sig_name)
            f = unit_factor(s.unit, f"{msg_name}.{sig_name}")
            truth, noisy = sample(q, times.time_ns, msg_name)
            truth, noisy = truth / f, noisy / f
            if q.startswith("angle"):
                turn, signed = 2 * math.pi / f, s.is_signed
                truth, noisy = _wrap(truth, turn, signed), _wrap(noisy, turn, signed)
            st.values[q] = quantise(noisy, s.scale, s.offset, s.minimum, s.maximum)
            st.truth[q], st.units[q], st.steps[q], st.signals[q] = truth, s.unit or "", \
                float(s.scale), sig_name
        extra: dict[str, np.ndarray] = {}
        for s in m.signals:
            key = (msg_name, s.name)
            if key in CONSTANTS:
                extra[s.name] = np.full(len(st), CONSTANTS[key])
            elif key in SET_SPEEDS:
                extra[s.name] = np.full(len(st), nominal_rpm)
            elif key in COUNTERS:
                extra[s.name] = (times.index % 256).astype(np.float64)
            elif key == ("RearPTO", "RearPTO1000Mode"):
                extra[s.name] = np.full(len(st), 1.0 if nominal_rpm > 770 else 0.0)
        st.data = encode_frames(m, {**{st.signals[q]: v for q, v in st.values.items()},
                                    **extra}, len(st))
        can.append(st)
    status = _status(db, quantities, frame["time"].to_numpy(), duration, config, spec, seed)
    if status is not None:
        can.append(status)
    if spec.background:
        for fid, rate, payload in BACKGROUND:
            times = sample_times(duration, rate, rng_for(seed, f"bus:{fid:08X}"),
                                 jitter_s=spec.jitter_s, drop=spec.drop)
            data = np.tile(np.frombuffer(payload, np.uint8), (len(times.time_ns), 1))
            can.append(Stream(f"0x{fid:08X}", times, frame_id=fid, is_extended=True, data=data))

    # the DBC resolution of each quantity, in SI (for MCAP and the table)
    si_step: dict[str, float] = {}
    for st in can:
        for q, sig in st.signals.items():
            s = db.get_message_by_name(st.name).get_signal_by_name(sig)
            si_step[q] = float(s.scale) * unit_factor(s.unit, f"{st.name}.{sig}")
    for q, other in (("angle_in", "angle_out"), ("angle_out", "angle_in")):
        si_step.setdefault(q, si_step.get(other, 0.0))

    def si_stream(name: str, qs: list[str], times: SampleTimes, rpm: bool) -> Stream:
        st = Stream(name, times)
        for q in qs:
            truth, noisy = sample(q, times.time_ns, name)
            f = math.pi / 30.0 if rpm else 1.0
            step = si_step[q] / f if spec.quantise else 0.0
            st.values[q] = quantise(noisy / f, step) if step else noisy / f
            st.truth[q], st.steps[q] = truth / f, step
            st.units[q] = "rpm" if rpm else SI_UNIT[q]
        return st

    tele = [q for q in TELEMETRY]
    mcap = [
        si_stream("telemetry", tele, sample_times(duration, spec.telemetry_rate_hz,
                  rng_for(seed, "mcap:telemetry"), jitter_s=spec.jitter_s, drop=spec.drop),
                  False),
        si_stream("engine", ["engine_speed"], sample_times(duration, spec.engine_rate_hz,
                  rng_for(seed, "mcap:engine"), jitter_s=spec.jitter_s, drop=spec.drop), True),
        si_stream("pto", ["pto_speed"], sample_times(duration, spec.pto_rate_hz,
                  rng_for(seed, "mcap:pto"), jitter_s=spec.jitter_s, drop=spec.drop), True),
    ]
    grid = sample_times(duration, spec.telemetry_rate_hz, rng_for(seed, "table"))
    t_tab = si_stream("table", tele, grid, False)
    r_tab = si_stream("table", ["engine_speed", "pto_speed"], grid, True)
    table = pd.DataFrame({"time": grid.time_ns * 1e-9, **t_tab.values, **r_tab.values})
    keep = ["time", "torque", "load_torque", "speed_in", "speed_out", "angle_in", "angle_out",
            "drive_torque", f"speed_{config.driveline.inertias[config.driveline.drive].name}"]
    return Recording(name or config.name, config, float(duration), int(seed), spec, dbc_path,
                     frame[list(dict.fromkeys(keep))].copy(), can, mcap, table)
