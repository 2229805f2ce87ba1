"""The identification's user error."""

from __future__ import annotations

from sim.errors import PtoidError


class IdentificationError(PtoidError, ValueError):
    """The data cannot support the requested identification (names what is missing or
    unidentifiable); a user error, printed by the CLI without a traceback."""
