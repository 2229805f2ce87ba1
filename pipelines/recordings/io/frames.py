"""Columnar hand-off types of the recording readers.

``FrameTable``
    Raw CAN (and CAN FD) frames from any log format, one NumPy column per field. Every reader
    of :mod:`pipelines.recordings.io.can` returns one (or yields several, chunk by chunk).
``SignalSeries``
    One decoded signal with its own sample times (irregular, as recorded), produced by the DBC
    decoder, the MCAP reader and the table reader, consumed by the ingest step.
``ReadReport``
    What a reader saw: counts, skipped or garbled lines, truncation, damage.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Width of the payload matrix: CAN FD frames carry up to 64 bytes.
MAX_PAYLOAD = 64
#: the longest line of any text recording (CAN text logs, CSV tables), bytes: a CAN FD
#: log line is under 400; a longer one is a damaged or binary file, never copied on
MAX_LINE = 1 << 20


#: :attr:`SignalSeries.flag` values (J1939 raw values of a signal's last ranges)
FLAG_VALID = 0
FLAG_NOT_AVAILABLE = 1
FLAG_ERROR = 2

@dataclass
class FrameTable:
    """CAN frames as columns (one row per frame, in file order).

    Attributes
    ----------
    timestamp : ndarray of int64
        Frame time in nanoseconds: since the Unix epoch (UTC) when the file states an absolute
        start time (``absolute`` is True), else since the start of the recording.
    channel : ndarray of int16
        Index into ``channels`` (the bus the frame was seen on).
    channels : tuple of str
        Normalised bus names: python-can's integer channels (BLF, ASC: 0-based) become
        ``"0"``, ``"1"``...; candump's interface names stay as they are (``"can0"``).
    arbitration_id : ndarray of uint32
        11- or 29-bit identifier.
    is_extended, is_fd, is_remote, is_error : ndarray of bool
        Frame flags.
    dlc : ndarray of uint8
        Number of payload bytes (0-64, the data length, not the DLC code).
    data : ndarray of uint8, shape (n, width)
        Payload bytes, zero-padded to ``width`` (8 for classic CAN files, 64 with FD frames).
    absolute : bool
        Whether ``timestamp`` is absolute UTC.
    source : str
        File the frames came from.
    is_brs, is_esi : ndarray of bool
        CAN FD bit rate switch and error state indicator (False for classic frames; all
        False when the format does not record them).
    """

    timestamp: np.ndarray
    channel: np.ndarray
    arbitration_id: np.ndarray
    is_extended: np.ndarray
    is_fd: np.ndarray
    is_remote: np.ndarray
    is_error: np.ndarray
    dlc: np.ndarray
    data: np.ndarray
    channels: tuple[str, ...] = ()
    absolute: bool = False
    source: str = ""
    is_brs: np.ndarray = None  # type: ignore[assignment]  # filled in __post_init__
    is_esi: np.ndarray = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        n = self.timestamp.size
        if self.is_brs is None:
            self.is_brs = np.zeros(n, bool)
        if self.is_esi is None:
            self.is_esi = np.zeros(n, bool)

    def __len__(self) -> int:
        return int(self.timestamp.size)

    @classmethod
    def empty(cls, width: int = 8, source: str = "") -> FrameTable:
        """A table with no frames."""
        z = np.zeros(0, dtype=bool)
        return cls(np.zeros(0, np.int64), np.zeros(0, np.int16), np.zeros(0, np.uint32),
                   z, z.copy(), z.copy(), z.copy(), np.zeros(0, np.uint8),
                   np.zeros((0, width), np.uint8), (), False, source)

    def select(self, mask: np.ndarray) -> FrameTable:
        """The frames where ``mask`` is true (a boolean array or an index array)."""
        return FrameTable(self.timestamp[mask], self.channel[mask], self.arbitration_id[mask],
                          self.is_extended[mask], self.is_fd[mask], self.is_remote[mask],
                          self.is_error[mask], self.dlc[mask], self.data[mask], self.channels,
                          self.absolute, self.source, self.is_brs[mask], self.is_esi[mask])

    @staticmethod
    def concat(parts: list[FrameTable]) -> FrameTable:
        """Concatenate tables (chunks of one file); channel names are merged."""
        if not parts:
            return FrameTable.empty()
        names: list[str] = []
        for p in parts:
            for c in p.channels:
                if c not in names:
                    names.append(c)
        width = max(p.data.shape[1] for p in parts)
        chans = []
        datas = []
        for p in parts:
            remap = np.array([names.index(c) for c in p.channels] or [0], dtype=np.int16)
            chans.append(remap[p.channel] if len(p) else p.channel)
            d = p.data
            if d.shape[1] < width:
                d = np.pad(d, ((0, 0), (0, width - d.shape[1])))
            datas.append(d)
        return FrameTable(
            np.concatenate([p.timestamp for p in parts]), np.concatenate(chans),
            np.concatenate([p.arbitration_id for p in parts]),
            np.concatenate([p.is_extended for p in parts]),
            np.concatenate([p.is_fd for p in parts]),
            np.concatenate([p.is_remote for p in parts]),
            np.concatenate([p.is_error for p in parts]),
            np.concatenate([p.dlc for p in parts]), np.concatenate(datas), tuple(names),
            parts[0].absolute, parts[0].source, np.concatenate([p.is_brs for p in parts]),
            np.concatenate([p.is_esi for p in parts]))


@dataclass
class SignalSeries:
    """One decoded signal on its own (irregular) sample times.

    Attributes
    ----------
    name : str
        Source name: ``"Message.Signal"`` (CAN), ``"/topic.field.path"`` (MCAP) or the column.
    time : ndarray of int64
        Sample times, ns (same clock as the recording's frames/messages).
    value : ndarray of float64
        Values in the source's unit (the DBC's after scale/offset); NaN where the source said
        "not available" or "error" (see ``flag``).
    unit : str
        The source's unit ("" when none).
    flag : ndarray of uint8, optional
        0 valid, 1 not available, 2 error (J1939 ranges), per sample.
    source_address : ndarray of uint8, optional
        J1939 source address per sample (a dimension: several senders of one PGN).
    is_state : bool
        True for enumerated/state signals (value tables): resampled by hold, not interpolated.
    choices : dict
        Value table of a state signal.
    """

    name: str
    time: np.ndarray
    value: np.ndarray
    unit: str = ""
    flag: np.ndarray | None = None
    source_address: np.ndarray | None = None
    is_state: bool = False
    choices: dict[int, str] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.time.size)


@dataclass
class ReadReport:
    """What a reader saw, for the ingest report.

    Attributes
    ----------
    source : str
        The file.
    frames : int
        Frames (or messages) read.
    skipped_lines : int
        Lines that carried no frame (comments, headers, events) and were skipped on purpose.
    garbled : list of (int, str)
        (line number or byte offset, excerpt) of lines/records that could not be parsed.
    truncated_at : int or None
        Byte offset where the file ended inside a record, if it did.
    damage : str
        Description of corruption met (bad CRC, decompression error...), "" if none.
    start_time_ns : int or None
        Absolute UTC start time of the recording in ns, when the file states one.
    reader : str
        The reader that read the file (``ptoid BLF``, ``python-can SqliteReader
        (can.io.sqlite)`` for a format only python-can or one of its plugins reads).
    wall_clock : bool or None
        Whether the file itself states its start as a wall clock without a zone (an MF4
        header with the local-time flag: True; with UTC: False); None: the format's default
        (:mod:`pipelines.recordings.timezones`).
    """

    source: str
    frames: int = 0
    skipped_lines: int = 0
    garbled: list[tuple[int, str]] = field(default_factory=list)
    truncated_at: int | None = None
    damage: str = ""
    start_time_ns: int | None = None
    reader: str = ""
    wall_clock: bool | None = None

    def to_dict(self) -> dict[str, object]:
        """JSON-ready form."""
        return {"source": self.source, "frames": self.frames,
                "skipped_lines": self.skipped_lines,
                "garbled": [list(g) for g in self.garbled[:100]],
                "garbled_count": len(self.garbled), "truncated_at": self.truncated_at,
                "damage": self.damage, "start_time_ns": self.start_time_ns,
                "reader": self.reader}


from sim.errors import PtoidError  # noqa: E402


class RecordingError(PtoidError):
    """A recording cannot be read as asked (damaged, truncated, unknown format)."""
