"""The bus settings of ``ptoid monitor`` and ``ptoid replay``: bitrate, CAN FD data bitrate,
and python-can's own configuration (files and environment), as python-can's tools take them.

Sources, the first that gives a setting wins:

1. the options ``--bitrate``, ``--fd``, ``--data-bitrate``, ``--interface``, ``--channel``;
2. ``--bus-config FILE`` (``--can-config`` is the same option): a python-can configuration
   file, its ``[default]`` section or the ``--bus-context`` one;
3. python-can's environment: ``CAN_INTERFACE``, ``CAN_CHANNEL``, ``CAN_BITRATE`` and the JSON
   of ``CAN_CONFIG`` (with ``_<context>`` appended under ``--bus-context``);
4. python-can's configuration files (``~/can.conf``, ``/etc/can.conf``, ``~/.can``,
   ``~/.canrc``: :data:`can.util.CONFIG_FILES`).

An explicit file beats the environment (python-can's ``load_config`` puts the environment
first, also before a file it is given; a file named on the command line is meant). Values
from files and variables are text, read as python-can reads them (``fd = False`` is false,
digits are numbers); the bitrates are checked (5 kbit/s to 12 Mbit/s).

Only the standard library at import: the CLI registers the options at once; python-can is
imported when a bus is opened.
"""

from __future__ import annotations

import argparse
import configparser
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sim.errors import PtoidError

#: the settings whose origin the messages name
_NAMED = ("bitrate", "fd", "data_bitrate")


def add_bus_options(p: argparse.ArgumentParser) -> None:
    """Add ``--bitrate``, ``--fd``, ``--data-bitrate``, ``--bus-config`` (alias
    ``--can-config``) and ``--bus-context``."""
    p.add_argument("--bitrate", type=int, metavar="BIT/S",
                   help="nominal bitrate, bit/s (e.g. 250000 for ISOBUS/J1939; default: "
                        "--bus-config, python-can's CAN_BITRATE or config file, else the "
                        "interface's own)")
    p.add_argument("--fd", action="store_true", help="open the bus in CAN FD mode")
    p.add_argument("--data-bitrate", type=int, metavar="BIT/S",
                   help="CAN FD data-phase bitrate, bit/s (with --fd)")
    p.add_argument("--bus-config", "--can-config", dest="bus_config", metavar="FILE",
                   help="a python-can configuration file ([default] section: interface, "
                        "channel, bitrate, fd, data_bitrate, ...); the options given here "
                        "win; without it python-can's environment (CAN_INTERFACE, "
                        "CAN_CHANNEL, CAN_BITRATE, CAN_CONFIG) and files (~/.canrc ...) are "
                        "read")
    p.add_argument("--bus-context", metavar="NAME",
                   help="the section of the configuration file, and the suffix of the CAN_* "
                        "variables, to read (python-can's context; default: [default])")


@dataclass
class BusSetup:
    """Where and how to open the bus, and where each setting came from.

    Attributes
    ----------
    interface, channel : str or None
        python-can interface and channel (None: not given anywhere).
    kwargs : dict
        The other keyword arguments of ``can.Bus`` (``bitrate`` in bit/s, ``fd``,
        ``data_bitrate`` in bit/s, interface-specific ones).
    origin : dict
        Setting name -> where it came from (``"--bitrate"``, ``"can.ini"``,
        ``"CAN_BITRATE"``, ``"~/.canrc"``...).
    """

    interface: str | None
    channel: str | None
    kwargs: dict[str, Any] = field(default_factory=dict)
    origin: dict[str, str] = field(default_factory=dict)

    def bitrate_note(self) -> str:
        """``the bus was opened at 250000 bit/s (--bitrate)``, or that no bitrate was given:
        for the dead-bus message (a wrong bitrate sees nothing)."""
        rate = self.kwargs.get("bitrate")
        if rate is None:
            text = ("the bus was opened at the interface's own bitrate (none given): an "
                    "ISOBUS/J1939 bus runs at 250000 bit/s, give --bitrate 250000")
        else:
            text = (f"the bus was opened at {int(rate)} bit/s ({self.origin['bitrate']}); "
                    "a bus at another bitrate is not seen")
        if self.kwargs.get("fd"):
            data = self.kwargs.get("data_bitrate")
            text += (f", CAN FD data phase {int(data)} bit/s ({self.origin['data_bitrate']})"
                     if data is not None else ", CAN FD without a data bitrate")
        return text


def bus_settings(args: argparse.Namespace) -> dict[str, Any]:
    """The keyword arguments for ``can.Bus`` (interface and channel left out: those are
    :func:`bus_setup`'s)."""
    return bus_setup(args).kwargs


