"""Live monitoring of a p.t.o. driveline from CAN frames: modal estimate, fatigue, alarms.

:class:`Monitor` takes CAN frames in small batches (a list of python-can ``Message`` objects
from a bus, or a :class:`~pipelines.recordings.io.frames.FrameTable` chunk of a file),
decodes them with the vectorised :class:`~pipelines.recordings.io.can.dbc.CanDecoder`,
converts the mapped channels to SI and puts them, chunk by chunk, onto the ingest grid
(:class:`~pipelines.recordings.stream_resample.StreamResampler`). On the grid it keeps, in
bounded memory:

* the rolling natural frequency and damping ratio of the last ``window`` seconds
  (:class:`~ident.streaming_spectrum.SlidingSpectrum` on the twist rate ω_in − ω_out, or the
  torque when a speed is not mapped);
* the streaming rainflow count of the torque (:class:`~ident.fatigue.RainflowCounter`, ASTM,
  half residue, ``nan_policy="split"``: gaps split the history) with damage-equivalent loads
  and, given an S-N curve, Miner damage;
* alarms (:class:`AlarmDetector`): torque above a limit, overrun and slip events.

The fatigue signal
    The counter sees exactly the samples ``ptoid ingest`` puts in the ``torque`` column: the
    decoded torque source × its SI factor, linearly interpolated onto the grid
    ``t_start + round(k·1e9/rate)`` ns, where ``t_start`` is the first sample of any mapped
    channel and ``rate`` the map's ``[resample] rate_hz``; NaN before the first torque
    sample, after its last, and across gaps longer than ``max_gap`` (the map's
    ``max_gap_s``, else 3 source intervals, at least 3 grid intervals). The final counts of
    :func:`monitor_recording` therefore equal ``ptoid fatigue RECORDING --signals MAP
    --nan split`` (the default ``--nan raise`` refuses the NaN at the record's ends). The
    equality needs what the batch path does and the streaming path cannot: no anti-alias
    filter (the torque source not faster than 1.25 × ``rate_hz``), increasing torque times,
    and a source interval known from the first samples (give ``max_gap_s`` to be sure);
    :attr:`MonitorResult.warnings` says when one of these does not hold.

Memory is bounded except for the cycle records of the counter (about 60 bytes per closed
cycle, the price of counts that equal the batch counts exactly) and the alarm log, which
keeps the newest :data:`MAX_EVENTS` events (the counts per kind are complete).
"""

from __future__ import annotations

import collections
import json
import math
import os
import sys
import threading
import time as _time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from ident import fatigue as F
from ident.errors import IdentificationError
from ident.signal_table import SignalTableError
from ident.streaming_spectrum import SlidingSpectrum
from pipelines.recordings.io.can.dbc import CanDecoder
from pipelines.recordings.io.frames import MAX_PAYLOAD, FrameTable
from pipelines.recordings.signals import SignalMap, load_signal_map
from pipelines.recordings.stream_resample import StreamResampler
from sim.errors import ConfigError, PtoidError

#: newest alarm events kept in the log (counts per kind are complete)
MAX_EVENTS = 1000
#: default longest interpolated gap, in median source intervals (as the ingest step)
GAP_INTERVALS = 3.0
#: source intervals used to estimate a channel's median interval before the grid starts
RATE_PROBE = 64
#: Wöhler exponents of the reported damage-equivalent loads
DEL_EXPONENTS = (3.0, 5.0, 8.0)
#: python-can's default ``udp_multicast`` group (IPv6), the channel when none is given
UDP_GROUP = "ff15:7079:7468:6f6e:6465:6d6f:6d63:6173"
#: python-can's IPv4 ``udp_multicast`` group, for hosts without IPv6 multicast
UDP_GROUP_IPV4 = "239.74.163.2"


class DeadBusError(PtoidError):
    """No frames arrived on the bus for longer than the allowed silence."""


@dataclass(frozen=True)
class MonitorSettings:
    """Settings of a :class:`Monitor`.

    Attributes
    ----------
    window : float
        Length of the sliding spectral window, s.
    every : float
        Interval of the periodic estimates (recording time), s.
    limit_torque : float or None
        Torque alarm: |torque| above this, N·m (None: no torque alarm).
    zero_torque : float
        |torque| below this counts as "no torque" for the overrun test, N·m.
    divergence : float
        Speed difference that counts as diverging speeds, rad/s.
    plateau_rate : float
        |dT/dt| below this counts as a torque plateau (slip test), N·m/s; the rate is the
        torque change over ``rate_span`` (which averages out the sensor noise).
    rate_span : float
        Span of the torque-rate difference, s.
    min_event : float
        Shortest condition that raises an overrun or slip event, s (torque events: any).
    resolution : float or None
        Welch resolution of the sliding spectrum, Hz (default 2.5/window).
    fmin, fmax : float or None
        Band searched for the mode, Hz.
    hysteresis : float or None
        Hysteresis gate of the rainflow count, N·m; ``None`` (default): the torque's own
        noise gate (:func:`ident.fatigue.noise_gate`), measured on the first
        ``gate_window`` seconds of the grid (exactly, however the stream arrives) before
        counting starts (the samples are held, then counted); 0 counts every reversal.
    gate_window : float
        Recording time the noise gate is measured on, s (a record shorter than it is
        measured whole, as ``ptoid fatigue`` does).
    """

    window: float = 10.0
    every: float = 1.0
    limit_torque: float | None = None
    zero_torque: float = 30.0
    divergence: float = 0.5
    plateau_rate: float = 1000.0
    rate_span: float = 0.02
    min_event: float = 0.01
    resolution: float | None = None
    fmin: float = 0.3
    fmax: float | None = None
    hysteresis: float | None = None
    gate_window: float = 10.0

    def __post_init__(self) -> None:
        for name in ("window", "every", "zero_torque", "divergence", "plateau_rate",
                     "rate_span", "min_event", "gate_window"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"must be a finite number > 0; got {v!r}", field=name)
        if self.limit_torque is not None and not self.limit_torque > 0:
            raise ConfigError(f"must be > 0 N·m; got {self.limit_torque!r}",
                              field="limit_torque")
        if self.hysteresis is not None and not (math.isfinite(self.hysteresis)
                                                and self.hysteresis >= 0):
            raise ConfigError(f"must be a number ≥ 0 N·m; got {self.hysteresis!r}",
                              field="hysteresis")


