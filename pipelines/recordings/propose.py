"""A channel map proposed from what a recording holds (``ptoid init-signals RECORDING``).

Every candidate source of the recording (a DBC signal of a message on the bus, an MCAP
field, a table column) is scored for every canonical channel: its unit must measure the
channel's quantity (torque, speed, angle) — a source without a unit is proposed only with
its unit left for the user to give, never guessed — and its name's words say which one it
is (``ShaftTorque`` → torque, ``LoadTorque`` → load_torque, ``SpeedIn`` → speed_in, ...);
set points, demands, percentages and states are not measurements and are not proposed; on
a tie the faster source wins. The chosen source of each channel is written with every
alternative listed as a comment, so that changing the choice is editing one line.

Pure: the caller lists the recording (:func:`pipelines.cli.channels.contents`) and writes
the file.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from pipelines.recordings.units import CHANNEL_QUANTITY, si_factor
from sim.errors import ConfigError


@dataclass(frozen=True)
class Source:
    """One source of a recording that could feed a channel.

    Attributes
    ----------
    source : str
        The map's source name (``"Message.Signal"``, ``"/topic.field"`` or a column).
    unit : str
        Its unit as the recording states it ("" when it states none).
    rate_hz : float
        Samples per second (NaN when unknown).
    count : int
        Samples in the recording.
    state : bool
        A state or enumeration (never proposed for a measured channel).
    source_addresses : tuple of int
        J1939 senders of the message (CAN extended ids), in the listing's order.
    """

    source: str
    unit: str = ""
    rate_hz: float = math.nan
    count: int = 0
    state: bool = False
    source_addresses: tuple[int, ...] = ()

    @property
    def words(self) -> list[str]:
        """The lower-case words of the name (``PtoTorque.ShaftTorque`` → pto, torque, shaft,
        torque)."""
        return words(self.source)

    def quantity(self) -> str | None:
        """``"torque"``, ``"speed"``, ``"angle"`` by its unit, or None."""
        for q in ("torque", "speed", "angle"):
            try:
                si_factor(self.unit, q)
            except ConfigError:
                continue
            return q
        return None

    def describe(self) -> str:
        """``source [unit, rate]`` for a comment."""
        rate = f", {self.rate_hz:.4g} Hz" if math.isfinite(self.rate_hz) else ""
        return f"{self.source} [{self.unit or 'no unit'}{rate}]"


def words(name: str) -> list[str]:
    """The lower-case words of a source name: split at non-letters/digits and camel case."""
    out: list[str] = []
    for part in re.split(r"[^A-Za-z0-9]+", name):
        out += [w.lower() for w in re.findall(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+|\d+", part)]
    return out


#: words that say a source is not a measurement of the channel
NOT_MEASURED = {"set", "setpoint", "setspeed", "demand", "demanded", "percent", "pct",
                "target", "limit", "max", "min", "mode", "counter", "state", "status",
                "temp", "temperature", "oil", "voltage", "request", "requested", "ref",
                "reference", "nominal", "drivers"}
#: per channel: word → score (negative: speaks against)
HINTS: dict[str, dict[str, float]] = {
    "torque": {"shaft": 3, "pto": 1, "torque": 1, "trq": 1, "tq": 1, "load": -4, "drive": -3,
               "eng": -3, "engine": -3, "actual": -1},
    "load_torque": {"load": 4, "machine": 1, "implement": 1, "torque": 1, "shaft": -2,
                    "drive": -3, "eng": -3, "engine": -3},
    "drive_torque": {"drive": 3, "eng": 2, "engine": 2, "torque": 1, "load": -4, "shaft": -2},
    "speed_in": {"in": 3, "input": 3, "drive": 2, "tractor": 1, "eng": 1, "engine": 1,
                 "out": -4, "output": -4, "machine": -3, "implement": -3, "rear": -1,
                 "front": -1, "pto": -1},
    "speed_out": {"out": 3, "output": 3, "machine": 2, "implement": 2, "pto": 1, "rear": 1,
                  "in": -4, "input": -4, "eng": -4, "engine": -4, "drive": -3},
    "angle_in": {"in": 3, "input": 3, "drive": 2, "out": -4, "output": -4},
    "angle_out": {"out": 3, "output": 3, "machine": 2, "in": -4, "input": -4},
}
#: channels proposed by default (angles only as comments: CAN angle signals wrap at a turn)
PROPOSED = ("torque", "speed_in", "speed_out", "load_torque", "drive_torque")


def score(channel: str, c: Source) -> float | None:
    """How well ``c`` fits ``channel`` (higher is better), None when it cannot feed it."""
    ws = c.words
    if c.state or NOT_MEASURED & set(ws):
        return None
    q = CHANNEL_QUANTITY[channel]
    have = c.quantity()
    if have is not None and have != q:
        return None
    hints = HINTS[channel]
    s = sum(hints.get(w, 0.0) for w in set(ws))
    if channel.replace("_", "") in "".join(ws):  # a column named "speed_in", "SpeedIn"
        s += 5
    if have is None:
        # no unit: only a name that says the quantity, and behind every source with a unit
        if not ({"torque", "trq", "tq"} if q == "torque" else {q, "rpm", "omega", "n"}) \
                & set(ws) and channel.replace("_", "") not in "".join(ws):
            return None
        s -= 10
    # beyond the torque itself a channel needs a word of its own (load, drive, in, out, ...)
    own = {w for w, v in hints.items() if v > 0 and w not in ("torque", "trq", "tq")}
    if channel != "torque" and not (own & set(ws)) and \
            channel.replace("_", "") not in "".join(ws):
        return None
    if s <= 0 and channel != "torque":
        return None
    if math.isfinite(c.rate_hz) and c.rate_hz > 0:
        s += 0.5 * math.log10(c.rate_hz)  # faster wins a tie
    return s


@dataclass
class Proposal:
    """The channels chosen and their alternatives."""

    chosen: dict[str, Source] = field(default_factory=dict)
    alternatives: dict[str, list[Source]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def propose(candidates: Sequence[Source], angles: bool = False) -> Proposal:
    """Choose a source for each channel of :data:`PROPOSED` (each source feeds at most one
    channel; the channels are filled torque first); with ``angles`` (a recording whose
    angles do not wrap: MCAP, tables) also both angles when both are there."""
    out = Proposal()
    used: set[str] = set()
    for ch in PROPOSED + ("angle_in", "angle_out"):
        ranked = sorted(((s, c) for c in candidates
                         if c.source not in used and (s := score(ch, c)) is not None),
                        key=lambda sc: -sc[0])
        if not ranked:
            continue
        out.alternatives[ch] = [c for _s, c in ranked[1:6]]
        if ch in PROPOSED or angles:
            out.chosen[ch] = ranked[0][1]
            used.add(ranked[0][1].source)
        else:
            out.alternatives[ch] = [c for _s, c in ranked[:6]]
    if angles and ("angle_in" in out.chosen) != ("angle_out" in out.chosen):
        # one angle alone gives no twist: list it, do not map it
        for ch in ("angle_in", "angle_out"):
            if ch in out.chosen:
                out.alternatives[ch] = [out.chosen.pop(ch)] + out.alternatives.get(ch, [])
    for ch in ("torque", "speed_in", "speed_out"):
        if ch not in out.chosen:
            out.notes.append(f"no source found for {ch}: give it by hand (see `ptoid channels`)")
    return out


def nice_rate(rate_hz: float) -> float | None:
    """A logger's nominal rate from a measured one (dropped frames and jitter make 1 kHz
    read 998.6 Hz): the nearest 1, 2, 2.5 or 5 × 10^k within 3 %, else None."""
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        return None
    k = math.floor(math.log10(rate_hz))
    best = min((m * 10.0 ** e for e in (k - 1, k, k + 1) for m in (1.0, 2.0, 2.5, 5.0)),
               key=lambda r: abs(math.log(r / rate_hz)))
    return best if abs(best / rate_hz - 1.0) <= 0.03 else None


def _toml_str(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def render(p: Proposal, *, recording: Path, kind: str, dbc: Iterable[str] = (),
           map_path: Path) -> str:
    """The ``signals.toml`` text of a proposal (DBC paths relative to ``map_path``)."""
    lines = [f"# ptoid channel map for {recording.name}, proposed by `ptoid init-signals` "
             "from the sources the recording holds.",
             "# Every choice lists its alternatives below it: swap a line to choose another.",
             "# Canonical channels (SI inside, referred to the p.t.o. shaft): torque (positive "
             "when driving",
             "# the machine), speed_in (drive side), speed_out (machine side), load_torque, "
             "drive_torque.", ""]
    rel = [os.path.relpath(os.path.abspath(d), os.path.abspath(map_path.parent)) for d in dbc]
    if kind == "can":
        lines.append("dbc = [" + ", ".join(_toml_str(r) for r in rel) + "]"
                     "          # relative to this file")
        lines.append("")
    torque = p.chosen.get("torque")
    nominal = nice_rate(torque.rate_hz) if torque is not None else None
    lines.append("[resample]")
    if nominal is not None and torque is not None:
        lines.append(f"rate_hz = {nominal:g}   # uniform grid: the torque source's nominal rate "
                     f"(measured {torque.rate_hz:.5g} Hz)")
    else:
        lines.append("# rate_hz = 1000.0   # uniform grid (default: the torque source's rate)")
    lines.append("")
    for note in p.notes:
        lines.append(f"# NOTE: {note}")
    for ch, c in p.chosen.items():
        lines.append(f"[channels.{ch}]")
        lines.append(f"source = {_toml_str(c.source)}")
        if c.unit:
            lines.append(f"unit = {_toml_str(c.unit)}")
        else:
            lines.append(f"# unit = ...   REQUIRED: {recording.name} states no unit for "
                         f"{c.source}; give the one it was recorded in")
        if CHANNEL_QUANTITY[ch] == "speed":
            if {"eng", "engine"} & set(c.words):
                lines.append("ratio = 1.0   # CHECK: engine speed / p.t.o. speed (the p.t.o. "
                             "gear ratio, e.g. 3.52)")
            else:
                lines.append("ratio = 1.0   # sensed speed / p.t.o. speed")
        if len(c.source_addresses) > 1:
            sas = ", ".join(f"0x{a:02X}" for a in c.source_addresses)
            lines.append(f"source_address = {c.source_addresses[0]}   # CHECK: several senders "
                         f"of this PGN ({sas})")
        alts = p.alternatives.get(ch, [])
        if alts:
            lines.append("# alternatives: " + "; ".join(a.describe() for a in alts))
        lines.append("")
    for ch in ("angle_in", "angle_out"):
        alts = p.alternatives.get(ch, [])
        if alts and ch not in p.chosen:
            lines.append(f"# [channels.{ch}]   not mapped: a CAN angle signal wraps at its "
                         "DBC range; map it only if it does not")
            lines.append("# candidates: " + "; ".join(a.describe() for a in alts))
            lines.append("")
    return "\n".join(lines).rstrip("\n") + "\n"
