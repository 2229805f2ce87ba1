"""Following a CAN log that is still being written (``ptoid monitor --follow FILE``).

A logger appends to its file while the monitor reads it. :class:`GrowingFile` is the file
as the readers see it: a binary stream whose reads wait (polling every ``poll`` s) for bytes
that are not written yet, and that ends when told to stop (Ctrl-C, SIGTERM: the ``stop``
event), when the file has not grown for ``idle_timeout`` s, or when the file is replaced or
shrinks (a logger that starts a new file under the same name). The format readers are the
ones of ``ptoid ingest`` (:mod:`pipelines.recordings.io.can`), unchanged: they read the stream
once from its start, so their state (an ASC header's number base, a BLF container that
straddles two writes) carries on as in a whole file.

What is counted
    Only complete frames. A text log (ASC, candump, TRC, python-can CSV) is handed over in
    whole lines: the bytes after the last line end are held back until their line end is
    written, so a line the logger is half-way through is never parsed as a frame (a candump
    payload cut after 4 of its 8 bytes would read as a 4-byte frame). A BLF log is read
    object by object: a log container is decoded when all of it is written (python-can's
    writer, like the vendors', writes one container at a time, 128 KiB of frames). When the
    follow ends inside a line or a container, that tail is not counted and the result says
    so (:attr:`FollowReport.note`), as ``--from`` does for a file cut short.

Formats
    ``.blf .asc .log .trc .csv``: the readers that read a file front to back. Compressed logs
    (``.gz``) and MF4 (which needs its whole file, summary included) cannot be followed.

Damage
    A garbled line or a damaged container in the written part is an error, as for
    ``--from`` (a monitor that followed a file for hours still writes its result first).
"""

from __future__ import annotations

import os
import re
import threading
import time as _time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, cast

from pipelines.recordings.io.frames import MAX_LINE, FrameTable, RecordingError

#: suffixes that can be followed (the readers that read front to back, uncompressed)
FOLLOW_SUFFIXES = (".asc", ".blf", ".csv", ".log", ".trc")
#: bytes read from the file at once
READ_BLOCK = 1 << 20
#: default interval between looks at the file, s
POLL_S = 0.2
#: frames fed to the monitor at once (as ``--from``: the periodic estimates do not depend on
#: how the logger's writes fell)
FEED_FRAMES = 256


class FollowError(RecordingError):
    """The followed file is damaged (not only unfinished); ``result`` holds the monitor's
    result up to the damage."""

    result: Any = None


@dataclass
class FollowReport:
    """How a follow ended.

    Attributes
    ----------
    reason : str
        ``"stopped"`` (the stop event: Ctrl-C, SIGTERM), ``"idle"`` (no growth for the idle
        timeout), ``"replaced"`` (the file was replaced, or shrank).
    read_bytes : int
        Bytes handed to the reader (whole lines of a text log).
    file_bytes : int
        Size of the file when the follow ended.
    held_bytes : int
        Bytes of an incomplete last line held back (text logs), not counted.
    notes : list of str
        What the result should say about the end.
    """

    reason: str = ""
    read_bytes: int = 0
    file_bytes: int = 0
    held_bytes: int = 0
    notes: list[str] = field(default_factory=list)

    @property
    def note(self) -> str:
        """The notes as one sentence."""
        return "; ".join(self.notes)


