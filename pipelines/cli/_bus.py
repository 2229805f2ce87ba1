"""The bus settings of ``ptoid monitor`` and ``ptoid replay``: bitrate, CAN FD data bitrate,
and a python-can configuration file (``--can-config``), as python-can's own tools take them.

No imports beyond the standard library: the CLI registers the options at once.
"""

from __future__ import annotations

import argparse
import configparser
from pathlib import Path
from typing import Any

from sim.errors import PtoidError


def add_bus_options(p: argparse.ArgumentParser) -> None:
    """Add ``--bitrate``, ``--fd``, ``--data-bitrate`` and ``--can-config``."""
    p.add_argument("--bitrate", type=int, metavar="BIT/S",
                   help="nominal bitrate, bit/s (e.g. 250000 for ISOBUS/J1939; default: the "
                        "interface's or the config file's)")
    p.add_argument("--fd", action="store_true", help="open the bus in CAN FD mode")
    p.add_argument("--data-bitrate", type=int, metavar="BIT/S",
                   help="CAN FD data-phase bitrate, bit/s (with --fd)")
    p.add_argument("--can-config", metavar="FILE",
                   help="a python-can configuration file ([default] section: bitrate, "
                        "fd, data_bitrate, ... for the bus; --interface and --channel are "
                        "given here); the options given here win")


def bus_settings(args: argparse.Namespace) -> dict[str, Any]:
    """The keyword arguments for ``can.Bus`` from the options and ``--can-config`` (its
    ``interface`` and ``channel`` are left to ``--interface``/``--channel``)."""
    out: dict[str, Any] = {}
    if getattr(args, "can_config", None):
        path = Path(args.can_config)
        cp = configparser.ConfigParser()
        try:
            read = cp.read(path, encoding="utf-8")
        except (configparser.Error, UnicodeDecodeError) as exc:
            raise PtoidError(f"--can-config {path}: not a python-can configuration file "
                             f"({exc})") from None
        if not read:
            raise PtoidError(f"--can-config {path}: no such file")
        if "default" not in cp:
            raise PtoidError(f"--can-config {path}: no [default] section (python-can's "
                             "configuration format)")
        for k, v in cp["default"].items():
            if k in ("interface", "channel"):  # those come from --interface / --channel
                continue
            out[k] = int(v) if v.isdigit() else {"true": True, "false": False}.get(v.lower(), v)
    if getattr(args, "bitrate", None) is not None:
        out["bitrate"] = _rate("--bitrate", args.bitrate)
    if getattr(args, "fd", False):
        out["fd"] = True
    if getattr(args, "data_bitrate", None) is not None:
        if not out.get("fd"):
            raise PtoidError("--data-bitrate is the CAN FD data phase: give --fd as well")
        out["data_bitrate"] = _rate("--data-bitrate", args.data_bitrate)
    return out


def _rate(opt: str, v: int) -> int:
    if not 5_000 <= v <= 12_000_000:
        raise PtoidError(f"{opt} {v}: expected a bitrate from 5000 to 12000000 bit/s")
    return v
