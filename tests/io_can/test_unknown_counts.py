"""``CanDecoder.unknown_counts`` (NumPy, what ``ptoid ingest`` uses) equals the pandas
group-by that ``unknown_ids`` was before it, and ``unknown_ids`` is unchanged."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipelines.recordings.io.can.dbc import CanDecoder
from pipelines.recordings.io.frames import FrameTable

DBC = Path(__file__).resolve().parents[2] / "data" / "dbc" / "ptoid_synthetic.dbc"


def reference_unknown_ids(dec: CanDecoder, frames: FrameTable) -> pd.DataFrame:
    """The pandas implementation ``unknown_ids`` had (the reference)."""
    from pipelines.recordings.io.can.dbc import _Frames

    cols = ["bus", "arbitration_id", "is_extended", "count", "first_ns", "last_ns"]
    fr = _Frames(frames)
    unk = fr.data_ok & ~dec._claimed(fr)
    if not unk.any():
        return pd.DataFrame({c: [] for c in cols})
    df = pd.DataFrame({"code": frames.channel[unk], "arbitration_id": fr.ids[unk],
                       "is_extended": np.asarray(frames.is_extended, bool)[unk],
                       "t": frames.timestamp[unk]})
    g = df.groupby(["code", "arbitration_id", "is_extended"], sort=True)["t"]
    res = g.agg(count="size", first_ns="min", last_ns="max").reset_index()
    res.insert(0, "bus", [fr.bus_names[c] for c in res.pop("code")])
    return res.sort_values("count", ascending=False, kind="stable").reset_index(drop=True)


def _frames(rng: np.random.Generator, n: int, n_ids: int) -> FrameTable:
    known = np.array([0x100, 0x101, 0x0CF00401, 0x18FEF100], np.uint32)
    ids = np.concatenate([known, rng.integers(0, 1 << 11, n_ids).astype(np.uint32)])
    pick = rng.integers(0, ids.size, n)
    ext = rng.random(n) < 0.3
    return FrameTable(np.sort(rng.integers(0, 10**9, n)).astype(np.int64),
                      rng.integers(0, 3, n).astype(np.int16), ids[pick], ext,
                      np.zeros(n, bool), rng.random(n) < 0.05, rng.random(n) < 0.05,
                      np.full(n, 8, np.uint8), rng.integers(0, 256, (n, 8), dtype=np.uint8),
                      ("0", "can1", "2"))


@pytest.mark.parametrize(("seed", "n", "n_ids"), [(0, 5000, 30), (1, 20000, 3), (2, 50, 200),
                                                  (3, 1, 1)])
def test_counts_equal_the_pandas_group_by(seed: int, n: int, n_ids: int) -> None:
    dec = CanDecoder(DBC)
    ft = _frames(np.random.default_rng(seed), n, n_ids)
    ref = reference_unknown_ids(dec, ft)
    pd.testing.assert_frame_equal(dec.unknown_ids(ft), ref)
    got = dec.unknown_counts(ft)
    assert got["bus"] == ref["bus"].tolist()
    for c in ("arbitration_id", "is_extended", "count", "first_ns", "last_ns"):
        assert np.array_equal(got[c], ref[c].to_numpy()), c


def test_no_unknown_frames() -> None:
    dec = CanDecoder(DBC)
    ft = FrameTable.empty()
    pd.testing.assert_frame_equal(dec.unknown_ids(ft), reference_unknown_ids(dec, ft))
    assert dec.unknown_counts(ft)["bus"] == []
