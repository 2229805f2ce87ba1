"""Option choices and defaults of the sub-commands, without importing the library.

Building the ``ptoid`` parser must not import lmfit, scipy, numpy and the like, but
:data:`ident.params.MODELS` lives in a module that does (lmfit, numpy). The names are repeated
here; ``tests/cli/test_startup.py`` checks that they equal the library's.
"""

from __future__ import annotations

#: the candidate models of the identification, in the order of :data:`ident.params.MODELS`
MODELS: tuple[str, ...] = ("linear", "backlash", "overrun", "freeplay-overrun", "slip",
                           "hardening")
