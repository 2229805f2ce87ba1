"""ptoid identification and analysis on signal tables (no file I/O)."""

from ident.fit import fit  # noqa: E402  (``ident.fit(table, ...)`` is the public entry)
from ident.result import FitResult  # noqa: E402

__all__ = ["FitResult", "fit"]
