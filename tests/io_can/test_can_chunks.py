"""Chunk invariance: the concatenated chunks of ``iter_frames`` equal ``read_frames``' table
for any chunk size, and the reader's report is the same."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import random_messages, write_log
from hypothesis import given, settings
from hypothesis import strategies as st

from pipelines.recordings.io.can import _base, iter_frames, read_frames
from pipelines.recordings.io.frames import FrameTable

FIELDS = ("timestamp", "channel", "arbitration_id", "is_extended", "is_fd", "is_remote",
          "is_error", "dlc", "data")


def assert_tables_equal(a: FrameTable, b: FrameTable) -> None:
    assert a.channels == b.channels and a.absolute == b.absolute and len(a) == len(b)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


@pytest.fixture(scope="module", params=[".blf", ".asc", ".log", ".trc", ".csv", ".log.gz"])
def recording(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
              ) -> tuple[Path, FrameTable]:
    suffix = request.param
    opts: dict[str, object] = {}
    if suffix == ".trc":
        opts = {"fd": False, "remote": False, "error": False}
    elif suffix == ".csv":
        opts = {"fd": False}
    elif suffix.startswith(".log"):
        opts = {"names": ("can0", "can1", "vcan2")}
    path = write_log(tmp_path_factory.mktemp("chunks") / f"r{suffix}",
                     random_messages(2500, seed=9, **opts))  # type: ignore[arg-type]
    return path, read_frames(path)[0]


@pytest.mark.parametrize("chunk", [1, 7, 333, 2499, 2500, 10**6])
def test_chunks_concat_to_the_whole(recording: tuple[Path, FrameTable], chunk: int,
                                    monkeypatch: pytest.MonkeyPatch) -> None:
    path, whole = recording
    reader = iter_frames(path, chunk_frames=chunk)
    parts = list(reader)
    assert all(len(p) == chunk for p in parts[:-1]) and 0 < len(parts[-1]) <= chunk
    assert_tables_equal(FrameTable.concat(parts), whole)
    assert reader.report.frames == len(whole)
    # each chunk's channel list is a prefix of the file's
    for p in parts:
        assert whole.channels[:len(p.channels)] == p.channels


def test_small_text_blocks_same_result(recording: tuple[Path, FrameTable],
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    """Scanner blocks (cut at line ends, or BLF stream pieces) do not change the result."""
    path, whole = recording
    from pipelines.recordings.io.can import blf

    monkeypatch.setattr(_base, "TEXT_BLOCK", 1000)
    monkeypatch.setattr(blf, "SCAN_BYTES", 5000)
    table, report = read_frames(path)
    assert_tables_equal(table, whole)
    assert report.frames == len(whole)


@settings(max_examples=15, deadline=None)
@given(chunk=st.integers(1, 3000), block=st.integers(200, 20000))
def test_candump_any_split(tmp_path_factory: pytest.TempPathFactory, chunk: int,
                           block: int) -> None:
    path = tmp_path_factory.getbasetemp() / "hyp.log"
    if not path.exists():
        write_log(path, random_messages(1500, seed=4, names=("can0", "can1")))
    whole = read_frames(path)[0]
    old = _base.TEXT_BLOCK
    _base.TEXT_BLOCK = block
    try:
        parts = list(iter_frames(path, chunk_frames=chunk))
    finally:
        _base.TEXT_BLOCK = old
    assert_tables_equal(FrameTable.concat(parts), whole)
