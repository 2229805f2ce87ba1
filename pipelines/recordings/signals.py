"""The channel map (``signals.toml``): which recorded source feeds which canonical channel.

Canonical channels (SI, referred to the reference shaft): ``torque`` (shaft torque, positive
when driving the machine), ``speed_in`` (drive side), ``speed_out`` (machine side), and
optional ``angle_in``, ``angle_out``, ``load_torque``, ``drive_torque``.

Example::

    dbc = ["ptoid_synthetic.dbc"]          # CAN: DBC file(s), relative to this file
    # [dbc_per_bus]                        # or one DBC list per bus
    # can0 = ["tractor.dbc"]
    [mcap]
    time_source = "log_time"               # log_time | publish_time | header
    [table]
    time_column = "time"                   # CSV/Parquet exports
    [resample]
    rate_hz = 1000.0                       # uniform grid (default: the torque source's rate)
    max_gap_s = 0.05                       # longer gaps become NaN (default 3 intervals)
    interpolation = "cubic"                # slower channels onto the grid: cubic | linear
    [channels.torque]
    source = "PtoTorque.ShaftTorque"       # "Message.Signal" | "/topic.field.path" | column
    unit = "N·m"                           # default: the DBC's unit
    scale = 1.0                            # e.g. -1 for a reversed sensor
    [channels.speed_in]
    source = "EEC1.EngSpeed"
    unit = "rpm"
    ratio = 3.52                           # sensed speed / reference speed: ω_ref = ω/ratio
    source_address = 0                     # J1939: take one sender of the PGN
    [channels.drive_torque]
    source = "EEC1.ActualEngPercentTorque"
    unit = "%"                             # percent of the engine's reference torque:
    ratio = 3.52                           # from EC1 (SPN 544) in the record, or
    # reference_torque = 2300.0            # given here, N·m at the engine
    # j1939 = true                         # (top level) every 29-bit DBC message by PGN
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pipelines.recordings.units import CHANNEL_QUANTITY, si_factor
from sim.errors import ConfigError

CANONICAL = tuple(CHANNEL_QUANTITY)
TIME_SOURCES = ("log_time", "publish_time", "header")
_TOP_KEYS = {"dbc", "dbc_per_bus", "mcap", "table", "resample", "channels", "description",
             "recording", "j1939"}
_CH_KEYS = {"source", "unit", "ratio", "scale", "source_address", "state", "reference_torque"}
#: a torque given as a share of the engine's reference torque (J1939 EEC1 SPN 513)
PERCENT_UNITS = ("%", "percent")


@dataclass(frozen=True)
class ChannelSpec:
    """One mapped channel.

    Attributes
    ----------
    name : str
        Canonical channel name.
    source : str
        ``"Message.Signal"``, ``"/topic.field.path"`` or a column name.
    unit : str or None
        The source's unit (``None``: take the DBC's/file's unit).
    ratio : float
        Speed of the sensed part over the reference shaft speed (speeds ω/ratio, angles
        θ/ratio, torques T·ratio).
    scale : float
        Multiplier applied before the unit conversion (e.g. −1).
    source_address : int or None
        J1939 source address to keep (``None``: all; several senders are an error).
    state : bool
        Resample by hold (a state/enumeration) rather than linearly.
    reference_torque : float or None
        N·m at the engine: what 100 % of a torque in unit ``%`` is (J1939 EEC1 percent
        torque); ``None``: the engine's EC1 (SPN 544) in the recording.
    """

    name: str
    source: str
    unit: str | None = None
    ratio: float = 1.0
    scale: float = 1.0
    source_address: int | None = None
    state: bool = False
    reference_torque: float | None = None

    @property
    def quantity(self) -> str:
        """"torque", "speed" or "angle"."""
        return CHANNEL_QUANTITY[self.name]

    def is_percent(self, unit: str | None) -> bool:
        """Whether the source (unit given, or the file's) is a percent torque."""
        u = self.unit if self.unit is not None else unit
        return bool(u) and str(u).strip().lower() in PERCENT_UNITS

    def si_factor(self, unit: str | None, reference_torque: float | None = None) -> float:
        """Factor from the source unit (given, or the file's) to SI, including scale and
        referral to the reference shaft; a percent torque needs ``reference_torque`` (N·m,
        the engine's; the map's own wins)."""
        u = self.unit if self.unit is not None else unit
        if not u:
            raise ConfigError(f"the source {self.source!r} states no unit; give "
                              f"unit = ... for channel {self.name!r}",
                              field=f"channels.{self.name}.unit")
        if self.is_percent(u) and self.quantity == "torque":
            ref = self.reference_torque if self.reference_torque is not None \
                else reference_torque
            if ref is None:
                raise ConfigError("unit '%' is a share of the engine's reference torque: "
                                  "give reference_torque = ... (N·m) or record EC1",
                                  field=f"channels.{self.name}.reference_torque")
            f = ref / 100.0
        else:
            f = si_factor(u, self.quantity, where=f"channels.{self.name}.unit")
        refer = self.ratio if self.quantity == "torque" else 1.0 / self.ratio
        return f * self.scale * refer


@dataclass(frozen=True)
class SignalMap:
    """A validated channel map."""

    channels: dict[str, ChannelSpec]
    dbc: tuple[str, ...] = ()
    dbc_per_bus: dict[str, tuple[str, ...]] = field(default_factory=dict)
    time_source: str = "log_time"
    time_column: str = "time"
    rate_hz: float | None = None
    max_gap_s: float | None = None
    source: str = "<dict>"
    #: how a channel slower than the grid is put on it: "cubic" (spline, default) | "linear"
    interpolation: str = "cubic"
    #: the unit of a numeric time column of a table: "s" (default), "ms", "us", "ns"
    time_unit: str | None = None
    #: the IANA time zone of the logging PC's wall clock that BLF and ASC start times state
    #: (``[recording] timezone``; None: unknown, the wall clock shown as if UTC)
    timezone: str | None = None
    #: match every 29-bit message of the DBC(s) by J1939 PGN (``j1939 = true``), as if the
    #: DBC said ``ProtocolType "J1939"``
    j1939: bool = False

    @property
    def sources(self) -> list[str]:
        """The mapped source names, in channel order."""
        return [c.source for c in self.channels.values()]

    def j1939_match(self) -> bool | frozenset[str]:
        """What the DBC decoder matches by J1939 PGN beyond what the DBC marks
        (:class:`~pipelines.recordings.io.can.dbc.CanDecoder`'s ``j1939``): every 29-bit
        message with ``j1939 = true``, else the messages of channels that pick a sender
        (``source_address``)."""
        if self.j1939:
            return True
        return frozenset(c.source.rpartition(".")[0].rpartition(":")[2]
                         for c in self.channels.values() if c.source_address is not None)

    def with_dbc(self, dbc: list[str]) -> SignalMap:
        """A copy whose DBC list is replaced (``--dbc`` on the command line)."""
        return dataclasses.replace(self, dbc=tuple(dbc))


def _num(v: Any, where: str, source: str, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ConfigError(f"expected a number, found {v!r}", field=where, source=source)
    x = float(v)
    if not math.isfinite(x) or (positive and x <= 0):
        raise ConfigError(f"expected a {'positive ' if positive else ''}finite number, "
                          f"found {v!r}", field=where, source=source)
    return x


def _bool(v: Any, where: str, source: str) -> bool:
    if not isinstance(v, bool):
        raise ConfigError(f"expected true or false, found {v!r}", field=where, source=source)
    return v


def _source_address(v: Any, where: str, source: str) -> int | None:
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= 255:
        raise ConfigError(f"expected a J1939 source address, an integer 0-255 (e.g. 0 or "
                          f"0x00), found {v!r}", field=where, source=source)
    return v


def _table(data: dict[str, Any], key: str, source: str) -> dict[str, Any]:
    v = data.get(key, {})
    if not isinstance(v, dict):
        raise ConfigError(f"expected a table [{key}], found {v!r}", field=key, source=source)
    return v


#: the grid rates accepted, Hz
MIN_RATE_HZ, MAX_RATE_HZ = 0.01, 200_000.0


def _unknown(keys: set[str], known: set[str], where: str, source: str) -> None:
    for k in sorted(keys - known):
        close = difflib.get_close_matches(k, sorted(known), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ConfigError(f"unknown key {k!r}{hint}; known keys: {', '.join(sorted(known))}",
                          field=f"{where}{k}", source=source)


def signal_map_from_dict(data: dict[str, Any], source: str = "<dict>",
                         base: Path | None = None) -> SignalMap:
    """Validate a parsed ``signals.toml``.

    Parameters
    ----------
    data : dict
        The parsed TOML.
    source : str
        The file name (for messages).
    base : Path, optional
        Folder that relative DBC paths are resolved against (the file's folder).
    """
    problems: list[ConfigError] = []
    try:
        _unknown(set(data), _TOP_KEYS, "", source)
    except ConfigError as exc:
        problems.append(exc)
    chans = data.get("channels")
    if not isinstance(chans, dict) or not chans:
        raise ConfigError("no [channels.*] tables: map at least one of "
                          f"{', '.join(CANONICAL)}", field="channels", source=source)
    out: dict[str, ChannelSpec] = {}
    for name, spec in chans.items():
        try:
            out[name] = _channel_spec(name, spec, source)
        except ConfigError as exc:  # every channel's problem is reported at once
            problems.append(exc)
    try:
        rest = _settings(data, source, base)
    except ConfigError as exc:
        problems.append(exc)
    if len(problems) == 1:
        raise problems[0]
    if problems:
        lines = [str(e).removeprefix(f"{source}: ") for e in problems]
        raise ConfigError(f"{len(problems)} problems:\n" + "\n".join(f"  - {ln}" for ln in lines),
                          source=source)
    return SignalMap(out, *rest)


def _channel_spec(name: str, spec: Any, source: str) -> ChannelSpec:
    """One ``[channels.NAME]`` table, validated."""
    where = f"channels.{name}"
    if name not in CANONICAL:
        close = difflib.get_close_matches(name, CANONICAL, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ConfigError(f"unknown channel {name!r}{hint}; canonical channels: "
                          f"{', '.join(CANONICAL)}", field=where, source=source)
    if not isinstance(spec, dict):
        raise ConfigError("expected a table with source = ...", field=where, source=source)
    _unknown(set(spec), _CH_KEYS, where + ".", source)
    src = spec.get("source")
    if not isinstance(src, str) or not src.strip():
        raise ConfigError("missing source (\"Message.Signal\", \"/topic.field\" or a "
                          "column name)", field=where + ".source", source=source)
    unit = spec.get("unit")
    if unit is not None and not isinstance(unit, str):
        raise ConfigError(f"expected a unit name, found {unit!r}", field=where + ".unit",
                          source=source)
    ch = ChannelSpec(
        name=name, source=src.strip(), unit=unit,
        ratio=_num(spec.get("ratio", 1.0), where + ".ratio", source, positive=True),
        scale=_num(spec.get("scale", 1.0), where + ".scale", source),
        source_address=_source_address(spec.get("source_address"),
                                       where + ".source_address", source),
        state=_bool(spec.get("state", False), where + ".state", source),
        reference_torque=(None if spec.get("reference_torque") is None else _num(
            spec["reference_torque"], where + ".reference_torque", source, positive=True)),
    )
    if ch.scale == 0:
        raise ConfigError("scale must not be zero", field=where + ".scale", source=source)
    if ch.reference_torque is not None and ch.quantity != "torque":
        raise ConfigError("reference_torque belongs to a torque channel in unit '%'",
                          field=where + ".reference_torque", source=source)
    if unit is not None and ch.is_percent(unit):
        if ch.quantity != "torque":
            raise ConfigError(f"unit {unit!r} (percent of the engine's reference torque) is "
                              f"for torque channels; {name} is a {ch.quantity}",
                              field=f"{where}.unit", source=source)
    elif unit is not None:
        try:
            si_factor(unit, ch.quantity, where=f"{where}.unit")
        except ConfigError as exc:
            raise ConfigError(str(exc).split(": ", 1)[1], field=f"{where}.unit",
                              source=source) from None
    return ch


def _settings(data: dict[str, Any], source: str, base: Path | None
              ) -> tuple[tuple[str, ...], dict[str, tuple[str, ...]], str, str, float | None,
                         float | None, str, str, str | None, str | None, bool]:
    """The map's settings beside the channels: DBC lists, MCAP, table and resampling."""
    def paths(v: Any, where: str) -> tuple[str, ...]:
        items = [v] if isinstance(v, str) else v
        if not isinstance(items, list) or not all(isinstance(p, str) for p in items):
            raise ConfigError("expected a file name or a list of file names", field=where,
                              source=source)
        return tuple(str((base / p) if base is not None and not os.path.isabs(p) else p)
                     for p in items)

    dbc = paths(data["dbc"], "dbc") if "dbc" in data else ()
    per_bus: dict[str, tuple[str, ...]] = {}
    if "dbc_per_bus" in data:
        if not isinstance(data["dbc_per_bus"], dict):
            raise ConfigError("expected a table bus = [files]", field="dbc_per_bus",
                              source=source)
        per_bus = {str(b): paths(v, f"dbc_per_bus.{b}") for b, v in data["dbc_per_bus"].items()}
    mc = _table(data, "mcap", source)
    _unknown(set(mc), {"time_source"}, "mcap.", source)
    ts = mc.get("time_source", "log_time")
    if ts not in TIME_SOURCES:
        raise ConfigError(f"expected one of {', '.join(TIME_SOURCES)}, found {ts!r}",
                          field="mcap.time_source", source=source)
    tb = _table(data, "table", source)
    _unknown(set(tb), {"time_column", "time_unit"}, "table.", source)
    tu = tb.get("time_unit")
    if tu is not None and tu not in ("s", "ms", "us", "ns"):
        raise ConfigError(f"expected one of s, ms, us, ns, found {tu!r}",
                          field="table.time_unit", source=source)
    rs = _table(data, "resample", source)
    _unknown(set(rs), {"rate_hz", "max_gap_s", "interpolation"}, "resample.", source)
    interp = rs.get("interpolation", "cubic")
    if interp not in ("cubic", "linear"):
        raise ConfigError(f"expected 'cubic' or 'linear', found {interp!r}",
                          field="resample.interpolation", source=source)
    rate = None if "rate_hz" not in rs else _num(rs["rate_hz"], "resample.rate_hz", source,
                                                  positive=True)
    if rate is not None and not MIN_RATE_HZ <= rate <= MAX_RATE_HZ:
        raise ConfigError(f"expected a grid rate from {MIN_RATE_HZ:g} Hz to {MAX_RATE_HZ:g} Hz, "
                          f"found {rate:g}", field="resample.rate_hz", source=source)
    gap = None if "max_gap_s" not in rs else _num(rs["max_gap_s"], "resample.max_gap_s",
                                                   source, positive=True)
    rc = _table(data, "recording", source)
    _unknown(set(rc), {"timezone"}, "recording.", source)
    tz = rc.get("timezone")
    if tz is not None:
        import zoneinfo

        try:
            zoneinfo.ZoneInfo(str(tz))
        except (zoneinfo.ZoneInfoNotFoundError, ValueError):
            raise ConfigError(f"unknown time zone {tz!r}; expected an IANA name such as "
                              "\"Europe/Berlin\" or \"UTC\"", field="recording.timezone",
                              source=source) from None
    return (dbc, per_bus, str(ts), str(tb.get("time_column", "time")), rate, gap, source,
            str(interp), tu, None if tz is None else str(tz),
            _bool(data.get("j1939", False), "j1939", source))


def load_signal_map(path: str | os.PathLike[str]) -> SignalMap:
    """Read and validate a ``signals.toml`` file (DBC paths relative to its folder)."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError("no such channel-map file (create one with `ptoid init-signals`)",
                          source=str(p))
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        bad = exc.object[exc.start:exc.start + 1]
        raise ConfigError(f"not UTF-8 text (byte {exc.start}: {bad!r}); save the channel map "
                          "as UTF-8", source=str(p)) from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"invalid TOML: {exc}", source=str(p)) from None
    return signal_map_from_dict(data, source=str(p), base=p.parent)


TEMPLATE = '''# ptoid channel map: which recorded source feeds which canonical channel.
# Canonical channels (SI inside, referred to the p.t.o. shaft):
#   torque (shaft torque, positive when driving the machine), speed_in (drive side),
#   speed_out (machine side); optional angle_in, angle_out, load_torque, drive_torque.
# `ptoid channels RECORDING [--dbc FILE]` lists what a recording contains.

# `ptoid init-signals RECORDING [--dbc FILE]` proposes a map from a recording's own sources.
# CAN recordings: the DBC file(s), relative to this file (or [dbc_per_bus] bus = [files])
dbc = ["{dbc}"]

[mcap]
time_source = "log_time"        # log_time | publish_time | header

[table]
time_column = "time"            # CSV/Parquet: seconds or datetime

[resample]
rate_hz = 1000.0                # uniform output grid
# max_gap_s = 0.05              # gaps longer than this stay NaN (default: 3 source intervals)

[channels.torque]
source = "{torque}"             # "Message.Signal" (CAN), "/topic.field" (MCAP) or a column
unit = "N·m"                    # N·m, kN·m; default: the DBC's unit
# scale = -1.0                  # reversed sensor

[channels.speed_in]
source = "{speed_in}"
unit = "rpm"                    # rpm, rad/s, deg/s, rev/s
ratio = {ratio_in}              # sensed speed / p.t.o. speed (engine: n_e, e.g. 3.52)

[channels.speed_out]
source = "{speed_out}"
unit = "rpm"
ratio = 1.0

# [channels.load_torque]
# source = "PtoTorque.LoadTorque"
# unit = "N·m"
'''


def template(kind: str = "can") -> str:
    """A commented ``signals.toml`` template for a CAN, MCAP or table recording."""
    if kind == "can":
        # the names of the shipped data/dbc/ptoid_synthetic.dbc; `ptoid init-signals
        # RECORDING --dbc FILE` proposes those of a recording instead
        return TEMPLATE.format(dbc="EDIT-path-to-your.dbc", torque="PtoTorque.ShaftTorque",
                               speed_in="EEC1.EngSpeed", speed_out="RearPTO.RearPTOSpeed",
                               ratio_in="3.52")
    if kind == "mcap":
        return TEMPLATE.format(dbc="", torque="/rig/torque.value",
                               speed_in="/rig/speed_in.value", speed_out="/rig/speed_out.value",
                               ratio_in="1.0").replace('dbc = [""]', '# dbc = []')
    if kind == "table":
        return TEMPLATE.format(dbc="", torque="torque", speed_in="speed_in",
                               speed_out="speed_out", ratio_in="1.0").replace(
            'dbc = [""]', '# dbc = []')
    raise ConfigError(f"template kind must be can, mcap or table, found {kind!r}",
                      field="--kind")
