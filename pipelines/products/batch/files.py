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
import re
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


#: the temporary names ptoid writes (:func:`pipelines.atomic.tmp_name`, the staging folders
#: ``.NAME.<pid>-<8 hex>.tmp`` and the set-aside folders ``.NAME.old-<8 hex>.tmp``): the
#: only names :func:`sweep` removes
OWN_TMP = re.compile(r"^\.(?P<name>.+)\.(?:\d+-[0-9a-f]{8}|old-[0-9a-f]{8})\.tmp$")
#: the mark of a folder a ptoid batch writes (in :data:`STATE_DIR`)
OWNER = "owner.json"
#: the batch's own files at the top of the folder
TOP_FILES = ("summary.csv", "summary.parquet", "summary.html")


def is_report_folder(path: Path) -> bool:
    """Whether ``path`` is a report folder a ptoid batch wrote (its ``manifest.json``)."""
    doc = read_json(path / "manifest.json") if path.is_dir() else None
    return isinstance(doc, dict) and doc.get("ptoid_batch") == 1


def claim(out: Path, adopt: bool = False) -> None:
    """Make sure the batch may write ``out``: a new or empty folder (marked as a batch's),
    or one a ptoid batch wrote (:data:`OWNER`, or the ``_batch`` folder of an older
    version) whose summary files are still the ones it wrote.

    With ``adopt`` (``--force``) a folder holding other files is taken as well: they are
    never deleted, moved or overwritten (the sweep and the swaps touch only the batch's own
    names), and a summary file of the batch's name that is not its own still refuses.

    Raises
    ------
    BatchError
        The folder holds files a batch did not write, or a summary file was changed
        since: nothing is deleted or overwritten, the message names them.
    """
    state = out / STATE_DIR
    if not state.is_dir():
        there = sorted(p.name for p in out.iterdir())
        if there and not adopt:
            raise BatchError(
                f"output folder {out} holds files a ptoid batch did not write "
                f"({', '.join(there[:6])}{', ...' if len(there) > 6 else ''}); give a new or "
                "empty folder, or --force to write beside them (a batch never deletes or "
                "overwrites what it did not write)")
        mine = [n for n in TOP_FILES if n in there]
        if mine:
            raise BatchError(f"{', '.join(mine)} in {out} {'is' if len(mine) == 1 else 'are'} "
                             "not a batch's: move them away or give another --out; nothing "
                             "was overwritten")
        state.mkdir()
    owner = read_json(state / OWNER)
    written = owner.get("written", {}) if isinstance(owner, dict) else {}
    changed = [n for n in TOP_FILES if (out / n).is_file() and n in written
               and file_hash(out / n) != written[n]]
    foreign = [n for n in TOP_FILES if (out / n).exists() and n not in written
               and isinstance(owner, dict)]
    if changed or foreign:
        names = ", ".join(changed + foreign)
        raise BatchError(f"{names} in {out} {'was' if len(changed + foreign) == 1 else 'were'} "
                         "not written by this batch folder's runs (changed or put there since)"
                         ": move them away or give another --out; nothing was overwritten")
    if not isinstance(owner, dict):
        write_json(state / OWNER, {"ptoid_batch": 1, "written": {
            n: file_hash(out / n) for n in TOP_FILES if (out / n).is_file()}})


def record_written(out: Path, names: list[str]) -> None:
    """Note the content hashes of the batch's own top files just written (:func:`claim`)."""
    state = out / STATE_DIR
    owner = read_json(state / OWNER)
    doc: dict[str, Any] = owner if isinstance(owner, dict) else {"ptoid_batch": 1}
    written: dict[str, str] = dict(doc.get("written") or {})
    written.update({n: file_hash(out / n) for n in names if (out / n).is_file()})
    doc["written"] = written
    write_json(state / OWNER, doc)


def swap_in(staging: Path, final: Path) -> None:
    """Move the complete folder ``staging`` to ``final``, replacing an older report folder.

    Only a report folder the batch wrote is replaced (:func:`is_report_folder`); anything
    else at ``final`` (a user's file or folder of that name) is an error and left as it is.
    Files in the older folder that its manifest does not list (a user's notes) are carried
    over into the new one. The older folder is first renamed aside
    (``.NAME.old-<id>.tmp``); a kill between the two renames leaves it there, and
    :func:`sweep` puts it back.

    Raises
    ------
    BatchError
        ``final`` exists and is not a report folder a batch wrote.
    """
    old = None
    if final.exists() or final.is_symlink():
        if final.is_symlink() or not is_report_folder(final):
            raise BatchError(f"{final} exists and is not a report folder a ptoid batch wrote: "
                             "not replaced; move it away or give another --out")
        doc = read_json(final / "manifest.json") or {}
        own = set(doc.get("files", [])) | {"manifest.json"}
        for p in list(final.iterdir()):
            if p.name not in own and not (staging / p.name).exists():
                os.replace(p, staging / p.name)  # a user's file: kept in the new folder
        old = final.with_name(f".{final.name}.old-{uuid.uuid4().hex[:8]}.tmp")
        os.replace(final, old)
    os.replace(staging, final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def sweep(out: Path) -> list[Path]:
    """Remove the temporary files and staging folders of killed runs (ptoid's own
    temporary names, :data:`OWN_TMP`) from ``out`` and from its report folders; an older
    report folder that was renamed aside but not replaced is restored. Nothing else is
    touched: a user's ``.draft.tmp`` or ``project/.build.tmp/`` stays."""
    removed: list[Path] = []
    dirs = [out] + [d for d in out.iterdir() if d.is_dir() and not d.name.endswith(".tmp")
                    and is_report_folder(d)]
    for d in dirs:
        for p in list(d.iterdir()):
            if not OWN_TMP.match(p.name):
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
