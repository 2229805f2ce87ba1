"""MF4 bus logs written with asammdf itself, in the layouts vendors write.

``write_bus_mf4(path, frames, layout)`` stores a :class:`FrameTable` (times absolute, ns) as
ASAM MDF 4.1 bus logging: a record structure ``CAN_DataFrame`` (and ``CAN_RemoteFrame`` /
``CAN_ErrorFrame``) with its composed channels, appended with ``MDF.append`` as asammdf's
own tests and python-can's writer do, channel groups flagged as bus events with a CAN
acquisition source.

Layouts:

``full``
    one data group with every composed channel (BusChannel, ID, IDE, DLC, DataLength,
    DataBytes[64], Dir, EDL, BRS, ESI), remote and error frames in their own groups;
``per_bus``
    CANedge style: one data group per bus, the extended flag in bit 31 of ``ID`` (no IDE),
    the groups' records interleaved in time;
``per_id``
    one classic group per identifier (no BusChannel, no DataLength, no EDL, 8-byte
    DataBytes): the length is the DLC code.
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import numpy as np

from pipelines.recordings.io.frames import FrameTable

REPO = Path(__file__).resolve().parents[2]
DBC = REPO / "data" / "dbc" / "ptoid_synthetic.dbc"
BLF = REPO / "data" / "synthetic" / "backlash.blf"


def _len2dlc(n: np.ndarray) -> np.ndarray:
    table = np.array([0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64])
    return np.searchsorted(table, n).astype(np.uint8)


def _group(mdf: object, name: str, fields: list[tuple[str, object]], cols: dict[str, np.ndarray],
           t: np.ndarray) -> None:
    from asammdf import Signal
    from asammdf.blocks.v4_blocks import SourceInformation
    from asammdf.blocks.v4_constants import BUS_TYPE_CAN, SOURCE_BUS

    dtype = np.dtype([(f"{name}.{f}", d) for f, d in fields])
    rec = np.zeros(t.size, dtype=dtype)
    for f, _d in fields:
        rec[f"{name}.{f}"] = cols[f]
    src = SourceInformation(source_type=SOURCE_BUS, bus_type=BUS_TYPE_CAN)
    mdf.append(Signal(samples=rec, timestamps=t, name=name, source=src))  # type: ignore[attr-defined]
    mdf.groups[-1].channel_group.flags = 6  # type: ignore[attr-defined]  # bus event, plain


def write_bus_mf4(path: Path, frames: FrameTable, layout: str = "full",
                  start_ns: int | None = None) -> Path:
    """Write ``frames`` (absolute times) as an MF4 bus log; the header starts at
    ``start_ns`` (default the first frame, to the µs) and states UTC."""
    from asammdf import MDF

    start = int(frames.timestamp[0]) // 1000 * 1000 if start_ns is None else start_ns
    mdf = MDF(version="4.10")
    mdf.header.start_time = dt.datetime.fromtimestamp(start / 1e9, tz=dt.UTC)
    start = int(mdf.header.abs_time)
    t = (frames.timestamp - start) / 1e9
    n = len(frames)
    bus = np.array([int(frames.channels[c]) for c in frames.channel], np.uint8) if n else \
        np.zeros(0, np.uint8)
    data = np.zeros((n, 64), np.uint8)
    data[:, :frames.data.shape[1]] = frames.data
    cols = {"BusChannel": bus, "ID": frames.arbitration_id.astype(np.uint32),
            "IDE": frames.is_extended.astype(np.uint8),
            "DLC": np.where(frames.is_fd, _len2dlc(frames.dlc), frames.dlc).astype(np.uint8),
            "DataLength": frames.dlc.astype(np.uint8), "DataBytes": data,
            "Dir": np.zeros(n, np.uint8), "EDL": frames.is_fd.astype(np.uint8),
            "BRS": frames.is_fd.astype(np.uint8), "ESI": np.zeros(n, np.uint8)}
    u1 = "<u1"
    full = [("BusChannel", u1), ("ID", "<u4"), ("IDE", u1), ("DLC", u1), ("DataLength", u1),
            ("DataBytes", "(64,)u1"), ("Dir", u1), ("EDL", u1), ("BRS", u1), ("ESI", u1)]
    plain = ~frames.is_remote & ~frames.is_error
    if layout == "full":
        for name, mask, fields in (("CAN_DataFrame", plain, full),
                                   ("CAN_ErrorFrame", frames.is_error, full),
                                   ("CAN_RemoteFrame", frames.is_remote, full[:5] + [full[6]])):
            if mask.any():
                _group(mdf, name, fields, {k: v[mask] for k, v in cols.items()}, t[mask])
    elif layout == "per_bus":
        cols["ID"] = cols["ID"] | np.where(frames.is_extended, np.uint32(1 << 31), 0).astype(
            np.uint32)
        fields = [f for f in full if f[0] != "IDE"]
        for b in np.unique(bus):
            m = plain & (bus == b)
            _group(mdf, "CAN_DataFrame", fields, {k: v[m] for k, v in cols.items()}, t[m])
    elif layout == "per_id":
        cols["DataBytes"] = data[:, :8]
        fields = [("ID", "<u4"), ("IDE", u1), ("DLC", u1), ("DataBytes", "(8,)u1")]
        for i in np.unique(frames.arbitration_id[plain]):
            m = plain & (frames.arbitration_id == i)
            _group(mdf, "CAN_DataFrame", fields, {k: v[m] for k, v in cols.items()}, t[m])
    else:
        raise ValueError(layout)
    mdf.save(path, overwrite=True)
    mdf.close()
    return path


def frames_of(table: FrameTable, mask: np.ndarray | None = None) -> FrameTable:
    """``table`` (optionally masked), in time order (stable)."""
    t = table if mask is None else table.select(mask)
    return t.select(np.argsort(t.timestamp, kind="stable"))


def random_frames(n: int, seed: int, *, fd: bool = True, remote: bool = True,
                  error: bool = True, buses: int = 2, t0_ns: int = 1_700_000_000_500_000_000,
                  ids: int | None = None) -> FrameTable:
    """``n`` random frames on ``buses`` buses: classic and extended ids (``ids``: only that
    many distinct ones), FD payloads of every length code, remote and error frames; times on
    whole µs (the tests' tolerance)."""
    rng = np.random.default_rng(seed)
    ts = t0_ns + np.cumsum(rng.integers(1, 2000, n)) * 1000
    ext = rng.random(n) < 0.5
    err = error & (rng.random(n) < 0.02)
    isfd = fd & ~err & (rng.random(n) < 0.2)
    rem = remote & ~isfd & ~err & (rng.random(n) < 0.05)
    lens = np.array([0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64])
    dlc = np.where(isfd, rng.choice(lens, n), rng.integers(0, 9, n))
    ident = np.where(ext, rng.integers(0, 2**29, n), rng.integers(0, 2**11, n))
    if ids is not None:  # a few identifiers, each sent often (a real bus)
        ident = rng.choice(np.unique(ident)[:ids], n)
        ext = ident >= 2**11
    data = rng.integers(0, 256, (n, 64)).astype(np.uint8)
    data[np.arange(64)[None, :] >= dlc[:, None]] = 0
    data[rem | err] = 0
    dlc = np.where(err, 0, dlc)
    chan = rng.integers(0, buses, n).astype(np.int16)
    return FrameTable(ts.astype(np.int64), chan, ident.astype(np.uint32), ext, isfd, rem, err,
                      dlc.astype(np.uint8), data, tuple(str(b) for b in range(buses)), True,
                      "random")


def assert_same_frames(ours: FrameTable, ref: FrameTable, *, flags: bool = True) -> None:
    """Frame by frame: times (exact ns), ids, flags, lengths, payloads, bus names."""
    assert len(ours) == len(ref)
    np.testing.assert_array_equal(ours.timestamp, ref.timestamp)
    np.testing.assert_array_equal(ours.arbitration_id, ref.arbitration_id)
    names = ("is_extended", "is_fd", "is_remote", "is_error") if flags else ()
    for f in names:
        np.testing.assert_array_equal(getattr(ours, f), getattr(ref, f), err_msg=f)
    np.testing.assert_array_equal(ours.dlc, ref.dlc)
    w = max(ours.data.shape[1], ref.data.shape[1])
    a = np.zeros((len(ours), w), np.uint8)
    b = np.zeros((len(ref), w), np.uint8)
    a[:, :ours.data.shape[1]] = ours.data
    b[:, :ref.data.shape[1]] = ref.data
    np.testing.assert_array_equal(a, b)
    assert [ours.channels[c] for c in ours.channel] == [ref.channels[c] for c in ref.channel]