@dataclass
class AlarmEvent:
    """One alarm: its kind, when it started and ended (s from the record start) and its
    worst value (torque N·m for ``torque_limit``, speed difference rad/s otherwise)."""

    kind: str
    start_s: float
    end_s: float | None
    peak: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {"kind": self.kind, "start_s": self.start_s, "end_s": self.end_s,
                "peak": self.peak}


class _RunDetector:
    """Runs of a boolean condition over a chunked uniform series (state kept across chunks)."""

    def __init__(self, kind: str, min_samples: int, signed_peak: bool = False) -> None:
        self.kind = kind
        self.min_samples = max(1, int(min_samples))
        self.signed_peak = signed_peak
        self._run = 0
        self._start = 0
        self._peak = 0.0
        self._open: AlarmEvent | None = None

    def feed(self, start: int, cond: np.ndarray, value: np.ndarray, dt: float,
             log: Callable[[AlarmEvent], None]) -> None:
        """Test grid samples ``start … start + len(cond) − 1``; Python runs once per run of
        the condition, not per sample."""
        n = cond.size
        if n == 0:
            return
        d = np.diff(np.concatenate(([0], cond.astype(np.int8), [0])))
        starts = np.flatnonzero(d == 1)
        ends = np.flatnonzero(d == -1)
        if self._run and (starts.size == 0 or starts[0] != 0):
            self.close(start, dt)  # the previous run ended with the last chunk
        for s0, e0 in zip(starts.tolist(), ends.tolist(), strict=True):
            if s0 == 0 and self._run:
                run_start = self._start
            else:
                run_start = start + s0
                self._peak = 0.0
            seg = value[s0:e0]
            k = int(np.argmax(np.abs(seg)))
            if abs(seg[k]) > abs(self._peak):
                self._peak = float(seg[k])
            length = start + e0 - run_start
            if length >= self.min_samples and self._open is None:
                self._open = AlarmEvent(self.kind, run_start * dt, None, self._peak)
                log(self._open)
            if self._open is not None:
                self._open.peak = self._peak
            if e0 < n:
                self.close(start + e0, dt)
            else:
                self._run = length
                self._start = run_start

    def close(self, end: int, dt: float) -> None:
        if self._open is not None:
            self._open.end_s = end * dt
        self._open = None
        self._run = 0


class AlarmDetector:
    """Torque-limit, overrun and slip events on the grid samples.

    Definitions (``T`` shaft torque, N·m; ``Δω = ω_in − ω_out`` drive minus machine speed,
    rad/s, both referred to the p.t.o. shaft):

    * ``torque_limit``: ``|T| > limit_torque`` (any duration);
    * ``overrun``: ``|T| < zero_torque`` and ``−Δω > divergence`` for at least ``min_event``
      — the machine runs ahead of the tractor with the driveline unloaded (an overrun clutch
      freewheeling, or a driveline in its backlash);
    * ``slip``: ``|T| ≥ zero_torque``, ``|Δω| > divergence`` and ``|dT/dt| < plateau_rate``
      for at least ``min_event`` — the speeds diverge while the torque stays on a plateau.
      An elastic shaft twisting fast changes its torque fast (dT/dt ≈ k·Δω, thousands of
      N·m/s for a p.t.o. shaft), a slipping clutch holds its slip torque. ``dT/dt`` is
      ``(T[k] − T[k − m])/(m·dt)`` with ``m·dt = rate_span``.

    Speed tests are skipped when a speed is not mapped.
    """

    def __init__(self, settings: MonitorSettings, rate: float) -> None:
        self.settings = settings
        self.dt = 1.0 / rate
        n = int(round(settings.min_event * rate))
        self._torque = _RunDetector("torque_limit", 1)
        self._overrun = _RunDetector("overrun", n)
        self._slip = _RunDetector("slip", n)
        self.counts: dict[str, int] = {"torque_limit": 0, "overrun": 0, "slip": 0}
        self._span = max(1, int(round(settings.rate_span * rate)))
        self._tail = np.full(self._span, np.nan)
        self.events: collections.deque[AlarmEvent] = collections.deque(maxlen=MAX_EVENTS)

    def _log(self, ev: AlarmEvent) -> None:
        self.counts[ev.kind] += 1
        self.events.append(ev)

    def feed(self, start: int, torque: np.ndarray, dw: np.ndarray | None) -> None:
        """Test grid samples ``start, start+1, …`` (NaN tests false)."""
        s = self.settings
        with np.errstate(invalid="ignore"):
            absT = np.abs(torque)
            if s.limit_torque is not None:
                self._torque.feed(start, absT > s.limit_torque, torque, self.dt, self._log)
            if dw is not None:
                self._overrun.feed(start, (absT < s.zero_torque) & (-dw > s.divergence),
                                   dw, self.dt, self._log)
                ext = np.concatenate((self._tail, torque))
                dT = (ext[self._span:] - ext[:-self._span]) / (self._span * self.dt)
                self._slip.feed(start, (absT >= s.zero_torque) & (np.abs(dw) > s.divergence)
                                & (np.abs(dT) < s.plateau_rate), dw, self.dt, self._log)
                self._tail = ext[-self._span:]

    def close(self, end: int) -> None:
        """End the open events at grid index ``end``."""
        for d in (self._torque, self._overrun, self._slip):
            d.close(end, self.dt)


