"""The report's files: Parquet and CSV tables and text, each written atomically
(:mod:`pipelines.atomic`: a temporary sibling, then a rename)."""

from __future__ import annotations

import os
from pathlib import Path

import pandas as pd

from pipelines.atomic import atomic_write, write_bytes
from pipelines.atomic import write_text as write_text


def write_parquet(path: str | os.PathLike[str], frame: pd.DataFrame) -> Path:
    """Write ``frame`` (without its index) to a Parquet file atomically."""
    return atomic_write(path, lambda t: frame.to_parquet(t, index=False))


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
