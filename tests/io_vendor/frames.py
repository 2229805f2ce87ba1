"""The frames of the vendor-style corpus, and the two comparisons every test makes.

A :class:`Frame` is what was on the bus, as a vendor tool logs it: the DLC *code* it writes
(a classic frame may carry 9-15; its payload is still 8 bytes, ISO 11898-1) and the payload.
:func:`corpus` gives a frame set that covers every DLC code of classic and FD frames, every
BRS/ESI combination, 11- and 29-bit ids, remote and error frames, on two buses.

:func:`assert_spec` checks a :class:`FrameTable` against the frames (the format
specification's meaning); :func:`assert_python_can` checks it against python-can's reader,
frame by frame, except for the fields a test names as python-can's known deviations (and the
test then asserts that python-can does deviate there, so a note never outlives the bug).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import can
import numpy as np

from pipelines.recordings.io.frames import FrameTable

#: lengths of the CAN FD DLC codes 0..15 (ISO 11898-1)
FD_LEN = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)


@dataclass(frozen=True)
class Frame:
    """One frame as a vendor tool logs it.

    Attributes
    ----------
    t_ns : int
        Time since the start of the recording, ns.
    bus : int
        Bus number as the vendors count (1-based).
    ident : int
        11- or 29-bit id (for an error frame: what the format stores, else 0).
    code : int
        DLC code as written (classic frames 0-15, FD 0-15; remote: the requested DLC).
    data : bytes
        Payload on the wire (classic: at most 8 bytes; FD: ``FD_LEN[code]``).
    """

    t_ns: int
    bus: int
    ident: int
    ext: bool = False
    remote: bool = False
    error: bool = False
    fd: bool = False
    brs: bool = False
    esi: bool = False
    code: int = 0
    data: bytes = b""

    @property
    def length(self) -> int:
        """The true payload length (``FrameTable.dlc``): a remote frame's requested length."""
        if self.remote:
            return min(self.code, 8)
        return len(self.data)


def corpus(seed: int, n_random: int = 200, *, fd: bool = True, remote: bool = True,
           error: bool = True, big_dlc: bool = True, step_ns: int = 1000,
           buses: int = 2) -> list[Frame]:
    """Frames covering every layout case, then ``n_random`` random ones, in time order.

    Parameters
    ----------
    seed : int
        Seed of the random part.
    fd, remote, error, big_dlc : bool
        Include CAN FD frames, remote frames, error frames, classic DLC codes 9-15.
    step_ns : int
        Times are multiples of this, ns (1000: text formats with µs; 10000: BLF 10 µs).
    buses : int
        Frames are spread over buses 1..buses.
    """
    rng = np.random.default_rng(seed)
    out: list[dict[str, object]] = []

    def payload(k: int) -> bytes:
        return bytes(rng.integers(0, 256, k, dtype=np.uint8))

    for code in range(16 if big_dlc else 9):
        for ext in (False, True):
            out.append(dict(ident=0x123 if not ext else 0x18FEF100 + code, ext=ext, code=code,
                            data=payload(min(code, 8))))
    if remote:
        for code in (0, 1, 8):
            out.append(dict(ident=0x7FF, remote=True, code=code))
            out.append(dict(ident=0x1FFFFFFF, ext=True, remote=True, code=code))
    if fd:
        for code in range(16):
            for brs, esi in ((False, False), (True, False), (False, True), (True, True)):
                ext = bool((code + brs) % 2)
                out.append(dict(ident=int(rng.integers(0, 2**29 if ext else 2**11)), ext=ext,
                                fd=True, brs=brs, esi=esi, code=code,
                                data=payload(FD_LEN[code])))
    if error:
        out.append(dict(ident=0, error=True))
    for _ in range(n_random):
        ext = bool(rng.random() < 0.5)
        ident = int(rng.integers(0, 2**29 if ext else 2**11))
        r = rng.random()
        if fd and r < 0.3:
            code = int(rng.integers(0, 16))
            out.append(dict(ident=ident, ext=ext, fd=True, brs=bool(rng.random() < 0.7),
                            esi=bool(rng.random() < 0.1), code=code, data=payload(FD_LEN[code])))
        elif remote and r < 0.35:
            out.append(dict(ident=ident, ext=ext, remote=True, code=int(rng.integers(0, 9))))
        elif error and r < 0.37:
            out.append(dict(ident=0, error=True))
        else:
            code = int(rng.integers(0, 16 if big_dlc else 9))
            out.append(dict(ident=ident, ext=ext, code=code, data=payload(min(code, 8))))
    order = rng.permutation(len(out))
    t = 0
    frames = []
    for k in order:
        t += int(rng.integers(1, 3000)) * step_ns
        kw = out[int(k)]
        frames.append(Frame(t_ns=t, bus=int(rng.integers(1, buses + 1)), **kw))  # type: ignore[arg-type]
    return frames