@dataclass
class MonitorResult:
    """The monitor's state, periodic or final.

    Attributes
    ----------
    time_s : float
        Recording time of the newest grid sample, s from the record start.
    frames : int
        Frames received.
    samples : int
        Grid samples of the torque counted.
    rate_hz : float
        Grid rate, Hz.
    cycles : Cycles or None
        Rainflow cycles so far (residue per the half policy), None before any sample.
    del_Nm : dict
        Damage-equivalent torque ranges for the exponents of :data:`DEL_EXPONENTS`
        (n_eq = duration in s: a 1 Hz DEL), N·m.
    damage : float or None
        Miner damage sum (with an S-N curve).
    natural_frequency_hz, damping_ratio : float or None
        Last sliding modal estimate.
    spectral_note : str
        Why there is no estimate, when there is none.
    alarms : dict
        Count per alarm kind.
    events : list of AlarmEvent
        Newest alarm events.
    last : dict
        Newest grid values (SI) of the mapped channels.
    warnings : list of str
        Conditions under which the counts may differ from the batch ``ptoid fatigue``.
    hysteresis_Nm : float
        The hysteresis gate of the count, N·m.
    gate_note : str
        Where the gate came from.
    status : str
        ``"running"``, ``"interrupted"``, ``"end of recording"``, ``"stopped"``,
        ``"dead bus"``; following a file (:mod:`pipelines.live.follow`) also
        ``"idle timeout"``, ``"file replaced"`` or ``"damaged"``.
    """

    time_s: float
    frames: int
    samples: int
    rate_hz: float
    cycles: F.Cycles | None
    del_Nm: dict[str, float]
    damage: float | None
    natural_frequency_hz: float | None
    damping_ratio: float | None
    spectral_note: str
    alarms: dict[str, int]
    events: list[AlarmEvent]
    last: dict[str, float]
    warnings: list[str] = field(default_factory=list)
    status: str = "running"
    hysteresis_Nm: float = 0.0
    gate_note: str = ""

    @property
    def total_count(self) -> float:
        """Rainflow cycle count (half cycles count 0.5)."""
        return self.cycles.total_count if self.cycles is not None else 0.0

    def to_dict(self, cycles: bool = False) -> dict[str, Any]:
        """JSON-ready form; ``cycles=True`` includes every cycle record."""
        c = self.cycles
        out: dict[str, Any] = {
            "status": self.status, "time_s": self.time_s, "frames": self.frames,
            "samples": self.samples, "rate_hz": self.rate_hz,
            "hysteresis_Nm": self.hysteresis_Nm, "gate_note": self.gate_note,
            "total_count": self.total_count, "n_cycle_records": len(c) if c else 0,
            "max_range_Nm": float(c.range.max()) if c is not None and len(c) else 0.0,
            "del_Nm": self.del_Nm, "damage": self.damage,
            "natural_frequency_hz": self.natural_frequency_hz,
            "damping_ratio": self.damping_ratio, "spectral_note": self.spectral_note,
            "alarms": dict(self.alarms), "events": [e.to_dict() for e in self.events],
            "last": {k: (None if not math.isfinite(v) else v) for k, v in self.last.items()},
            "warnings": list(self.warnings),
        }
        if cycles and c is not None:
            out["cycles"] = c.to_dict()
        return out

    def status_line(self) -> str:
        """One line for a terminal."""
        fn = (f"fn {self.natural_frequency_hz:5.2f} Hz ζ {self.damping_ratio:5.3f}"
              if self.natural_frequency_hz is not None and self.damping_ratio is not None
              else "fn   -        ")
        t = self.last.get("torque", float("nan"))
        d5 = self.del_Nm.get("m=5")
        a = self.alarms
        return (f"t {self.time_s:8.1f} s  frames {self.frames:>10,}  T {t:8.1f} N·m  {fn}  "
                f"cycles {self.total_count:>9g}  DEL5 {d5 if d5 is not None else 0:7.1f} N·m  "
                f"alarms T>{a['torque_limit']} overrun {a['overrun']} slip {a['slip']}")


