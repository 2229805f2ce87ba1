"""``ptoid init-signals [RECORDING] [--dbc F] [--out MAP]``: a channel map to start from.

With a recording, the map is proposed from the sources it holds
(:mod:`pipelines.recordings.propose`): for a CAN log the DBC's signals of the messages on
the bus (``--dbc``, written relative to the map), for MCAP the numeric fields with their
channel's unit, for a table the numeric columns with their ``name [unit]`` header. The map
is written beside the recording as its sidecar ``RECORDING.signals.toml`` (which every
command then finds), read back and checked. Without a recording, ``--kind`` writes a
commented template to edit.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sim.errors import ConfigError

if TYPE_CHECKING:
    import pandas as pd

    from pipelines.recordings.propose import Source


def register(subparsers: Any) -> None:
    """Add the ``init-signals`` sub-command."""
    p = subparsers.add_parser(
        "init-signals", help="propose a channel map from a recording (or write a template)",
        description="Propose a signals.toml from the sources a recording holds: the torque "
                    "and speed sources by unit and name, every alternative as a comment.")
    p.add_argument("recording", nargs="?", metavar="RECORDING",
                   help="CAN log, MCAP file or CSV/Parquet table to propose the map from")
    p.add_argument("--dbc", action="append", default=[], metavar="FILE",
                   help="DBC file(s) of a CAN recording (repeatable)")
    p.add_argument("--kind", choices=("can", "mcap", "table"), default=None,
                   help="without RECORDING: the kind of template to write (default can)")
    p.add_argument("--out", default=None, metavar="FILE",
                   help="the map to write (default: RECORDING.signals.toml beside the "
                        "recording, or signals.toml)")
    p.add_argument("--force", action="store_true", help="overwrite an existing file")
    p.set_defaults(func=run)


def _can_sources(listing: pd.DataFrame) -> list[Source]:
    from pipelines.recordings.propose import Source

    out = []
    for r in listing.to_dict("records"):
        if not r.get("known", True) or not isinstance(r.get("name"), str) or not r["name"]:
            continue
        sas = tuple(int(x, 16) for x in str(r.get("source_addresses") or "").replace(
            ",", " ").split() if x.startswith("0x"))
        out.append(Source(r["name"], str(r.get("unit") or ""), float(r.get("rate_hz",
                                                                            math.nan)),
                             int(r.get("count", 0)), bool(r.get("is_state", False)), sas))
    return out


def _mcap_units(path: Path) -> dict[str, str]:
    """Field source → unit from the MCAP channels' metadata (``unit``, or a ``units`` JSON
    object by field name)."""
    from mcap.reader import make_reader

    units: dict[str, str] = {}
    with open(path, "rb") as fh:
        summary = make_reader(fh).get_summary()
    if summary is None:
        return units
    for ch in summary.channels.values():
        meta = dict(ch.metadata or {})
        if meta.get("unit"):
            units[ch.topic] = str(meta["unit"])
        if meta.get("units"):
            try:
                for k, v in json.loads(meta["units"]).items():
                    units[f"{ch.topic}.{k}"] = str(v)
            except (ValueError, AttributeError):
                pass
    return units


def _mcap_sources(path: Path, listing: pd.DataFrame) -> list[Source]:
    from pipelines.recordings.propose import Source

    units = _mcap_units(path)
    out = []
    for r in listing.to_dict("records"):
        src = str(r.get("source", ""))
        if r.get("kind") not in ("scalar", "array") or src.endswith((".sec", ".nanosec")):
            continue
        unit = units.get(src) or units.get(f"{r.get('topic')}.{r.get('field')}") or \
            units.get(str(r.get("topic")), "")
        out.append(Source(src, unit, float(r.get("samples_per_s", math.nan)),
                             int(r.get("messages", 0))))
    return out


def _table_sources(listing: pd.DataFrame) -> list[Source]:
    from pipelines.recordings.propose import Source

    return [Source(str(r["name"]), str(r.get("unit") or ""), float(r.get("rate_hz",
                                                                             math.nan)),
                      int(r.get("count", 0)))
            for r in listing.to_dict("records") if r.get("kind") == "numeric"]


def run(args: argparse.Namespace) -> int:
    """Write the proposed map (or the template)."""
    from pipelines.recordings.signals import load_signal_map, template

    if args.recording is None:
        out = Path(args.out or "signals.toml")
        if out.exists() and not args.force:
            raise ConfigError("exists already (use --force to overwrite)", source=str(out))
        out.write_text(template(args.kind or "can"), encoding="utf-8")
        print(f"wrote {out}: a template; edit the sources (see `ptoid channels RECORDING`), "
              "or let `ptoid init-signals RECORDING` propose them")
        return 0
    from pipelines.cli.channels import contents
    from pipelines.recordings.ingest import recording_kind
    from pipelines.recordings.propose import propose, render

    rec = Path(args.recording)
    if not rec.is_file():
        raise ConfigError("no such recording", source=str(rec))
    if args.kind is not None:
        raise ConfigError("--kind is for a template without RECORDING; the recording's own "
                          "kind is used", field="--kind")
    kind = recording_kind(rec)
    if kind == "can" and not args.dbc:
        raise ConfigError("a CAN recording needs its DBC to name its signals: give --dbc FILE "
                          "(repeatable)", field="--dbc", source=str(rec))
    for d in args.dbc:
        if not Path(d).is_file():
            raise ConfigError("no such DBC file", field="--dbc", source=str(d))
    out = Path(args.out) if args.out else rec.with_name(rec.name + ".signals.toml")
    if out.exists() and not args.force:
        raise ConfigError("exists already (use --force to overwrite, or --out FILE)",
                          source=str(out))
    listing = contents(rec, list(args.dbc))
    cands = (_can_sources(listing) if kind == "can" else
             _mcap_sources(rec, listing) if kind == "mcap" else
             _table_sources(listing))
    prop = propose(cands, angles=kind != "can")
    out.write_text(render(prop, recording=rec, kind=kind, dbc=args.dbc, map_path=out),
                   encoding="utf-8")
    load_signal_map(out)  # what was written reads back
    measured = _measure_engine_ratio(rec, out, prop)
    print(f"wrote {out}, proposed from {len(cands)} source(s) of {rec.name}:")
    for ch, c in prop.chosen.items():
        print(f"  {ch:<12} ← {c.describe()}")
    for n in prop.notes:
        print(f"  note: {n}")
    if measured is not None:
        print(f"  speed_in is the engine speed: ratio = {measured:.4g}, measured as the mean "
              "engine / machine speed of the record (CHECK it against the p.t.o. gear ratio)")
    missing = [ch for ch, c in prop.chosen.items() if not c.unit]
    if missing:
        print(f"  give the unit of {', '.join(missing)} in {out.name}: {rec.name} states none "
              "(units are never guessed)")
    print("  every alternative is listed as a comment under its channel")
    return 0


def _measure_engine_ratio(rec: Path, out: Path, prop: Any) -> float | None:
    """When speed_in is an engine speed, its ratio to the p.t.o. speed is measured from the
    record (the mean engine speed over the mean machine-side speed: the shaft's twist rate
    averages out) and written into the map with a CHECK comment; None otherwise."""
    import numpy as np

    from pipelines.recordings.ingest import ingest
    from pipelines.recordings.io.frames import RecordingError

    c = prop.chosen.get("speed_in")
    if c is None or "speed_out" not in prop.chosen or not ({"eng", "engine"} & set(c.words)):
        return None
    try:
        table = ingest(rec, out).table
    except (RecordingError, ConfigError):
        return None
    a = table["speed_in"].to_numpy(dtype=float)
    b = table["speed_out"].to_numpy(dtype=float)
    ok = np.isfinite(a) & np.isfinite(b) & (np.abs(b) > 1.0)
    if np.count_nonzero(ok) < 100:
        return None
    ratio = float(np.mean(a[ok]) / np.mean(b[ok]))
    if not (np.isfinite(ratio) and ratio > 0):
        return None
    text = out.read_text(encoding="utf-8")
    old = "ratio = 1.0   # CHECK: engine speed / p.t.o. speed (the p.t.o. gear ratio, e.g. 3.52)"
    new = (f"ratio = {ratio:.4g}   # CHECK: engine speed / p.t.o. speed, measured as the "
           "record's mean engine / machine speed (the p.t.o. gear ratio)")
    out.write_text(text.replace(old, new, 1), encoding="utf-8")
    return ratio

