"""Option choices and defaults of the sub-commands, without importing the library.

Building the ``ptoid`` parser must not import lmfit, scipy, numpy and the like;
:mod:`ident.models` imports nothing, so the choices come from the library itself.
"""

from __future__ import annotations

from ident.models import MODELS as _MODELS

#: the candidate models of the identification, in the order of :data:`ident.models.MODELS`
MODELS: tuple[str, ...] = tuple(_MODELS)
