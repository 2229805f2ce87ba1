"""The memory budget of reading a recording: one setting, every reader's cap derived from it.

One number, the bytes a command may use (``--memory-budget 1GiB`` on ``ingest``, ``fit``,
``batch``…, or the environment variable ``PTOID_MEMORY_BUDGET``; default
:data:`DEFAULT_BUDGET`, 2 GiB), bounds what hostile or damaged input can make the readers
allocate. Every cap below is derived from it here and nowhere else; the readers ask
:func:`current` when they read (the CLI's option is put into the environment, so a batch's
local worker processes inherit it; a Dask worker uses its own machine's environment).

====================================  ========================================  ============
cap                                   derived from the budget B                 at 2 GiB
====================================  ========================================  ============
BLF log container, inflated           min(64 MiB, B / 32)                       64 MiB
MCAP chunk, decompressed              min(256 MiB, B / 8)                       256 MiB
a line of a text log or CSV           min(1 MiB, B / 1024)                      1 MiB
CSV text (after .gz)                  (B − 256 MiB) / 8                         224 MiB
Parquet table, uncompressed           (B − 256 MiB) / 4                         448 MiB
CAN frames of one recording           (B − 256 MiB) / 4 of frame table          448 MiB
MCAP samples decoded                  (B − 256 MiB) / 4, 120 B per sample       3.9 M
resampled grid (rate_hz × duration)   (B − 256 MiB) / (24 + 48 × channels) B    11.2 M
rows of a table fitted (ident.fit)    (B − 384 MiB) / 256 B                     6.8 M
====================================  ========================================  ============

(the grid row: samples, for three channels: 3.1 h at 1 kHz)

How the factors were measured (this machine, ``/usr/bin/time`` peak RSS of ``ptoid ingest``):
the interpreter with NumPy, pandas and pyarrow holds about 110-200 MiB before reading
(:data:`RESERVED` keeps 256 MiB for it); a grid of three channels costs 143 bytes per grid
sample at its peak (2 M samples 416 MB, 20 M samples 2.99 GB: interpolation plans, the flags,
the table and the Parquet writer's copy), so 24 + 48 per channel; a CSV table costs about 7×
its text (63 MB of text peaked at 558 MB: pandas reads the cells as strings first, to name a
bad cell), so 1/8 of what is left. A container or chunk is held with its decoded frames
(about 3× its size), so they get small fractions. The fit (``ptoid fit``, ``report``,
``batch``): peak RSS of ``ptoid fit`` of a ``ptoid simulate`` backlash record at 1 kHz,
490 MB for 10 min, 1034 MB for 1 h, i.e. about 360 MB before the table and 181 bytes per row;
:data:`FIT_RESERVED` and :data:`FIT_BYTES_ROW` keep a margin for the forked candidate
workers (at 2 GiB: 6.8 M rows, 1.9 h at 1 kHz, a peak of about 1.6 GB).

Exceeding a cap is a :class:`MemoryBudgetError` naming the file, what it would take and the
budget (one line, before the allocation); ``salvage`` reads what fits (a reader that can
skip a container or a chunk does, and says so).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass

from pipelines.recordings.io.frames import RecordingError

#: the environment variable of the budget (bytes, or a size such as ``1GiB``)
ENV = "PTOID_MEMORY_BUDGET"
#: the default budget, bytes
DEFAULT_BUDGET = 2 << 30
#: kept for the interpreter and its libraries before any reading, bytes
RESERVED = 256 << 20
#: the smallest budget accepted, bytes (the interpreter alone needs about this)
MIN_BUDGET = 320 << 20
#: grid bytes per sample at the ingest's peak: per sample, and per channel on top
GRID_BYTES_SAMPLE, GRID_BYTES_CHANNEL = 24, 48
#: the fit: kept for the interpreter, numba and lmfit, bytes; and the peak's bytes per row
FIT_RESERVED, FIT_BYTES_ROW = 384 << 20, 256
#: CSV text read by pandas, the budget's share per byte of text
CSV_BYTES_PER_TEXT_BYTE = 8

_UNITS = {"": 1, "b": 1, "k": 1 << 10, "kib": 1 << 10, "kb": 1000, "m": 1 << 20,
          "mib": 1 << 20, "mb": 10**6, "g": 1 << 30, "gib": 1 << 30, "gb": 10**9,
          "t": 1 << 40, "tib": 1 << 40, "tb": 10**12}
_SIZE = re.compile(r"^\s*(\d+(?:\.\d*)?|\.\d+)\s*([a-zA-Z]*)\s*$")


class MemoryBudgetError(RecordingError):
    """A recording would need more memory than the budget allows (refused before the
    allocation)."""


def parse_size(text: str, *, what: str = "--memory-budget") -> int:
    """Bytes of a size such as ``2GiB``, ``512MiB``, ``1.5G`` (binary), ``2GB`` (decimal)
    or a plain number of bytes.

    Raises
    ------
    MemoryBudgetError
        Not a size, or below :data:`MIN_BUDGET`.
    """
    m = _SIZE.match(str(text))
    unit = m.group(2).lower() if m else ""
    if m is None or unit not in _UNITS:
        raise MemoryBudgetError(f"{what}: expected a size such as 2GiB, 512MiB or a number "
                                f"of bytes, found {text!r}")
    n = int(float(m.group(1)) * _UNITS[unit])
    if n < MIN_BUDGET:
        raise MemoryBudgetError(f"{what}: {text} is below the {MIN_BUDGET >> 20} MiB that the "
                                "interpreter and its libraries need before reading anything")
    return n


def format_size(n: int) -> str:
    """``2 GiB``, ``448 MiB``, ``64 KiB`` (binary units, at most one decimal)."""
    for unit, size in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= size:
            v = n / size
            return f"{v:.0f} {unit}" if abs(v - round(v)) < 0.05 else f"{v:.1f} {unit}"
    return f"{n} B"


@dataclass(frozen=True)
class MemoryBudget:
    """The budget and the caps derived from it (see the module docstring).

    Attributes
    ----------
    total : int
        The budget, bytes.
    source : str
        Where it came from: ``"default"``, the environment variable or the option.
    """

    total: int = DEFAULT_BUDGET
    source: str = "default"

    @property
    def _free(self) -> int:
        return max(self.total - RESERVED, 0)

    @property
    def container_bytes(self) -> int:
        """Largest inflated BLF log container, bytes."""
        return min(64 << 20, self.total // 32)

    @property
    def chunk_bytes(self) -> int:
        """Largest decompressed MCAP chunk, bytes."""
        return min(256 << 20, self.total // 8)

    @property
    def line_bytes(self) -> int:
        """Longest line of a text log or CSV table, bytes."""
        return min(1 << 20, self.total // 1024)

    @property
    def text_table_bytes(self) -> int:
        """Most CSV text (decompressed) read into a table, bytes."""
        return self._free // CSV_BYTES_PER_TEXT_BYTE

    @property
    def parquet_bytes(self) -> int:
        """Most uncompressed bytes of a Parquet table (pyarrow's table, then pandas' copy)."""
        return self._free // 4

    @property
    def frame_bytes(self) -> int:
        """Most bytes of CAN frames (the frame table) of one recording read whole."""
        return self._free // 4

    def grid_samples(self, channels: int) -> int:
        """Most samples of a resampled grid of ``channels`` channels."""
        return self._free // (GRID_BYTES_SAMPLE + GRID_BYTES_CHANNEL * max(int(channels), 1))

    @property
    def fit_rows(self) -> int:
        """Most rows of a signal table that the identification (``ident.fit``) may take."""
        return max(self.total - FIT_RESERVED, 0) // FIT_BYTES_ROW

    def describe(self) -> str:
        """``the memory budget of 2 GiB (default; --memory-budget or PTOID_MEMORY_BUDGET)``."""
        how = ("default; raise it with --memory-budget or PTOID_MEMORY_BUDGET"
               if self.source == "default" else f"from {self.source}")
        return f"the memory budget of {format_size(self.total)} ({how})"

    def refuse(self, path: str | os.PathLike[str] | None, what: str, limit: str,
               hint: str = "") -> MemoryBudgetError:
        """The one-line error: ``FILE: WHAT would exceed the LIMIT allowed by the memory
        budget of B (where B came from)[: HINT]``."""
        return MemoryBudgetError(f"{os.fspath(path) if path else 'input'}: {what} would "
                                 f"exceed the {limit} allowed by {self.describe()}"
                                 + (f": {hint}" if hint else ""))


def current() -> MemoryBudget:
    """The budget in force: :data:`ENV` if set (the CLI's ``--memory-budget`` sets it),
    else :data:`DEFAULT_BUDGET`.

    Raises
    ------
    MemoryBudgetError
        The environment variable is not a size.
    """
    text = os.environ.get(ENV)
    if text is None or not text.strip():
        return MemoryBudget()
    src = os.environ.get(ENV + "_SOURCE") or ENV
    return MemoryBudget(parse_size(text, what=src), src)


def configure(text: str, source: str = "--memory-budget") -> MemoryBudget:
    """Set the budget for this process and the worker processes it starts (through the
    environment); returns it.

    Raises
    ------
    MemoryBudgetError
        ``text`` is not a size (the message names ``source``).
    """
    n = parse_size(text, what=source)
    os.environ[ENV] = str(n)
    os.environ[ENV + "_SOURCE"] = f"{source} {text}"
    return MemoryBudget(n, f"{source} {text}")


__all__ = ("DEFAULT_BUDGET", "ENV", "MemoryBudget", "MemoryBudgetError", "configure",
           "current", "format_size", "parse_size")
