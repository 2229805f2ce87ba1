"""Fixtures of the batch and regress tests."""

from __future__ import annotations

from pathlib import Path

import pytest
from _batch_data import add_corrupt, copy_recordings


@pytest.fixture
def recs(tmp_path: Path) -> Path:
    """A folder with four good recordings and a corrupt one."""
    d = tmp_path / "rec"
    copy_recordings(d)
    add_corrupt(d)
    return d
