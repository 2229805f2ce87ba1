"""JSON-ready values: the one converter of the report, the batch results and their summary."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np


def jsonable(x: Any) -> Any:
    """Plain JSON types (dict keys as str, numpy scalars and arrays as Python ones, paths as
    str); NaN and infinities become None (they are not valid JSON)."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.floating | np.integer):
        return jsonable(x.item())
    if isinstance(x, Path):
        return str(x)
    return x
