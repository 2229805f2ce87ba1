"""The installed version of ptoid: ``ptoid.__version__`` and ``ptoid --version``."""

from __future__ import annotations

#: the version when the package metadata is not available (a source tree not installed)
FALLBACK_VERSION = "0.1.0"


def version() -> str:
    """The version from the package metadata, else :data:`FALLBACK_VERSION`."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as _version

    try:
        return _version("ptoid")
    except PackageNotFoundError:
        return FALLBACK_VERSION