def messages_to_frames(messages: Sequence[Any], channel: str = "0") -> FrameTable:
    """A :class:`FrameTable` from python-can ``Message`` objects (one bus named ``channel``).

    Timestamps (s, float) become int64 ns; payloads are zero-padded to 8 bytes (64 with FD
    frames).
    """
    n = len(messages)
    if n == 0:
        return FrameTable.empty()
    ts = np.fromiter((m.timestamp for m in messages), float, n)
    aid = np.fromiter((m.arbitration_id for m in messages), np.uint32, n)
    ext = np.fromiter((m.is_extended_id for m in messages), bool, n)
    fd = np.fromiter((m.is_fd for m in messages), bool, n)
    rtr = np.fromiter((m.is_remote_frame for m in messages), bool, n)
    err = np.fromiter((m.is_error_frame for m in messages), bool, n)
    dlc = np.fromiter((len(m.data) for m in messages), np.uint8, n)
    width = MAX_PAYLOAD if fd.any() else 8
    data = np.frombuffer(b"".join(bytes(m.data).ljust(width, b"\0")[:width]
                                  for m in messages), np.uint8).reshape(n, width)
    return FrameTable(np.round(ts * 1e9).astype(np.int64), np.zeros(n, np.int16), aid, ext,
                      fd, rtr, err, dlc, data, (channel,), False, "bus")


def _dbc_spec(smap: SignalMap) -> Any:
    if smap.dbc_per_bus:
        spec: dict[object, Any] = {b: list(v) for b, v in smap.dbc_per_bus.items()}
        if smap.dbc:
            spec["*"] = list(smap.dbc)
        return spec
    return list(smap.dbc)


