"""Crash-safe files of a batch: atomic writes, content hashes, the run lock, the sweep.

Every file a batch writes goes to a temporary name in its final folder (a dot name ending in
``.tmp``) and is renamed over the final name with :func:`os.replace`, so a reader, or a batch
resumed after ``kill -9``, sees either the previous complete file or the new complete one.
A recording's report folder is built the same way: in a ``.NAME.<id>.tmp`` staging folder
that is renamed into place once complete, manifest included. :func:`sweep` removes what a
killed run left behind.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

# the atomic writers live in pipelines.atomic; batch code imports them from here too
from pipelines.atomic import tmp_name as tmp_name
from pipelines.atomic import write_bytes as write_bytes
from pipelines.atomic import write_text
from sim.errors import PtoidError

#: sub-folder of the output folder with the batch's own bookkeeping
STATE_DIR = "_batch"
CHUNK = 1 << 20


class BatchError(PtoidError):
    """A batch cannot run: bad inputs, output folder, map, scheduler (one-line message)."""


def write_json(path: str | os.PathLike[str], doc: Any) -> Path:
    """Write ``doc`` as JSON atomically (NaN/inf are not valid JSON: give None)."""
    return write_text(path, json.dumps(doc, indent=1, allow_nan=False, default=str))


def read_json(path: Path) -> Any:
    """The JSON document at ``path``, or None if it is missing or unreadable."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def file_hash(path: str | os.PathLike[str]) -> str:
    """``sha256:<hex>`` of the file's content."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(CHUNK):
            h.update(chunk)
    return f"sha256:{h.hexdigest()}"


def text_hash(obj: Any) -> str:
    """``sha256:<hex>`` of a JSON-serialisable object (sorted keys)."""
    raw = json.dumps(obj, sort_keys=True, default=str).encode("utf-8")
    return f"sha256:{hashlib.sha256(raw).hexdigest()}"


def swap_in(staging: Path, final: Path) -> None:
    """Move the complete folder ``staging`` to ``final``, replacing an older ``final``.

    The older folder is first renamed aside (``.NAME.old-<id>.tmp``); a kill between the two
    renames leaves it there, and :func:`sweep` puts it back.
    """
    old = None
    if final.exists():
        old = final.with_name(f".{final.name}.old-{uuid.uuid4().hex[:8]}.tmp")
        os.replace(final, old)
    os.replace(staging, final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def sweep(out: Path) -> list[Path]:
    """Remove temporary files and staging folders of killed runs under ``out`` (two levels
    deep); an older report folder that was renamed aside but not replaced is restored."""
    removed: list[Path] = []
    dirs = [out] + [d for d in out.iterdir() if d.is_dir() and not d.name.endswith(".tmp")]
    for d in dirs:
        for p in list(d.iterdir()):
            if not (p.name.startswith(".") and p.name.endswith(".tmp")):
                continue
            if d == out and p.is_dir() and ".old-" in p.name:
                final = out / p.name[1:].rsplit(".old-", 1)[0]
                if not final.exists():
                    os.replace(p, final)
                    continue
            if p.is_dir():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)
            removed.append(p)
    return removed


@contextlib.contextmanager
def run_lock(out: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``out`` for the run (released by the kernel on kill -9)."""
    import fcntl

    state = out / STATE_DIR
    state.mkdir(exist_ok=True)
    fh = open(state / "lock", "a+")  # noqa: SIM115 - held for the whole run
    try:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise BatchError(f"output folder {out} is in use by another ptoid batch; wait for "
                             "it or give another --out") from None
        yield
    finally:
        fh.close()
