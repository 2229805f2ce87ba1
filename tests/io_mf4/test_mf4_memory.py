"""Bounded memory: iterating an MF4 bus log in chunks holds about one asammdf data block and
one chunk per group, whatever the file's length (tracemalloc counts NumPy's buffers)."""

from __future__ import annotations

import tracemalloc
from pathlib import Path

from mf4_files import random_frames, write_bus_mf4

from pipelines.recordings.io.can import iter_frames, read_frames


def _peak_mib(path: Path, whole: bool = False) -> float:
    tracemalloc.start()
    try:
        if whole:
            assert len(read_frames(path)[0]) > 0
        else:
            assert sum(len(c) for c in iter_frames(path, chunk_frames=20_000)) > 0
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


def test_chunked_read_memory_does_not_grow_with_the_file(tmp_path: Path) -> None:
    small = write_bus_mf4(tmp_path / "s.mf4", random_frames(100_000, 1, ids=60,
                                                            remote=False, error=False),
                          "per_bus")
    big = write_bus_mf4(tmp_path / "b.mf4", random_frames(400_000, 2, ids=60, remote=False,
                                                          error=False), "per_bus")
    a, b = _peak_mib(small), _peak_mib(big)
    whole = _peak_mib(big, whole=True)
    # four times the frames may cost a few MiB more (asammdf's 4 MiB data blocks, one more
    # per group), not four times as much; the whole 400 000-frame file read at once costs
    # several times more (measured here: chunks 27 MiB, whole 110 MiB)
    assert b < a + 8.0, (a, b)
    assert b < whole / 2, (b, whole)
