"""Error types shared by every package: user errors that the CLI reports without a traceback."""

from __future__ import annotations


class PtoidError(Exception):
    """Base class of the errors caused by the user's input (a file, a field, a channel)."""


class ConfigError(PtoidError, ValueError):
    """A driveline or settings value is missing or out of range.

    Parameters
    ----------
    message : str
        What was expected and what was found.
    field : str, optional
        Dotted path of the offending field, e.g. ``"inertia[1].inertia"``.
    source : str, optional
        File (or preset) the field came from.
    """

    def __init__(self, message: str, field: str | None = None, source: str | None = None):
        self.field = field
        self.source = source
        where = ""
        if source:
            where += f"{source}: "
        if field:
            where += f"{field}: "
        super().__init__(where + message)


class StabilityError(ConfigError):
    """The integration step is too large for the stiffest mode of the driveline."""
