"""Write a signal table to Parquet with pyarrow alone, the file ``DataFrame.to_parquet`` writes.

``ptoid ingest`` has the table as NumPy columns; building a pandas DataFrame only to hand it
to pyarrow costs the pandas import (0.3 s of a 1 s command). :func:`write_parquet` builds the
Arrow table itself and adds the two schema metadata entries pandas and pyarrow add (``pandas``:
the column descriptions, the ``attrs`` and the versions; ``PANDAS_ATTRS``: the ``attrs``), so
``pandas.read_parquet`` gives back the same DataFrame, ``attrs`` included, and the file is the
same byte for byte (``tests/ingest/test_table_file.py`` compares them).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from typing import Any

import numpy as np

#: NumPy dtypes written here, with their pandas metadata names (``pandas_type``,
#: ``numpy_type``) as pyarrow's ``pandas_compat.get_column_metadata`` gives them
_PANDAS_TYPES = {"float64": ("float64", "float64"), "bool": ("bool", "bool"),
                 "int64": ("int64", "int64"), "float32": ("float32", "float32")}


def pandas_version() -> str:
    """The installed pandas' version, read from its metadata (pandas is not imported)."""
    from pipelines.recordings._versions import installed_version

    return installed_version("pandas")


def pandas_metadata(columns: Mapping[str, np.ndarray], attrs: Mapping[str, Any],
                    pyarrow_version: str) -> dict[bytes, bytes]:
    """The schema metadata ``DataFrame.to_parquet(index=False)`` writes for these columns.

    Raises
    ------
    TypeError
        A column of a dtype this module does not describe (the caller then uses pandas).
    """
    cols = []
    for name, arr in columns.items():
        kind = _PANDAS_TYPES.get(np.asarray(arr).dtype.name)
        if kind is None:
            raise TypeError(f"column {name!r}: dtype {np.asarray(arr).dtype} not handled")
        cols.append({"name": name, "field_name": name, "pandas_type": kind[0],
                     "numpy_type": kind[1], "metadata": None})
    meta = {b"pandas": json.dumps({
        "index_columns": [], "column_indexes": [], "columns": cols,
        "attributes": dict(attrs),
        "creator": {"library": "pyarrow", "version": pyarrow_version},
        "pandas_version": pandas_version()}).encode("utf8")}
    if attrs:
        meta[b"PANDAS_ATTRS"] = json.dumps(dict(attrs)).encode("utf8")
    return meta


def write_parquet(columns: Mapping[str, np.ndarray], attrs: Mapping[str, Any],
                  path: str | os.PathLike[str]) -> None:
    """Write the columns (1-D arrays of equal length) and ``attrs`` as ``path``.

    The file is the one ``pandas.DataFrame(columns)`` with ``attrs`` writes with
    ``to_parquet(path, index=False)`` (snappy compression, NaN as null, pandas metadata).

    Parameters
    ----------
    columns : mapping of str to numpy.ndarray
        float64, float32, int64 or bool columns, in table order.
    attrs : mapping
        JSON-serialisable table attributes.
    path : str or path-like
        The file (written directly; the caller renames a temporary one).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    meta = pandas_metadata(columns, attrs, pa.__version__)
    names = list(columns)
    arrays = [_arrow_array(pa, np.asarray(columns[k])) for k in names]
    table = pa.Table.from_arrays(arrays, names=names).replace_schema_metadata(meta)
    pq.write_table(table, os.fspath(path), compression="snappy")


def _arrow_array(pa: Any, v: np.ndarray) -> Any:
    """An Arrow array over a NumPy column, as ``pyarrow.Table.from_pandas`` makes it (NaN
    as null), built from buffers: ``pyarrow.array`` on a NumPy array imports pandas."""
    if v.ndim != 1:
        raise TypeError(f"columns must be one-dimensional, got shape {v.shape}")
    n = v.size
    if v.dtype == np.bool_:
        bits = np.packbits(v, bitorder="little")
        return pa.Array.from_buffers(pa.bool_(), n, [None, pa.py_buffer(bits)], null_count=0)
    v = np.ascontiguousarray(v)
    validity = None
    nulls = 0
    if v.dtype.kind == "f":
        nan = np.isnan(v)
        nulls = int(np.count_nonzero(nan))
        if nulls:
            validity = pa.py_buffer(np.packbits(~nan, bitorder="little"))
    arrow_type = {"float64": pa.float64(), "float32": pa.float32(), "int64": pa.int64()}
    return pa.Array.from_buffers(arrow_type[v.dtype.name], n, [validity, pa.py_buffer(v)],
                                 null_count=nulls)
