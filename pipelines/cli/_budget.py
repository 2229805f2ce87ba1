"""The ``--memory-budget`` option of the commands that read recordings (one definition)."""

from __future__ import annotations

import argparse
import contextlib
import os
from collections.abc import Iterator
from typing import Any

HELP = ("memory the reading of a recording may use, e.g. 1GiB, 512MiB (default 2 GiB, or the "
        "environment variable PTOID_MEMORY_BUDGET); the readers' caps (decompressed BLF "
        "containers and MCAP chunks, line length, CSV and Parquet size, frames read, grid "
        "length rate_hz x duration) derive from it, and a file that would exceed one is a "
        "one-line error naming it")


def add_budget_option(p: Any) -> None:
    """Add ``--memory-budget SIZE`` to a sub-command's parser."""
    p.add_argument("--memory-budget", metavar="SIZE", default=None, help=HELP)


@contextlib.contextmanager
def budget_of(args: argparse.Namespace) -> Iterator[None]:
    """Put a given ``--memory-budget`` in force for this process and the workers it starts
    while the command runs (the environment as before afterwards: ``main`` is also called
    in-process).

    Raises
    ------
    MemoryBudgetError
        Not a size (one line naming the option).
    """
    text = getattr(args, "memory_budget", None)
    if text is None:
        yield
        return
    from pipelines.recordings.budget import ENV, configure

    keys = (ENV, ENV + "_SOURCE")
    before = {k: os.environ.get(k) for k in keys}
    try:
        configure(text)
        yield
    finally:
        for k, v in before.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
