"""Installed distributions' versions without importing :mod:`importlib.metadata` (20 ms).

The version of a wheel-installed distribution is in the name of its ``NAME-VERSION.dist-info``
directory on ``sys.path``, which is where :func:`importlib.metadata.version` finds it first;
anything else (egg-info, zip imports, two candidates in one directory) is left to
:func:`importlib.metadata.version`.
"""

from __future__ import annotations

import os
import sys


def installed_version(dist: str) -> str:
    """The installed version of distribution ``dist`` (as :func:`importlib.metadata.version`).

    Raises
    ------
    importlib.metadata.PackageNotFoundError
        When it is not installed.
    """
    prefix = dist.lower().replace("-", "_").replace(".", "_") + "-"
    for entry in sys.path:
        try:
            names = os.listdir(entry or ".")
        except OSError:
            continue
        hits = [n for n in names if n.lower().startswith(prefix)
                and n.endswith((".dist-info", ".egg-info"))]
        if len(hits) == 1 and hits[0].endswith(".dist-info"):
            return hits[0][len(prefix):-len(".dist-info")]
        if hits:
            break
    from importlib.metadata import version

    return version(dist)
