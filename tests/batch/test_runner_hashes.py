"""The batch's file-hash cache lives for one run (issue 10 item 6)."""

from __future__ import annotations

from pathlib import Path

import pytest

from pipelines.products.batch import runner
from pipelines.products.batch.files import BatchError


def test_a_file_edited_between_runs_is_hashed_again(tmp_path: Path) -> None:
    f = tmp_path / "map.toml"
    f.write_text("a = 1\n")
    h1 = runner._hash_cached(str(f))
    f.write_text("a = 2\n")
    assert runner._hash_cached(str(f)) == h1  # within one run: the cache
    with pytest.raises(BatchError, match="no inputs"):  # a run that stops at once
        runner.run_batch([], out=tmp_path / "out", progress=False)
    assert runner._hash_cached(str(f)) != h1  # the next run hashes the edited file
