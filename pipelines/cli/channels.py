"""``ptoid channels RECORDING [--dbc F]``: what a recording contains, to write the map."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sim.errors import ConfigError

if TYPE_CHECKING:
    import pandas as pd


def register(subparsers: Any) -> None:
    """Add the ``channels`` sub-command."""
    p = subparsers.add_parser(
        "channels", help="list the messages/signals, topics/fields or columns of a recording")
    p.add_argument("recording", metavar="RECORDING")
    p.add_argument("--dbc", action="append", default=[], metavar="FILE",
                   help="DBC file(s) for a CAN recording (repeatable)")
    p.add_argument("--csv", metavar="FILE", help="also write the listing as CSV")
    p.set_defaults(func=run)


def contents(path: Path, dbc: list[str]) -> pd.DataFrame:
    """The listing of a recording as a table."""
    import pandas as pd

    from pipelines.recordings.ingest import recording_kind

    kind = recording_kind(path)
    if kind == "can":
        from pipelines.recordings.io.can.dbc import CanDecoder
        from pipelines.recordings.io.can.registry import read_frames

        frames, _rep = read_frames(path, salvage=True)
        if not dbc:
            ids, counts = (pd.Series(frames.arbitration_id).value_counts().index,
                           pd.Series(frames.arbitration_id).value_counts().to_numpy())
            dur = max((frames.timestamp.max() - frames.timestamp.min()) / 1e9, 1e-9) \
                if len(frames) else 1.0
            return pd.DataFrame({"id": [f"0x{int(i):X}" for i in ids], "count": counts,
                                 "rate_hz": counts / dur})
        return CanDecoder(list(dbc)).contents(frames)
    if kind == "mcap":
        from pipelines.recordings.io.mcap import mcap_contents

        return mcap_contents(path)
    from pipelines.recordings.io.table import table_contents

    return table_contents(path)


def run(args: argparse.Namespace) -> int:
    """Print the listing."""
    import pandas as pd

    from pipelines.recordings.ingest import recording_kind

    path = Path(args.recording)
    if not path.exists():
        raise ConfigError("no such file", source=str(path))
    df = contents(path, args.dbc)
    with pd.option_context("display.max_rows", 500, "display.width", 160,
                           "display.max_columns", 20):
        print(df.to_string(index=False))
    if recording_kind(path) == "can" and not args.dbc:
        print("\n(no --dbc given: raw ids only; add --dbc FILE to list messages and signals)")
    if args.csv:
        df.to_csv(args.csv, index=False)
    return 0