class Monitor:
    """Streaming decode → grid → modal estimate, rainflow, alarms.

    Parameters
    ----------
    signals : SignalMap or path
        Channel map with a DBC and a ``torque`` channel (``speed_in`` and ``speed_out``
        enable the twist-rate spectrum and the overrun/slip alarms).
    settings : MonitorSettings, optional
        Window, alarm limits, estimate interval.
    sn_curve : SNCurve, optional
        S-N curve for Miner damage (range or amplitude of the torque).
    rate_hz : float, optional
        Grid rate, Hz (default: the map's ``[resample] rate_hz``, else the torque source's
        rate from its first samples).

    Examples
    --------
    >>> mon = Monitor("run.blf.signals.toml")                   # doctest: +SKIP
    >>> mon.feed_frames(table_chunk); mon.result().total_count  # doctest: +SKIP
    """

    def __init__(self, signals: SignalMap | str | os.PathLike[str],
                 settings: MonitorSettings | None = None, *,
                 sn_curve: F.SNCurve | None = None, rate_hz: float | None = None) -> None:
        smap = signals if isinstance(signals, SignalMap) else load_signal_map(signals)
        if "torque" not in smap.channels:
            raise ConfigError(
                f"the monitor needs a 'torque' channel (shaft torque); the map has "
                f"{', '.join(smap.channels) or 'no channels'}: add [channels.torque] with "
                "source = \"Message.Signal\"", field="channels.torque", source=smap.source)
        if not smap.dbc and not smap.dbc_per_bus:
            raise ConfigError("the monitor decodes CAN frames and needs a DBC: give dbc = "
                              "[...] in the channel map", field="dbc", source=smap.source)
        self.smap = smap
        self.settings = settings or MonitorSettings()
        self.sn_curve = sn_curve
        self.decoder = CanDecoder(_dbc_spec(smap), j1939=smap.j1939_match())
        self.decoder.decode(FrameTable.empty(), smap.sources)  # unknown names fail here
        self._rate_hint = rate_hz or smap.rate_hz
        self.rate_hz: float | None = None
        self.t_start: int | None = None
        self.channels = list(smap.channels)
        self._factor: dict[str, float] = {}
        self._held: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {c: [] for c in
                                                                        self.channels}
        self._rs: dict[str, StreamResampler] = {}
        self._pending: dict[str, collections.deque[np.ndarray]] = {}
        self._done: dict[str, int] = {}
        self._aligned = 0
        self._first_ns: int | None = None
        self._last_ns: dict[str, int] = {}
        self._now: int | None = None
        self.frames = 0
        #: the rainflow counter, once the gate is known (:meth:`_count`)
        self.counter: F.RainflowCounter | None = None
        self.gate: F.Gate | None = None
        self._gate_held: list[tuple[np.ndarray, np.ndarray]] = []
        self._gate_n = 0
        if self.settings.hysteresis is not None:
            self.counter = F.RainflowCounter(hysteresis=self.settings.hysteresis,
                                             nan_policy="split")
        self._use_speeds = {"speed_in", "speed_out"} <= set(self.channels)
        self.spectrum: SlidingSpectrum | None = None
        self.alarms: AlarmDetector | None = None
        self._last: dict[str, float] = {c: float("nan") for c in self.channels}
        self._modal: tuple[float, float] | None = None
        self._modal_note = "not enough data yet"
        self._next_estimate = self.settings.every
        self.warnings: list[str] = []
        self.on_estimate: Callable[[MonitorResult], None] | None = None

    # -- input ------------------------------------------------------------------------
    def feed_messages(self, messages: Sequence[Any], channel: str = "0") -> None:
        """Decode and process python-can ``Message`` objects from one bus."""
        if messages:
            self.feed_frames(messages_to_frames(messages, channel))

    def feed_frames(self, frames: FrameTable) -> None:
        """Decode and process a chunk of frames (in time order)."""
        n = len(frames)
        if n == 0:
            return
        self.frames += n
        series = self.decoder.decode(frames, self.smap.sources)
        now = int(frames.timestamp.max())
        self._now = now if self._now is None else max(self._now, now)
        for ch in self.smap.channels.values():
            s = series[ch.source]
            t = np.asarray(s.time, dtype=np.int64)
            if t.size == 0:
                continue
            v = np.asarray(s.value, dtype=float)
            if ch.source_address is not None and s.source_address is not None:
                keep = np.asarray(s.source_address) == ch.source_address
                t, v = t[keep], v[keep]
                if t.size == 0:
                    continue
            if ch.name not in self._factor:
                self._factor[ch.name] = ch.si_factor(s.unit)
            v = v * self._factor[ch.name]
            self._last_ns[ch.name] = max(self._last_ns.get(ch.name, t[-1]), int(t.max()))
            if self.t_start is None and (self._first_ns is None
                                         or int(t.min()) < self._first_ns):
                self._first_ns = int(t.min())
            self._held[ch.name].append((t, v))
        if self.t_start is None:
            self._try_start()
        if self.t_start is not None:
            self._advance()

    def _try_start(self) -> None:
        """Fix the grid once every channel's interval is known (or the torque's, for the
        rate); until then the samples are held (a few dozen frames)."""
        if self._first_ns is None:
            return
        counts = {c: sum(t.size for t, _ in self._held[c]) for c in self.channels}
        if counts["torque"] < RATE_PROBE + 1 and self._now is not None \
                and self._now - self._first_ns < 2e9:
            return
        med: dict[str, float] = {}
        for c in self.channels:
            if counts[c] >= 2:
                t = np.concatenate([t for t, _ in self._held[c]])
                d = np.diff(t)
                pos = d[d > 0]
                med[c] = float(np.median(pos)) if pos.size else float("nan")
        if "torque" not in med or not math.isfinite(med["torque"]):
            if self._now is not None and self._now - self._first_ns >= 2e9:
                raise PtoidError(
                    f"the torque source {self.smap.channels['torque'].source!r} sent fewer "
                    "than two samples in the first 2 s of frames: check the DBC, the map's "
                    "torque source and that the bus carries it")
            return
        rate = self._rate_hint or 1e9 / med["torque"]
        self.rate_hz = float(rate)
        if self._rate_hint is None:
            self.warnings.append(
                f"no [resample] rate_hz in the map: the grid rate {rate:.6g} Hz is the torque "
                f"source's from its first {counts['torque']} samples; the batch ingest takes "
                "the median over the whole record, so give rate_hz for equal counts")
        if 1e9 / med["torque"] > 1.25 * rate:
            self.warnings.append(
                f"the torque source ({1e9 / med['torque']:.6g} Hz) is faster than 1.25 × the "
                f"grid rate {rate:g} Hz: the batch ingest low-passes it (zero-phase) and the "
                "monitor cannot; counts differ from ptoid fatigue (raise rate_hz)")
        self.t_start = self._first_ns
        for c in self.channels:
            if self.smap.max_gap_s is not None:
                gap = self.smap.max_gap_s * 1e9
            else:
                m = med.get(c, float("nan"))
                gap = GAP_INTERVALS * max(m if math.isfinite(m) else 0.0, 1e9 / rate)
                if math.isfinite(m) and m > 1.05e9 / rate:
                    self.warnings.append(
                        f"{c}: source interval {m / 1e6:.4g} ms (from the first samples) is "
                        "longer than the grid interval; the batch ingest's gap limit uses "
                        "the whole record's median: set [resample] max_gap_s for equal counts")
            self._rs[c] = StreamResampler(self.t_start, rate, gap)
            self._pending[c] = collections.deque()
            self._done[c] = 0
        st = self.settings
        self.alarms = AlarmDetector(st, rate)
        self.spectrum = SlidingSpectrum(
            rate, st.window, "twist rate" if self._use_speeds else "torque",
            fmin=st.fmin, fmax=st.fmax, resolution=st.resolution)

    def _advance(self, final_n: int | None = None) -> None:
        assert self.t_start is not None and self.rate_hz is not None
        for c in self.channels:
            rs = self._rs[c]
            held = self._held[c]
            self._held[c] = []
            for t, v in held:
                start, vals = rs.push(t, v)
                self._collect(c, start, vals)
            if final_n is not None:
                start, vals = rs.finish(final_n)
            else:
                start, vals = rs.push(np.zeros(0, np.int64), np.zeros(0), now=self._now)
            self._collect(c, start, vals)
        self._consume()

    def _collect(self, c: str, start: int, vals: np.ndarray) -> None:
        if vals.size == 0:
            return
        if c == "torque":
            g = self._rs[c].grid(start, start + vals.size)
            assert self.t_start is not None
            self._count(vals, (g - self.t_start) / 1e9)
        self._pending[c].append(vals)
        self._done[c] = start + vals.size

    def _count(self, vals: np.ndarray, t: np.ndarray) -> None:
        """Count torque samples; until the noise gate is known they are held (at most
        ``gate_window`` s of them), then the gate is measured and they are counted."""
        if self.counter is not None:
            self.counter.process(vals, t)
            return
        self._gate_held.append((vals, t))
        self._gate_n += vals.size
        assert self.rate_hz is not None
        if self._gate_n >= self.settings.gate_window * self.rate_hz:
            self.counter = self._gated_counter()
            self._gate_held, self._gate_n = [], 0

    def _gated_counter(self) -> F.RainflowCounter:
        """A counter with the noise gate of the held samples, fed with them (the held
        samples stay held: :meth:`result` calls this for a snapshot)."""
        x = np.concatenate([v for v, _ in self._gate_held]) if self._gate_held else \
            np.zeros(0)
        assert self.rate_hz is not None
        # exactly the first gate_window s of the grid, however the stream was chunked
        self.gate = F.noise_gate(x[:max(int(round(self.settings.gate_window * self.rate_hz)),
                                        1)])
        cnt = F.RainflowCounter(hysteresis=self.gate.hysteresis, nan_policy="split")
        for v, t in self._gate_held:
            cnt.process(v, t)
        return cnt

    def _take(self, c: str, n: int) -> np.ndarray:
        dq = self._pending[c]
        parts = []
        need = n
        while need > 0:
            a = dq[0]
            if a.size <= need:
                parts.append(dq.popleft())
                need -= a.size
            else:
                parts.append(a[:need])
                dq[0] = a[need:]
                need = 0
        return np.concatenate(parts) if len(parts) > 1 else parts[0]

    def _consume(self) -> None:
        """Aligned grid samples of all channels → spectrum, alarms, periodic estimates."""
        end = min(self._done.values())
        n = end - self._aligned
        if n <= 0:
            return
        cols = {c: self._take(c, n) for c in self.channels}
        start = self._aligned
        self._aligned = end
        torque = cols["torque"]
        dw = cols["speed_in"] - cols["speed_out"] if self._use_speeds else None
        assert self.alarms is not None and self.spectrum is not None
        self.alarms.feed(start, torque, dw)
        self.spectrum.push(dw if dw is not None else torque)
        for c, v in cols.items():
            ok = np.flatnonzero(np.isfinite(v))
            if ok.size:
                self._last[c] = float(v[ok[-1]])
        assert self.rate_hz is not None
        while end / self.rate_hz >= self._next_estimate:
            self._estimate_modal()
            self._next_estimate += self.settings.every
            if self.on_estimate is not None:
                self.on_estimate(self.result())

    def _estimate_modal(self) -> None:
        assert self.spectrum is not None and self.rate_hz is not None
        have = self.spectrum.seconds
        if have < min(self.settings.window, 2.0):
            self._modal_note = f"{have:.1f} s of data in the window; waiting for 2 s"
            return
        try:
            est = self.spectrum.estimate()
        except (IdentificationError, SignalTableError, ValueError) as exc:
            self._modal_note = str(exc)
            return
        self._modal = (est.natural_frequency, est.damping_ratio)
        self._modal_note = ""

    # -- output -----------------------------------------------------------------------
    def finish(self, status: str = "end of recording") -> MonitorResult:
        """Emit the grid to the end of the record (NaN after each channel's last sample, as
        the batch ingest) and return the final result."""
        if self.t_start is None and self._first_ns is not None:
            try:
                self._rate_probe_forced()
            except PtoidError as exc:  # too little data to start the grid: say so
                self.warnings.append(str(exc))
        if self.t_start is not None and self.rate_hz is not None:
            t_end = max(self._last_ns.values())
            n = int(np.floor((t_end - self.t_start) * self.rate_hz / 1e9)) + 1
            self._advance(final_n=n)
            assert self.alarms is not None
            self.alarms.close(n)
            self._estimate_modal()
            if self.counter is None and self._gate_held:
                # a record shorter than the gate window: the gate of all of it
                self.counter = self._gated_counter()
                self._gate_held, self._gate_n = [], 0
            dropped = {c: rs.dropped_ for c, rs in self._rs.items() if rs.dropped_}
            if dropped:
                self.warnings.append(
                    "samples dropped because their time did not increase (the batch ingest "
                    f"sorts them, so counts may differ): {dropped}")
        return self.result(status)

    def _rate_probe_forced(self) -> None:
        # a record shorter than the probe: start the grid with what there is
        self._now = max(self._last_ns.values()) + int(2e9) if self._last_ns else None
        self._try_start()

    def result(self, status: str = "running") -> MonitorResult:
        """The current state (the counter is not changed)."""
        cycles = None
        dels: dict[str, float] = {}
        damage = None
        counter = self.counter
        if counter is None and self._gate_held:
            counter = self._gated_counter()  # a snapshot with the gate measured so far
        n_counted = int(counter.n_samples_) if counter is not None else 0
        if counter is not None and n_counted and self.rate_hz:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", F.FatigueWarning)
                try:
                    cycles = counter.result()
                except F.SignalError:
                    cycles = None
            if cycles is not None:
                neq = max(n_counted - 1, 1) / self.rate_hz
                vals = np.atleast_1d(F.damage_equivalent_load(cycles, list(DEL_EXPONENTS),
                                                              neq))
                dels = {f"m={m:g}": float(v) for m, v in zip(DEL_EXPONENTS, vals,
                                                             strict=True)}
                if self.sn_curve is not None:
                    damage = float(F.miner_damage(cycles, self.sn_curve).total)
        modal = self._modal
        alarms = self.alarms
        t_s = (self._aligned - 1) / self.rate_hz if self.rate_hz and self._aligned else 0.0
        return MonitorResult(
            time_s=t_s, frames=self.frames, samples=n_counted,
            rate_hz=float(self.rate_hz or float("nan")), cycles=cycles, del_Nm=dels,
            damage=damage, natural_frequency_hz=modal[0] if modal else None,
            damping_ratio=modal[1] if modal else None, spectral_note=self._modal_note,
            alarms=dict(alarms.counts) if alarms else
            {"torque_limit": 0, "overrun": 0, "slip": 0},
            events=list(alarms.events) if alarms else [], last=dict(self._last),
            warnings=list(self.warnings), status=status,
            hysteresis_Nm=float(counter.hysteresis) if counter is not None else 0.0,
            gate_note=self._gate_note())

    def _gate_note(self) -> str:
        if self.settings.hysteresis is not None:
            return f"hysteresis gate {self.settings.hysteresis:g} N·m (given)"
        if self.gate is None:
            return "hysteresis gate: measured once the first samples have arrived"
        return self.gate.describe()


