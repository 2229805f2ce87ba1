"""Atomic file writes: write to a temporary name in the same folder, then rename.

A reader (or a batch resumed after ``kill -9``) therefore sees either the previous complete
file or the new complete file, never a half-written one. The temporary names start with a
dot and end in ``.tmp`` so that a batch can sweep leftovers of a killed run.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import pandas as pd


def _atomic(path: Path, write: Callable[[Path], None]) -> Path:
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    t = Path(tmp)
    try:
        write(t)
        with open(t, "rb+") as fh:  # flush to disk before the rename makes it visible
            os.fsync(fh.fileno())
        os.chmod(t, 0o644)
        os.replace(t, path)
    except BaseException:
        t.unlink(missing_ok=True)
        raise
    return path


def write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    def write(t: Path) -> None:
        t.write_bytes(data)

    return _atomic(Path(path), write)


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    return write_bytes(path, text.encode("utf-8"))


def write_parquet(path: str | os.PathLike[str], frame: pd.DataFrame) -> Path:
    """Write ``frame`` (without its index) to a Parquet file atomically."""
    return _atomic(Path(path), lambda t: frame.to_parquet(t, index=False))


def csv_bytes(frame: pd.DataFrame) -> bytes:
    """``frame`` (without its index) as CSV bytes, through pyarrow's writer (about 6× faster
    than ``DataFrame.to_csv`` on the cycle tables; the header names are quoted)."""
    import io

    import pyarrow as pa
    import pyarrow.csv as pacsv

    buf = io.BytesIO()
    pacsv.write_csv(pa.Table.from_pandas(frame, preserve_index=False), buf)
    return buf.getvalue()


def write_csv(path: str | os.PathLike[str], frame: pd.DataFrame) -> Path:
    """Write ``frame`` (without its index) to a CSV file atomically."""
    return write_bytes(path, csv_bytes(frame))