class GrowingFile:
    """A binary stream over a file that another process is appending to.

    Parameters
    ----------
    path : path-like
        The file (it must exist).
    whole_lines : bool
        Hand out whole lines only (text logs): a read returns as soon as at least one whole
        line is there (short reads, as a pipe). False (BLF): a read of ``n`` bytes waits
        until ``n`` bytes are written.
    stop : threading.Event
        Set to end the stream (the reads then return what is there, then ``b""``).
    poll : float
        Interval between looks at a file that has not grown, s.
    idle_timeout : float or None
        End after this long without growth, s (None: only ``stop`` ends it).
    report : FollowReport
        Filled in: how and where the stream ended.
    """

    def __init__(self, path: str | os.PathLike[str], *, whole_lines: bool,
                 stop: threading.Event, poll: float = POLL_S,
                 idle_timeout: float | None = None, report: FollowReport | None = None
                 ) -> None:
        self.path = os.fspath(path)
        self._f = open(self.path, "rb", buffering=0)  # noqa: SIM115 - closed by close()
        self._ino = os.fstat(self._f.fileno()).st_ino
        self.whole_lines = whole_lines
        self.stop = stop
        self.poll = float(poll)
        self.idle_timeout = idle_timeout
        self.report = report if report is not None else FollowReport()
        self._buf = bytearray()  # read from the file, not handed out yet
        self._pos = 0  # bytes handed out
        self._ended = False
        self._last_growth = _time.monotonic()

    # -- the IO protocol the readers use ---------------------------------------------------
    def __enter__(self) -> GrowingFile:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the file."""
        self._f.close()

    def tell(self) -> int:
        """Bytes handed out so far."""
        return self._pos

    def seek(self, offset: int, whence: int = 0) -> int:
        """Move to an absolute offset in the written part (the BLF reader's resync)."""
        if whence != 0:
            raise OSError("a followed file seeks only to absolute offsets")
        self._f.seek(offset)
        self._buf.clear()
        self._pos = offset
        return offset

    def read(self, size: int = -1) -> bytes:
        """Up to ``size`` bytes (see the class docstring for when it returns)."""
        want = READ_BLOCK if size is None or size < 0 else int(size)
        if want == 0:
            return b""
        while True:
            out = self._ready(want)
            if out is not None:
                self._pos += len(out)
                self.report.read_bytes = self._pos
                return out
            if self._ended:
                return self._rest(want)
            self._fill()

    def readline(self, size: int = -1) -> bytes:
        """One line (a TRC header); the same waiting rules as :meth:`read`."""
        while True:
            nl = self._buf.find(b"\n")
            if nl >= 0 or len(self._buf) > MAX_LINE or self._ended:
                n = nl + 1 if nl >= 0 else len(self._buf)
                if size is not None and size >= 0:
                    n = min(n, size)
                out = bytes(self._buf[:n])
                del self._buf[:n]
                self._pos += n
                return out
            self._fill()

    def __iter__(self) -> Iterator[bytes]:
        while line := self.readline():
            yield line

    # -- waiting -------------------------------------------------------------------------
    def _ready(self, want: int) -> bytes | None:
        """What a read may return now, or None to wait for more."""
        buf = self._buf
        if not buf:
            return None
        if not self.whole_lines:
            if len(buf) < want:
                return None
            out = bytes(buf[:want])
            del buf[:want]
            return out
        cut = buf.rfind(b"\n", 0, want)
        if cut < 0:
            if len(buf) <= MAX_LINE:
                return None  # a line still being written
            cut = min(want, len(buf)) - 1  # no line is this long: the reader says so
        out = bytes(buf[:cut + 1])
        del buf[:cut + 1]
        return out

    def _rest(self, want: int) -> bytes:
        """At the end: a BLF read gets what there is (its reader notes the cut), a text
        log's incomplete last line is held back and noted."""
        if not self._buf:
            return b""
        if self.whole_lines:
            rep = self.report
            if not rep.held_bytes:
                rep.held_bytes = len(self._buf)
                rep.notes.append(
                    f"the file ends inside a line at byte {self._pos} ({len(self._buf)} "
                    "byte(s) without a line end, still being written): not counted")
            return b""
        out = bytes(self._buf[:want])
        del self._buf[:want]
        self._pos += len(out)
        self.report.read_bytes = self._pos
        return out

    def _fill(self) -> None:
        """Read what the writer has added, or wait one poll interval; decide the end."""
        if self.stop.is_set():
            self._end("stopped")
            return
        chunk = self._f.read(READ_BLOCK)
        if chunk:
            self._buf += chunk
            self._last_growth = _time.monotonic()
            return
        size, ino = self._stat()
        here = self._f.tell()
        if ino != self._ino or size < here:
            self._end("replaced")
            self.report.notes.append(
                f"the file was replaced or shrank to {size} bytes while {here} were read "
                "(a logger that started a new file under this name?): followed up to there")
            return
        if self.idle_timeout is not None and \
                _time.monotonic() - self._last_growth >= self.idle_timeout:
            self._end("idle")
            return
        self.stop.wait(self.poll)

    def _stat(self) -> tuple[int, int]:
        try:
            st = os.stat(self.path)
        except OSError:
            return -1, -1  # removed: as replaced
        return int(st.st_size), int(st.st_ino)

    def _end(self, reason: str) -> None:
        self._ended = True
        rep = self.report
        if not rep.reason:
            rep.reason = reason
        try:
            rep.file_bytes = os.fstat(self._f.fileno()).st_size
        except OSError:
            rep.file_bytes = self._f.tell()


# -- readers over a growing file ----------------------------------------------------------
_ASC_BODY = re.compile(rb"^[ \t]*(begin[ \t]+triggerblock|[-+.\d])", re.IGNORECASE | re.M)


def _header_written(suffix: str, head: bytes) -> bool:
    """Whether the whole header of a text log is written: the ASC and TRC readers read their
    header once (number base, time mode, start time, columns) before the frames."""
    if suffix == ".asc":
        return _ASC_BODY.search(head) is not None
    if suffix == ".trc":
        return any(line.strip() and not line.lstrip().startswith(b";")
                   for line in head.splitlines(keepends=True) if line.endswith(b"\n"))
    return True


def open_following(path: str | os.PathLike[str], *, stop: threading.Event,
                   poll: float = POLL_S, idle_timeout: float | None = None
                   ) -> tuple[Any, FollowReport]:
    """The format reader of ``path`` reading it as a :class:`GrowingFile`.

    Returns ``(reader, report)``: iterate ``reader.blocks()`` for the frames as they are
    written; ``report`` says how the follow ended. Waits (within ``stop`` and
    ``idle_timeout``) until an ASC or TRC header is written whole.

    Raises
    ------
    RecordingError
        A file that does not exist or whose format cannot be followed.
    """
    from pipelines.recordings.io.can._base import TextLogReader
    from pipelines.recordings.io.can.registry import reader_class

    p = os.fspath(path)
    suffix = Path(p).suffix.lower()
    if suffix not in FOLLOW_SUFFIXES:
        raise RecordingError(
            f"{p}: --follow reads {', '.join(FOLLOW_SUFFIXES)} logs that are still being "
            f"written; a {suffix or 'suffix-less'} file cannot be followed (a .gz or an MF4 "
            "file is read whole: use --from once it is complete)")
    cls = reader_class(p)  # the missing-file and unknown-format messages
    if not os.path.isfile(p):
        raise RecordingError(f"{p}: no such file")
    whole_lines = issubclass(cls, TextLogReader)
    report = FollowReport()
    if whole_lines and suffix in (".asc", ".trc"):
        _wait_for_header(p, suffix, stop, poll, idle_timeout)

    class Following(cls):  # type: ignore[valid-type, misc]
        """The format's reader over the growing file."""

        scan_bytes = 1  # BLF: decode each log container as soon as it is read

        def _open_binary(self) -> IO[bytes]:
            return cast(IO[bytes], GrowingFile(self.path, whole_lines=whole_lines, stop=stop,
                                               poll=poll, idle_timeout=idle_timeout,
                                               report=report))

        def blocks(self) -> Iterator[FrameTable]:
            """Frames in the blocks the reader makes them, as soon as they are read."""
            return self._blocks()  # type: ignore[no-any-return]

    return Following(p, salvage=True), report


def _wait_for_header(path: str, suffix: str, stop: threading.Event, poll: float,
                     idle_timeout: float | None) -> None:
    t0 = _time.monotonic()
    size = -1
    while not stop.is_set():
        with open(path, "rb") as f:
            head = f.read(1 << 16)
        if _header_written(suffix, head) or len(head) >= 1 << 16:
            return
        if len(head) != size:
            size, t0 = len(head), _time.monotonic()
        if idle_timeout is not None and _time.monotonic() - t0 >= idle_timeout:
            return
        stop.wait(poll)


def follow_recording(path: str | os.PathLike[str], monitor: Any, *,
                     stop: threading.Event | None = None, poll: float = POLL_S,
                     idle_timeout: float | None = None) -> Any:
    """Run the monitor over a CAN log while it is being written (``--follow``).

    Parameters
    ----------
    path : path-like
        The log (``.blf .asc .log .trc .csv``).
    monitor : Monitor
        The monitor (:class:`pipelines.live.monitor.Monitor`).
    stop : threading.Event, optional
        Set it to end the follow (the CLI sets it on Ctrl-C and SIGTERM).
    poll : float
        Interval between looks at a file that has not grown, s.
    idle_timeout : float or None
        End when the file has not grown for this long, s (None: only ``stop`` ends it).

    Returns
    -------
    MonitorResult
        Status ``"interrupted"`` (stopped), ``"idle timeout"`` or ``"file replaced"``; its
        warnings say where an unfinished tail was left uncounted.

    Raises
    ------
    FollowError
        Damage in the written part (its ``result`` is the result up to there).
    """
    if poll <= 0 or not poll < float("inf"):
        raise RecordingError(f"--poll: expected a positive interval in s, found {poll!r}")
    if idle_timeout is not None and not idle_timeout > 0:
        raise RecordingError(f"--idle-timeout: expected a positive time in s, found "
                             f"{idle_timeout!r}")
    stop = stop if stop is not None else threading.Event()
    reader, report = open_following(path, stop=stop, poll=poll, idle_timeout=idle_timeout)
    rep = reader.report
    for block in reader.blocks():
        for a in range(0, len(block), FEED_FRAMES):
            monitor.feed_frames(_rows(block, a, a + FEED_FRAMES))
        if rep.garbled or rep.damage:
            _damaged(path, monitor, rep)
    if rep.garbled or (rep.damage and rep.truncated_at is None):
        _damaged(path, monitor, rep)
    if rep.truncated_at is not None:
        report.notes.append(
            f"the file ends inside a record at byte {rep.truncated_at} (still being written): "
            "the frames before it are counted")
    if report.reason == "stopped" and report.file_bytes > report.read_bytes + \
            report.held_bytes and rep.truncated_at is None:
        report.notes.append(f"stopped after {report.read_bytes:,} of the file's "
                            f"{report.file_bytes:,} bytes")
    monitor.warnings.extend(report.notes)
    status = {"stopped": "interrupted", "idle": "idle timeout",
              "replaced": "file replaced"}.get(report.reason, "end of recording")
    return monitor.finish(status)


def _rows(t: FrameTable, a: int, b: int) -> FrameTable:
    return t.select(slice(a, b)) if (a, b) != (0, len(t)) else t  # type: ignore[arg-type]


def _damaged(path: str | os.PathLike[str], monitor: Any, rep: Any) -> None:
    what = rep.damage if not rep.garbled else (
        f"{len(rep.garbled)} unreadable line(s), the first at {rep.garbled[0][0]}: "
        f"{rep.garbled[0][1]!r}")
    err = FollowError(f"{os.fspath(path)}: {what}; the frames before it are in the result; "
                      "`ptoid ingest --salvage` reads the rest once the file is complete")
    err.result = monitor.finish("damaged")
    raise err


__all__ = ("FOLLOW_SUFFIXES", "FollowError", "FollowReport", "GrowingFile", "follow_recording",
           "open_following")
