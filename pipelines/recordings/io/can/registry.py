"""One registry from lower-case file suffix to CAN log reader, behind two entry points.

>>> table, report = read_frames("run.blf")                       # doctest: +SKIP
>>> reader = iter_frames("big.blf", chunk_frames=500_000)          # doctest: +SKIP
>>> for chunk in reader: ...                                       # doctest: +SKIP
>>> reader.report                                                  # doctest: +SKIP

The suffix decides the format, as in python-can's ``LogReader``; ``X.gz`` is read as ``X``
through gzip (byte offsets in reports are then offsets in the decompressed stream). A suffix
without a ptoid reader that python-can reads (its own ``.db``, or a reader plugin of an
installed package) goes through ``can.LogReader``
(:class:`~pipelines.recordings.io.can.pycan.PythonCanReader`); the report's ``reader`` names
which reader read the file.
"""

from __future__ import annotations

import os
import pathlib
from importlib import import_module

from pipelines.recordings.io.frames import FrameTable, ReadReport, RecordingError

from ._base import CanLogReader

#: suffix -> (module, class) of the reader; modules are imported on first use.
READERS: dict[str, tuple[str, str]] = {
    ".asc": ("pipelines.recordings.io.can.asc", "ASCReader"),
    ".blf": ("pipelines.recordings.io.can.blf", "BLFReader"),
    ".csv": ("pipelines.recordings.io.can.csv", "CSVReader"),
    ".log": ("pipelines.recordings.io.can.candump", "CandumpReader"),
    ".mf4": ("pipelines.recordings.io.can.mf4", "MF4Reader"),
    ".trc": ("pipelines.recordings.io.can.trc", "TRCReader"),
}

#: Suffixes that may also carry ``.gz`` (MF4 needs a seekable file).
GZ_OK = (".asc", ".blf", ".csv", ".log", ".trc")

SUPPORTED_SUFFIXES: tuple[str, ...] = tuple(sorted(READERS)) + tuple(s + ".gz" for s in GZ_OK)


def reader_class(path: str | os.PathLike[str]) -> type[CanLogReader]:
    """The reader class for a file name, from its lower-case suffix.

    Raises
    ------
    RecordingError
        For a suffix without a reader: ``No read support for unknown log format ".xyz"``.
    """
    suffixes = [s.lower() for s in pathlib.PurePath(os.fspath(path)).suffixes]
    suffix = suffixes[-1] if suffixes else ""
    if suffix == ".gz":
        inner = suffixes[-2] if len(suffixes) > 1 else ""
        key = inner if inner in GZ_OK else None
        shown = inner + ".gz"
    else:
        key = suffix if suffix in READERS else None
        shown = suffix
    if key is None:
        from .pycan import PythonCanReader, python_can_suffixes

        theirs = python_can_suffixes()
        inner = shown.removesuffix(".gz")
        if inner in theirs and inner not in READERS:  # X, X.gz: python-can's or a plugin's
            return PythonCanReader
        extra = sorted(set(theirs) - set(READERS))
        raise RecordingError(
            f'No read support for unknown log format "{shown}" (file {os.fspath(path)}); '
            f"supported: {', '.join(SUPPORTED_SUFFIXES)}"
            + (f", and through python-can: {', '.join(extra)}" if extra else "")
            + " (python-can reader plugins add more)")
    module, name = READERS[key]
    cls: type[CanLogReader] = getattr(import_module(module), name)
    return cls


def open_frames(path: str | os.PathLike[str], *, chunk_frames: int = 1_000_000,
                salvage: bool = False) -> CanLogReader:
    """A reader object for ``path``: iterate it for chunks, then read ``.report``.

    Parameters
    ----------
    path : str or path-like
        CAN log (``.blf .asc .log .trc .csv .mf4``; text formats and BLF also ``.gz``).
    chunk_frames : int
        Frames per chunk (bounded memory: about 100 bytes per frame of an 8-byte file).
    salvage : bool
        Read everything readable from a damaged file instead of raising; the report lists
        what was lost (garbled lines with numbers and excerpts, truncation offset, damage).
    """
    return reader_class(path)(path, chunk_frames=chunk_frames, salvage=salvage)


def iter_frames(path: str | os.PathLike[str], *, chunk_frames: int = 1_000_000,
                salvage: bool = False) -> CanLogReader:
    """Iterate the frames of ``path`` in chunks of ``chunk_frames``.

    Returns the reader (an iterator of :class:`FrameTable`); its ``report`` is complete once
    iteration has ended. The concatenated chunks equal :func:`read_frames`' table for any
    ``chunk_frames``.
    """
    return open_frames(path, chunk_frames=chunk_frames, salvage=salvage)


def read_frames(path: str | os.PathLike[str], *, salvage: bool = False
                ) -> tuple[FrameTable, ReadReport]:
    """All frames of ``path`` in one table, and the read report.

    Raises
    ------
    RecordingError
        Unknown suffix, missing file, or (unless ``salvage``) a damaged file; the message
        names the file and the line, byte offset or container.
    """
    reader = open_frames(path, salvage=salvage)
    table = reader.read_all()
    return table, reader.report