def bus_setup(args: argparse.Namespace) -> BusSetup:
    """Interface, channel and keyword arguments from the options and python-can's
    configuration (see the module docstring for the order).

    Raises
    ------
    PtoidError
        A missing or unreadable ``--bus-config``, a section that is not there, an invalid
        value (one line naming the option, the file or the variable).
    """
    context = getattr(args, "bus_context", None)
    section = context or "default"
    layers: list[tuple[str, dict[str, Any]]] = []
    # 1. the options
    opts: dict[str, Any] = {}
    for key in ("interface", "channel"):
        if getattr(args, key, None) is not None:
            opts[key] = getattr(args, key)
    if getattr(args, "bitrate", None) is not None:
        opts["bitrate"] = _rate("--bitrate", args.bitrate)
    if getattr(args, "fd", False):
        opts["fd"] = True
    if getattr(args, "data_bitrate", None) is not None:
        opts["data_bitrate"] = _rate("--data-bitrate", args.data_bitrate)
    layers.append(("option", opts))
    # 2. --bus-config FILE
    path = getattr(args, "bus_config", None)
    if path:
        layers.append((Path(path).name, _file(Path(path), section, explicit=True)))
    # 3. python-can's environment, 4. its configuration files
    layers.append(("environment", _environment(context)))
    layers.append(("python-can config", _default_files(section)))
    merged: dict[str, Any] = {}
    origin: dict[str, str] = {}
    for name, layer in layers:
        for key, value in layer.items():
            if key in merged:
                continue
            merged[key] = value
            origin[key] = (f"--{key.replace('_', '-')}" if name == "option"
                           else value.origin if isinstance(value, _Sourced) else name)
    values = {k: (v.value if isinstance(v, _Sourced) else v) for k, v in merged.items()}
    for key in ("bitrate", "data_bitrate"):
        if key in values and origin[key] != f"--{key.replace('_', '-')}":
            values[key] = _rate(origin[key], _int(values[key], key, origin[key]))
    if "fd" in values:
        values["fd"] = _bool(values["fd"], "fd", origin["fd"])
    if "data_bitrate" in values and not values.get("fd"):
        where = origin["data_bitrate"]
        raise PtoidError("--data-bitrate is the CAN FD data phase: give --fd as well"
                         if where.startswith("--") else
                         f"{where}: data_bitrate without fd = true (the CAN FD data phase)")
    for key, value in list(values.items()):  # the interface's own settings, from text
        if key not in _NAMED and key not in ("interface", "channel") and isinstance(
                merged[key], _Sourced) and isinstance(value, str):
            values[key] = (int(value) if value.isdigit() else
                           {"true": True, "false": False}.get(value.lower(), value))
    interface = values.pop("interface", None)
    channel = values.pop("channel", None)
    values.pop("bustype", None)  # python-can's old name of the interface
    return BusSetup(None if interface is None else str(interface),
                    None if channel is None else str(channel), values,
                    {k: origin[k] for k in values if k in _NAMED} | (
                        {"interface": origin["interface"]} if interface is not None else {}))


@dataclass
class _Sourced:
    """A value and the file or variable it came from."""

    value: Any
    origin: str


def _file(path: Path, section: str, *, explicit: bool) -> dict[str, Any]:
    cp = configparser.ConfigParser()
    cp.optionxform = str  # type: ignore[assignment,method-assign]  # python-can keeps case
    try:
        read = cp.read(path, encoding="utf-8")
    except (configparser.Error, UnicodeDecodeError) as exc:
        first = str(exc).splitlines()[0]
        raise PtoidError(f"--bus-config {path}: not a python-can configuration file "
                         f"({first})") from None
    if not read:
        raise PtoidError(f"--bus-config {path}: no such file")
    if section not in cp:
        raise PtoidError(f"--bus-config {path}: no [{section}] section (python-can's "
                         "configuration format"
                         + (f"; sections: {', '.join(cp.sections())}" if cp.sections() else "")
                         + ")")
    return {k: _Sourced(v, path.name) for k, v in cp[section].items()}


def _default_files(section: str) -> dict[str, Any]:
    """python-can's own configuration files (the first file that has a value wins, as
    ``configparser`` reads them in order, later files overriding earlier ones)."""
    import can.util  # light: python-can's util module

    out: dict[str, Any] = {}
    for name in can.util.CONFIG_FILES:
        p = Path(os.path.expanduser(name))
        if not p.is_file():
            continue
        cp = configparser.ConfigParser()
        cp.optionxform = str  # type: ignore[assignment,method-assign]
        try:
            cp.read(p, encoding="utf-8")
        except (configparser.Error, UnicodeDecodeError) as exc:
            first = str(exc).splitlines()[0]
            raise PtoidError(f"{p}: python-can's configuration file is not readable "
                             f"({first})") from None
        if section in cp:
            out.update({k: _Sourced(v, name) for k, v in cp[section].items()})
    return out


def _environment(context: str | None) -> dict[str, Any]:
    """python-can's variables (``can.util.load_environment_config``'s names)."""
    suffix = f"_{context}" if context else ""
    out: dict[str, Any] = {}
    raw = os.environ.get(f"CAN_CONFIG{suffix}")
    if raw:
        try:
            cfg = json.loads(raw)
        except json.JSONDecodeError as exc:
            raise PtoidError(f"CAN_CONFIG{suffix}: not JSON ({exc.msg} at character "
                             f"{exc.pos})") from None
        if not isinstance(cfg, dict):
            raise PtoidError(f"CAN_CONFIG{suffix}: expected a JSON object of bus settings")
        out.update({k: _Sourced(v, f"CAN_CONFIG{suffix}") for k, v in cfg.items()})
    for key, var in (("interface", "CAN_INTERFACE"), ("channel", "CAN_CHANNEL"),
                     ("bitrate", "CAN_BITRATE")):
        value = os.environ.get(var + suffix)
        if value:
            out[key] = _Sourced(value, var + suffix)
    return out


def _int(v: Any, key: str, where: str) -> int:
    if isinstance(v, bool):
        raise PtoidError(f"{where}: {key} = {v!r}: expected bit/s")
    try:
        return int(str(v).strip())
    except ValueError:
        raise PtoidError(f"{where}: {key} = {v!r}: expected an integer bit/s, e.g. "
                         "250000") from None


def _bool(v: Any, key: str, where: str) -> bool:
    if isinstance(v, bool):
        return v
    text = str(v).strip().lower()
    if text in ("1", "true", "yes", "on"):
        return True
    if text in ("0", "false", "no", "off"):
        return False
    raise PtoidError(f"{where}: {key} = {v!r}: expected true or false")


def _rate(opt: str, v: int) -> int:
    if not 5_000 <= v <= 12_000_000:
        raise PtoidError(f"{opt} {v}: expected a bitrate from 5000 to 12000000 bit/s")
    return v