def assert_spec(table: FrameTable, frames: list[Frame], *, start_ns: int = 0,
                error_payload: bool = True, bus_names: bool = True) -> None:
    """The table holds exactly ``frames`` as the format specification means them.

    ``error_payload`` False: the format stores no id or data for error frames (ASC), so
    error rows must carry id 0 and no payload. ``bus_names``: channel names are the 0-based
    bus numbers (``"0"`` for bus 1), as for BLF and ASC.
    """
    assert len(table) == len(frames), (len(table), len(frames))
    exp_t = np.array([f.t_ns for f in frames], np.int64) + start_ns
    np.testing.assert_array_equal(table.timestamp, exp_t, err_msg="timestamp")
    for name, attr in (("is_extended", "ext"), ("is_remote", "remote"), ("is_error", "error"),
                       ("is_fd", "fd"), ("is_brs", "brs"), ("is_esi", "esi")):
        exp = np.array([getattr(f, attr) for f in frames], bool)
        if name == "is_extended" and not error_payload:
            exp &= ~np.array([f.error for f in frames], bool)
        np.testing.assert_array_equal(getattr(table, name), exp, err_msg=name)
    ids = np.array([f.ident for f in frames], np.uint32)
    np.testing.assert_array_equal(table.arbitration_id, ids, err_msg="arbitration_id")
    lengths = np.array([0 if f.error and not error_payload else f.length for f in frames])
    np.testing.assert_array_equal(table.dlc, lengths, err_msg="dlc (true payload length)")
    for k, f in enumerate(frames):
        want = b"" if f.remote or (f.error and not error_payload) else f.data
        got = bytes(table.data[k])
        assert got[:len(want)] == want and not any(got[len(want):]), (k, f, got.hex())
        if bus_names:
            assert table.channels[table.channel[k]] == str(f.bus - 1), (k, table.channels)


def read_python_can(reader: Iterable[can.Message]) -> list[can.Message]:
    """Every message of a python-can reader."""
    return list(reader)


def assert_python_can(table: FrameTable, messages: list[can.Message], *,
                      deviations: Iterable[str] = (),
                      channel: Callable[[object], str] | None = str,
                      error_ids: bool = True) -> None:
    """The table agrees with python-can's messages frame by frame.

    Compared: relative times (to 1 µs), ids, the extended/remote/error/FD/BRS/ESI flags, the
    payload bytes and the payload length (python-can's ``len(data)``; for a remote frame its
    ``dlc``, at most 8), python-can's ``dlc`` and the channel name (``channel`` maps
    python-can's channel to ours; None: not compared). ``error_ids`` False: python-can's
    error frames carry no id or data (the format stores none, or python-can drops them):
    their ids, lengths and payloads are not compared. ``deviations`` names the fields
    python-can reads against the specification in this file (``"is_fd"``, ``"is_brs"``,
    ``"dlc"``...); for those the test asserts the specification instead, and here that
    python-can does differ somewhere (so the note stays true).
    """
    assert len(table) == len(messages), (len(table), len(messages))
    dev = set(deviations)
    t = (table.timestamp - table.timestamp[0]) / 1e9
    pc = np.array([m.timestamp for m in messages])
    np.testing.assert_allclose(t, pc - pc[0], rtol=0, atol=1e-6, err_msg="relative times")
    err = np.array([m.is_error_frame for m in messages])
    fields = {"is_error": "is_error_frame", "is_extended": "is_extended_id",
              "is_remote": "is_remote_frame", "is_fd": "is_fd", "is_brs": "bitrate_switch",
              "is_esi": "error_state_indicator", "arbitration_id": "arbitration_id"}
    for name, attr in fields.items():
        ours = np.asarray(getattr(table, name))
        theirs = np.array([getattr(m, attr) for m in messages])
        if not error_ids and name in ("is_extended", "arbitration_id"):
            ours, theirs = ours[~err], theirs[~err]
        if name in dev:
            assert np.any(ours != theirs), f"python-can no longer deviates in {name}"
            continue
        np.testing.assert_array_equal(ours, theirs, err_msg=name)
    lengths = np.array([min(m.dlc, 8) if m.is_remote_frame else len(m.data)
                        for m in messages])
    pc_dlc = np.array([min(m.dlc, 8) if m.is_remote_frame else m.dlc for m in messages])
    ours_dlc = table.dlc
    if not error_ids:
        ours_dlc, lengths, pc_dlc = ours_dlc[~err], lengths[~err], pc_dlc[~err]
    np.testing.assert_array_equal(ours_dlc, lengths, err_msg="payload length")
    if "dlc" in dev:  # python-can's dlc is not the payload length somewhere
        assert np.any(ours_dlc != pc_dlc), "python-can no longer deviates in dlc"
    else:
        np.testing.assert_array_equal(ours_dlc, pc_dlc, err_msg="dlc")
    for k, m in enumerate(messages):
        if "data" not in dev and not m.is_remote_frame and (error_ids or not err[k]):
            got = bytes(table.data[k])
            assert got[:len(m.data)] == bytes(m.data) and not any(got[len(m.data):]), k
        if channel is not None and not err[k]:
            assert table.channels[table.channel[k]] == channel(m.channel), (k, m.channel)
