"""``ptoid channels RECORDING [--dbc F]``: what a recording contains, to write the map.

CAN ids are shown in hex (``0x18FEF100``; extended ids with 8 digits, standard ones with 3)
with the J1939 parameter group number and source address of every extended id; the first
and last frame times in seconds from the recording's first frame, with the recording's
absolute start (UTC, ISO 8601) on the line above the table when the file states one.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sim.errors import ConfigError

if TYPE_CHECKING:
    import pandas as pd

    from pipelines.recordings.io.frames import FrameTable

#: timestamps above this (ns, 1980-01-01 UTC) are taken as absolute UTC times
ABSOLUTE_NS = 315_532_800 * 10**9


def register(subparsers: Any) -> None:
    """Add the ``channels`` sub-command."""
    p = subparsers.add_parser(
        "channels", help="list the messages/signals, topics/fields or columns of a recording")
    p.add_argument("recording", metavar="RECORDING")
    p.add_argument("--dbc", action="append", default=[], metavar="FILE",
                   help="DBC file(s) for a CAN recording (repeatable)")
    p.add_argument("--csv", metavar="FILE", help="also write the listing as CSV")
    p.set_defaults(func=run)


def can_id_text(arbitration_id: int, extended: bool) -> str:
    """A CAN id as hex: ``0x18FEF100`` (extended, 8 digits) or ``0x100`` (standard).

    Examples
    --------
    >>> can_id_text(0x18FEF100, True), can_id_text(0x100, False)
    ('0x18FEF100', '0x100')
    """
    return f"0x{arbitration_id:08X}" if extended else f"0x{arbitration_id:03X}"


def j1939_fields(arbitration_id: int) -> tuple[int, int, int | None]:
    """PGN, source address and (PDU1 only) destination address of a 29-bit id.

    PDU1 (PF < 240): the PS byte is the destination address and not part of the PGN; PDU2:
    PS is part of the PGN (J1939-21).

    Examples
    --------
    >>> j1939_fields(0x18FEF100)
    (65265, 0, None)
    >>> j1939_fields(0x0CEA00FE)
    (59904, 254, 0)
    """
    sa = arbitration_id & 0xFF
    ps = (arbitration_id >> 8) & 0xFF
    pf = (arbitration_id >> 16) & 0xFF
    dp = (arbitration_id >> 24) & 0x3  # EDP and DP
    if pf < 240:
        return (dp << 16) | (pf << 8), sa, ps
    return (dp << 16) | (pf << 8) | ps, sa, None


def pgn_text(arbitration_id: int, extended: bool) -> str:
    """``65265 (0xFEF1)`` for an extended id, ``""`` for a standard one (no J1939 PGN)."""
    if not extended:
        return ""
    pgn, _sa, da = j1939_fields(arbitration_id)
    return f"{pgn} (0x{pgn:04X})" + (f" to 0x{da:02X}" if da is not None else "")


def start_text(first_ns: int) -> str:
    """The recording's start as UTC ISO 8601, or a note when its times are relative."""
    import datetime as dt

    if first_ns < ABSOLUTE_NS:
        return "recording start: not stated by the file (times from its first frame)"
    t = dt.datetime.fromtimestamp(first_ns // 10**9, tz=dt.UTC)
    frac = f"{first_ns % 10**9:09d}"[:6]
    return f"recording start: {t:%Y-%m-%dT%H:%M:%S}.{frac}Z (UTC); times in s from it"


def _extended_of(frames: FrameTable) -> dict[int, bool]:
    import numpy as np

    pairs = np.unique(np.stack([frames.arbitration_id.astype(np.int64),
                                frames.is_extended.astype(np.int64)]), axis=1)
    return {int(i): bool(e) for i, e in pairs.T}


def _raw_listing(frames: FrameTable) -> pd.DataFrame:
    import numpy as np
    import pandas as pd

    df = pd.DataFrame({"id": frames.arbitration_id.astype(np.int64),
                       "ext": frames.is_extended.astype(bool),
                       "t": frames.timestamp.astype(np.int64)})
    t0 = int(df.t.min()) if len(df) else 0
    dur = max((df.t.max() - t0) / 1e9, 1e-9) if len(df) else 1.0
    g = (df.groupby(["id", "ext"]).agg(count=("t", "size"), first=("t", "min"),
                                       last=("t", "max"))
         .reset_index().sort_values(["count", "id"], ascending=[False, True]))
    ids = g["id"].tolist()
    ext = g["ext"].tolist()
    return pd.DataFrame({
        "id": [can_id_text(i, e) for i, e in zip(ids, ext, strict=True)],
        "pgn": [pgn_text(i, e) for i, e in zip(ids, ext, strict=True)],
        "sa": [f"0x{i & 0xFF:02X}" if e else "" for i, e in zip(ids, ext, strict=True)],
        "count": g["count"].to_numpy(),
        "rate_hz": g["count"].to_numpy() / dur,
        "first_s": (g["first"].to_numpy() - t0) / 1e9,
        "last_s": (g["last"].to_numpy() - t0) / 1e9,
    })


def _dbc_listing(table: pd.DataFrame, frames: FrameTable) -> pd.DataFrame:
    """The decoder's listing with hex ids, the PGN and times in s from the first frame."""
    ext = _extended_of(frames)
    t0 = int(frames.timestamp.min()) if len(frames) else 0
    out = table.copy()
    ids = [int(i) for i in out["arbitration_id"]]
    is_ext = [ext.get(i, i > 0x7FF) for i in ids]  # a DBC id not on the bus: by its size
    at = list(out.columns).index("arbitration_id")
    out.insert(at, "id", [can_id_text(i, e) for i, e in zip(ids, is_ext, strict=True)])
    out.insert(at + 1, "pgn", [pgn_text(i, e) for i, e in zip(ids, is_ext, strict=True)])
    out = out.drop(columns="arbitration_id")
    for col, new in (("first_ns", "first_s"), ("last_ns", "last_s")):
        if col in out.columns:
            v = out[col]
            at = list(out.columns).index(col)
            out.insert(at, new, (v.astype("float64") - t0) / 1e9)
            out = out.drop(columns=col)
    return out


def can_contents(frames: FrameTable, dbc: list[str]) -> pd.DataFrame:
    """The listing of CAN frames: raw ids without a DBC, messages and signals with one."""
    if not dbc:
        return _raw_listing(frames)
    from pipelines.recordings.io.can.dbc import CanDecoder

    return _dbc_listing(CanDecoder(list(dbc)).contents(frames), frames)


def contents(path: Path, dbc: list[str]) -> pd.DataFrame:
    """The listing of a recording as a table (CAN ids in hex, times in s from the start)."""
    from pipelines.recordings.ingest import recording_kind

    kind = recording_kind(path)
    if kind == "can":
        return can_contents(_frames(path), dbc)
    if kind == "mcap":
        from pipelines.recordings.io.mcap import mcap_contents

        return mcap_contents(path)
    if path.name.lower().endswith(".mf4"):  # decoded signals: channels, units, groups
        from pipelines.recordings.io.mf4_signals import mf4_contents

        return mf4_contents(path)
    from pipelines.recordings.io.table import table_contents

    return table_contents(path)


def _frames(path: Path) -> FrameTable:
    """The recording's frames and, after them, the J1939 transport-protocol messages
    reassembled from them (EC1, multi-code DM1...: listed and decoded like frames, as the
    ingest step decodes them)."""
    from pipelines.recordings.io.can.j1939_tp import reassemble
    from pipelines.recordings.io.can.registry import read_frames
    from pipelines.recordings.io.frames import FrameTable

    frames, _rep = read_frames(path, salvage=True)
    tp = reassemble(frames)
    return FrameTable.concat([frames, tp.messages]) if len(tp.messages) else frames


def run(args: argparse.Namespace) -> int:
    """Print the listing."""
    import pandas as pd

    from pipelines.recordings.ingest import recording_kind

    path = Path(args.recording)
    if not path.exists():
        raise ConfigError("no such file", source=str(path))
    kind = recording_kind(path)
    if kind == "can":
        frames = _frames(path)
        if len(frames):
            print(start_text(int(frames.timestamp.min())))
        df = can_contents(frames, args.dbc)
    else:
        df = contents(path, args.dbc)
    seconds = {c: "{:.4f}".format for c in ("first_s", "last_s") if c in df.columns}
    with pd.option_context("display.max_rows", 500, "display.width", 160,
                           "display.max_columns", 20):
        print(df.to_string(index=False, formatters=seconds))
    if kind == "can" and not args.dbc:
        print("\n(no --dbc given: raw ids only; add --dbc FILE to list messages and signals)")
    if args.csv:
        df.to_csv(args.csv, index=False)
    return 0