# -- output files ------------------------------------------------------------------------
class MonitorOutput:
    """The monitor's files in ``out``: ``estimates.jsonl`` (one JSON object per periodic
    estimate, appended and flushed) and ``result.json`` (written to a temporary name, then
    renamed), plus the live status line on a terminal."""

    def __init__(self, out: str | os.PathLike[str] | None, status: IO[str] | None = None
                 ) -> None:
        self.out = Path(out) if out is not None else None
        if self.out is not None:
            if self.out.exists() and not self.out.is_dir():
                raise PtoidError(f"--out {self.out}: exists and is not a folder")
            self.out.mkdir(parents=True, exist_ok=True)
            self._jsonl: IO[str] | None = open(self.out / "estimates.jsonl", "a",  # noqa: SIM115
                                               encoding="utf-8")
        else:
            self._jsonl = None
        self.status = status
        self.lines = 0

    def estimate(self, res: MonitorResult) -> None:
        """Append one periodic estimate; refresh the status line."""
        if self._jsonl is not None:
            d = res.to_dict()
            d["wall_time"] = _time.time()
            self._jsonl.write(json.dumps(d) + "\n")
            self._jsonl.flush()
        self.lines += 1
        if self.status is not None:
            self.status.write("\r" + res.status_line())
            self.status.flush()

    def final(self, res: MonitorResult) -> Path | None:
        """Write ``result.json`` (with the cycle records)."""
        if self.status is not None:
            self.status.write("\n")
            self.status.flush()
        if self._jsonl is not None:
            self._jsonl.close()
            self._jsonl = None
        if self.out is None:
            return None
        from pipelines.atomic import write_text

        return write_text(self.out / "result.json", json.dumps(res.to_dict(cycles=True),
                                                               indent=1))


