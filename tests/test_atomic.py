"""The one atomic writer (pipelines.atomic): complete files only, nothing left on error."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from pipelines.atomic import atomic_write, tmp_name, write_text


def test_write_replaces_whole_files(tmp_path: Path) -> None:
    p = tmp_path / "result.json"
    p.write_text("old")
    assert write_text(p, "new ü") == p
    assert p.read_text(encoding="utf-8") == "new ü"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["result.json"]


def test_a_failed_write_keeps_the_old_file_and_leaves_nothing(tmp_path: Path) -> None:
    p = tmp_path / "table.parquet"
    p.write_bytes(b"complete")

    def half(t: Path) -> None:
        t.write_bytes(b"half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        atomic_write(p, half)
    assert p.read_bytes() == b"complete"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["table.parquet"]


def test_temporary_names_carry_the_writer() -> None:
    t = tmp_name(Path("/x/summary.csv"))
    assert t.parent == Path("/x")
    assert re.fullmatch(rf"\.summary\.csv\.{os.getpid()}-[0-9a-f]{{8}}\.tmp", t.name)
    assert tmp_name(Path("/x/summary.csv")) != t
