"""Atomic file writes: a temporary sibling, flushed to disk, then renamed over the name.

A reader, or a batch resumed after ``kill -9``, therefore sees either the previous complete
file or the new complete one, never a half-written one. The temporary name is a dot name
that carries the writer's process id and a random part and ends in ``.tmp``
(:func:`tmp_name`), so that a batch can tell its own leftovers from anyone else's files.
Every writer of ptoid's products (reports, batch files, monitor results) goes through
:func:`atomic_write`.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Callable
from pathlib import Path


def tmp_name(path: Path) -> Path:
    """A unique temporary sibling of ``path``: ``.NAME.<pid>-<8 hex>.tmp``."""
    return path.with_name(f".{path.name}.{os.getpid()}-{uuid.uuid4().hex[:8]}.tmp")


def atomic_write(path: str | os.PathLike[str], write: Callable[[Path], None], *,
                 fsync: bool = True) -> Path:
    """Write ``path`` atomically: ``write(tmp)`` fills a new temporary sibling (created
    with the user's umask), which is flushed to disk (``fsync``) and renamed over
    ``path``; on any error the temporary file is removed and the error raised."""
    p = Path(path)
    t = tmp_name(p)
    try:
        t.touch(exist_ok=False)
        write(t)
        if fsync:
            with open(t, "rb+") as fh:
                os.fsync(fh.fileno())
        os.replace(t, p)
    except BaseException:
        t.unlink(missing_ok=True)
        raise
    return p


def write_bytes(path: str | os.PathLike[str], data: bytes, *, fsync: bool = True) -> Path:
    """Write ``data`` to ``path`` atomically (:func:`atomic_write`)."""
    def write(t: Path) -> None:
        t.write_bytes(data)

    return atomic_write(path, write, fsync=fsync)


def write_text(path: str | os.PathLike[str], text: str, *, fsync: bool = True) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically (:func:`atomic_write`)."""
    return write_bytes(path, text.encode("utf-8"), fsync=fsync)