# -- drivers -----------------------------------------------------------------------------
def monitor_recording(path: str | os.PathLike[str], monitor: Monitor, *,
                      chunk_frames: int = 256) -> MonitorResult:
    """Run the streaming path over a CAN log as fast as possible (``--from``).

    The file is read in chunks of ``chunk_frames`` frames, each fed as a live batch would be.
    A file that ends inside a record (a logger still writing it, or a file cut short) is
    counted up to its last complete frame, and the result says where it ended; any other
    damage is an error, as for ``ptoid ingest``.

    Raises
    ------
    RecordingError
        The file is damaged other than at its end.
    """
    from pipelines.recordings.io.can.registry import iter_frames
    from pipelines.recordings.io.frames import RecordingError

    reader = iter_frames(path, chunk_frames=chunk_frames, salvage=True)
    for chunk in reader:
        monitor.feed_frames(chunk)
    rep = reader.report
    # a cut text log's last line is the one garbled line of its truncation
    bad = rep.garbled[:-1] if rep.truncated_at is not None else rep.garbled
    if bad or (rep.damage and rep.truncated_at is None):
        what = rep.damage if not bad else f"{len(bad)} unreadable line(s), the first at " \
            f"{bad[0][0]}: {bad[0][1]!r}"
        raise RecordingError(f"{path}: {what}; `ptoid ingest --salvage` reads the rest and "
                             "lists what was lost")
    if rep.truncated_at is not None:
        monitor.warnings.append(
            f"the file ends inside a record at byte {rep.truncated_at} (still being written, "
            "or cut short): the frames before it are counted")
    return monitor.finish("end of recording")


def dead_bus_hint(interface: str | None, channel: str) -> str:
    """What to check when no frame arrives, with the limits of the interface.

    Parameters
    ----------
    interface : str or None
        python-can interface name (``virtual``, ``socketcan``, ``udp_multicast``, …).
    channel : str
        The channel listened to.
    """
    if interface == "virtual":
        return ("python-can's virtual bus is per process: a sender in another process is "
                "never seen; use --replay FILE or --interface udp_multicast")
    if interface == "socketcan":
        return (f"check that {channel} is up (`ip link show {channel}`) and that a sender "
                f"(the tractor, `ptoid replay FILE --interface socketcan --channel {channel}`) "
                "is running")
    if interface == "udp_multicast":
        opt = "" if channel == UDP_GROUP else f" --channel {channel}"
        return ("udp_multicast reaches only senders on this host or LAN (hop limit 1) on the "
                f"same group {channel} and port; check that one runs, e.g. `ptoid replay "
                f"FILE --interface udp_multicast{opt}` (no IPv6 multicast here? use "
                f"--channel {UDP_GROUP_IPV4} on both sides)")
    return ("check that the interface is up, the channel name and that a sender (the "
            "tractor, `ptoid replay`) is running")


