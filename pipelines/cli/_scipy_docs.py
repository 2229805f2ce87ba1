"""SciPy's import-time docstring rewriting, skipped in a ``ptoid`` command that fits.

SciPy 1.16 and later tag its array-API-aware functions with ``xp_capabilities``, a decorator
that, when the module is imported, parses the function's docstring with SciPy's numpydoc
parser and writes it back with a table of the supported array backends. ``scipy.stats`` and
``scipy.optimize`` (which lmfit imports) tag several hundred functions: on this VM that is
0.5-0.7 s of a ``ptoid fit`` that takes about 6 s, more than reading a 10-minute recording
(measured with and without it: ``import scipy.stats, scipy.optimize, scipy.signal`` 0.95-1.37 s
against 0.45-0.69 s).

A ``ptoid`` command never shows a SciPy docstring, so :func:`keep_scipy_docstrings` makes the
decorator keep each docstring as it is (without the backend table) in that process only:
the commands that fit call it before anything imports ``scipy.stats``. The library
(``import ident``) never calls it. Where SciPy's internals differ (another version), nothing
is changed; ``PTOID_SCIPY_DOCS=1`` in the environment keeps SciPy's own behaviour.
"""

from __future__ import annotations

import logging
import os
import sys
from typing import Any

LOG = logging.getLogger("ptoid.cli")


class _KeptDoc(dict[str, list[Any]]):
    """Stands in for ``scipy._lib._docscrape.FunctionDoc`` in ``xp_capabilities``: the
    decorator appends its note to ``doc["Notes"]`` and keeps ``str(doc)`` after its first
    line (the signature), which here is the function's own docstring."""

    def __init__(self, func: Any, *args: Any, **kwargs: Any) -> None:
        super().__init__(Notes=[])
        self._doc = getattr(func, "__doc__", None) or ""

    def __str__(self) -> str:
        return "\n" + self._doc


def keep_scipy_docstrings() -> bool:
    """Make SciPy's ``xp_capabilities`` keep docstrings as they are, in this process;
    returns whether it did (False: ``scipy.stats`` was already imported, or this SciPy has
    no such decorator)."""
    if "scipy.stats" in sys.modules or os.environ.get("PTOID_SCIPY_DOCS") == "1":
        return False
    try:
        from scipy._lib import _array_api
    except ImportError:
        return False
    if not (hasattr(_array_api, "xp_capabilities") and hasattr(_array_api, "FunctionDoc")):
        return False
    _array_api.FunctionDoc = _KeptDoc  # type: ignore[attr-defined]
    LOG.debug("SciPy's docstring rewriting at import skipped (ptoid._scipy_docs)")
    return True
