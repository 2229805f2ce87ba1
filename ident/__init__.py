"""ptoid identification and analysis on signal tables (no file I/O).

``ident.fit(table, ...)`` is the public entry (the function :func:`ident.fit.fit`) and
``ident.FitResult`` its result. Both are imported on first use, so that ``import ident`` or
``from ident.models import MODELS`` does not pay for lmfit and scipy.

``ident.fit`` names both the submodule and the function; as before, the attribute is always
the function (``from ident.fit import fit`` and ``importlib.import_module("ident.fit")`` give
the function and the module). The package's module class keeps it so: the import system binds
a freshly imported submodule to its parent's attribute, which here is a property that keeps
the function.
"""

from __future__ import annotations

import sys
import types
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ident.fit import fit
    from ident.result import FitResult

__all__ = ["FitResult", "fit"]

_FIT_MODULE = f"{__name__}.fit"


class _IdentPackage(types.ModuleType):
    """The ``ident`` package with ``fit`` resolved lazily to the function."""

    @property  # type: ignore[override]
    def fit(self) -> Any:
        f = self.__dict__.get("_fit_function")
        if f is None:
            from ident.fit import fit as f  # sets this attribute to the module: ignored below

            self.__dict__["_fit_function"] = f
        return f

    @fit.setter
    def fit(self, value: Any) -> None:
        if isinstance(value, types.ModuleType) and value.__name__ == _FIT_MODULE:
            return  # the import system binding the submodule: the attribute stays the function
        self.__dict__["_fit_function"] = value

    @fit.deleter
    def fit(self) -> None:
        self.__dict__.pop("_fit_function", None)


def __getattr__(name: str) -> Any:
    if name == "FitResult":
        from ident.result import FitResult

        globals()["FitResult"] = FitResult
        return FitResult
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})


sys.modules[__name__].__class__ = _IdentPackage
