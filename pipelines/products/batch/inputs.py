"""The recordings of a batch: files, folders and glob patterns → recording paths.

Folders are scanned (not recursively) for files with a recording suffix; sidecars
(``*.signals.toml``, ``*.truth.json``, ``*.expected.json``) and hidden files are skipped.
A glob that matches nothing, a missing file or a folder that cannot be read is an error
before anything runs (:class:`BatchError`), so nothing is half done.
"""

from __future__ import annotations

import glob
import hashlib
import os
from collections.abc import Iterable
from pathlib import Path

from pipelines.products.batch.files import BatchError
from pipelines.recordings.formats import RECORDING_SUFFIXES
from pipelines.recordings.sidecar import sidecar_map

__all__ = ["discover", "folder_names", "sidecar_map"]

SIDECARS = (".signals.toml", ".truth.json", ".expected.json")


def is_recording(path: Path) -> bool:
    """Whether the file name looks like a recording (``.gz`` looked through)."""
    name = path.name.lower()
    if name.startswith(".") or name.endswith(SIDECARS):
        return False
    if name.endswith(".gz"):
        name = name[:-3]
    return name.endswith(RECORDING_SUFFIXES)


def _scan(folder: Path) -> list[Path]:
    try:
        with os.scandir(folder) as it:
            entries = sorted(it, key=lambda e: e.name)
    except PermissionError as exc:
        raise BatchError(f"cannot read folder {folder}: {exc.strerror or 'permission denied'}"
                         ) from None
    except OSError as exc:
        raise BatchError(f"cannot read folder {folder}: {exc.strerror or exc}") from None
    return [Path(e.path) for e in entries if e.is_file() and is_recording(Path(e.name))]


def discover(inputs: Iterable[str | os.PathLike[str]], *, exclude: Path | None = None
             ) -> list[Path]:
    """The recordings named by ``inputs`` (files, folders, globs), absolute, in order, each
    once. ``exclude``: a folder whose content is never a recording (the output folder)."""
    found: list[Path] = []
    items = [os.fspath(i) for i in inputs]
    if not items:
        raise BatchError("no inputs: give recordings, folders or glob patterns")
    for item in items:
        p = Path(item)
        if p.is_dir():
            got = _scan(p)
            if not got:
                raise BatchError(f"folder {p} holds no recordings (looked for "
                                 f"{', '.join(RECORDING_SUFFIXES)})")
            found += got
        elif p.is_file():
            found.append(p)
        elif glob.has_magic(item):
            got = [Path(m) for m in sorted(glob.glob(item, recursive=True))]
            got = [m for m in got if m.is_file() and is_recording(m)]
            if not got:
                raise BatchError(f"pattern {item!r} matches no recording")
            found += got
        elif p.exists():
            raise BatchError(f"{p} is neither a file nor a folder")
        else:
            raise BatchError(f"{p}: no such file or folder")
    seen: set[Path] = set()
    out: list[Path] = []
    ex = exclude.resolve() if exclude is not None else None
    for f in found:
        a = f.resolve()
        if a in seen or (ex is not None and ex in a.parents):
            continue
        seen.add(a)
        out.append(a)
    if not out:
        raise BatchError("no recordings among the inputs")
    return out


def folder_names(paths: list[Path]) -> dict[Path, str]:
    """The report sub-folder of each recording: its file name, with a short hash of its
    folder appended where two recordings share a name."""
    by_name: dict[str, list[Path]] = {}
    for p in paths:
        by_name.setdefault(p.name, []).append(p)
    names = {}
    for name, group in by_name.items():
        for p in group:
            if len(group) == 1:
                names[p] = name
            else:
                h = hashlib.sha1(str(p.parent).encode()).hexdigest()[:8]
                names[p] = f"{name}-{h}"
    return names