def monitor_bus(bus: Any, monitor: Monitor, *, channel: str = "0", dead_after: float = 5.0,
                batch_frames: int = 256, batch_seconds: float = 0.02,
                stop: threading.Event | None = None, hint: str | None = None
                ) -> MonitorResult:
    """Consume a python-can bus until ``stop`` is set, Ctrl-C, or a dead bus.

    Frames are collected into batches of up to ``batch_frames`` frames or ``batch_seconds``
    of wall time, then decoded together. When ``stop`` is set the frames already queued are
    drained first. ``hint`` ends the dead-bus message: what to check, with the limits of
    the interface (default: :func:`dead_bus_hint` of an unnamed interface).

    Raises
    ------
    DeadBusError
        No frame for ``dead_after`` s; its ``result`` attribute holds the final result.
    """
    last_frame = _time.monotonic()
    batch: list[Any] = []
    status = "stopped"
    try:
        while True:
            stopping = stop is not None and stop.is_set()
            deadline = _time.monotonic() + batch_seconds
            batch.clear()
            while len(batch) < batch_frames:
                left = deadline - _time.monotonic()
                msg = bus.recv(timeout=0.0 if stopping else max(left, 0.0))
                if msg is None:
                    if stopping or left <= 0:
                        break
                    continue
                batch.append(msg)
            now = _time.monotonic()
            if batch:
                last_frame = now
                monitor.feed_messages(batch, channel)
            elif stopping:
                break
            elif now - last_frame > dead_after:
                res = monitor.finish("dead bus")
                seen = (f"the last frame came {now - last_frame:.1f} s ago, after "
                        f"{monitor.frames:,} frames" if monitor.frames else
                        "no frame has arrived at all")
                err = DeadBusError(f"dead bus: no CAN frames for {dead_after:g} s ({seen}); "
                                   + (hint or dead_bus_hint(None, channel)))
                err.result = res  # type: ignore[attr-defined]
                raise err
    except KeyboardInterrupt:
        status = "interrupted"
    return monitor.finish(status)


def default_channel(interface: str) -> str | None:
    """The channel used when none is given: python-can's own multicast group for
    ``udp_multicast`` (:data:`UDP_GROUP`), else None (a channel must be given)."""
    return UDP_GROUP if interface == "udp_multicast" else None


def open_bus(interface: str, channel: str | None, **kwargs: Any) -> Any:
    """A python-can bus with errors that say what to check.

    ``virtual`` buses get ``preserve_timestamps=True`` (a replay's recorded times reach the
    receivers) unless given. ``udp_multicast`` (python-can's bus between processes on one
    host or LAN, needs ``msgpack``) takes a multicast group as channel, by default
    :data:`UDP_GROUP`; its receivers stamp frames on arrival, as SocketCAN does.
    """
    import can

    valid = sorted(can.interfaces.VALID_INTERFACES)
    if interface not in valid:
        raise PtoidError(f"unknown CAN interface {interface!r}; python-can knows "
                         f"{', '.join(valid)} (here: virtual, socketcan or udp_multicast)")
    channel = channel if channel is not None else default_channel(interface)
    if channel is None:
        raise PtoidError(f"--channel: interface {interface} needs a channel (e.g. vcan0, can0 "
                         "or a virtual bus name)")
    if interface == "virtual":
        kwargs.setdefault("preserve_timestamps", True)
    try:
        return can.Bus(interface=interface, channel=channel, **kwargs)
    except (can.CanError, OSError, ImportError, ValueError, RuntimeError) as exc:
        hint = (f"; check `ip link show {channel}` (a vcan channel is made with `ip link add "
                f"dev {channel} type vcan && ip link set up {channel}`)"
                if interface == "socketcan" else
                f"; udp_multicast needs msgpack and a multicast-capable network (IPv4 group: "
                f"--channel {UDP_GROUP_IPV4})" if interface == "udp_multicast" else "")
        raise PtoidError(f"cannot open CAN interface {interface} channel {channel!r}: "
                         f"{exc}{hint}") from None


def status_stream() -> IO[str] | None:
    """``sys.stdout`` when it is a terminal (the live status line), else None."""
    return sys.stdout if sys.stdout.isatty() else None


def attach_output(monitor: Monitor, out: MonitorOutput) -> None:
    """Send the monitor's periodic estimates to ``out``."""
    monitor.on_estimate = out.estimate


__all__ = (
    "AlarmDetector", "AlarmEvent", "DeadBusError", "Monitor", "MonitorOutput",
    "MonitorResult", "MonitorSettings", "UDP_GROUP", "UDP_GROUP_IPV4", "attach_output",
    "dead_bus_hint", "default_channel", "messages_to_frames", "monitor_bus",
    "monitor_recording", "open_bus", "status_stream",
)
