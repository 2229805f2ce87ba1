"""Random frame sets written with python-can's own writers, and the cross-check against
python-can's readers."""

from __future__ import annotations

import gzip
import shutil
from pathlib import Path

import can
import numpy as np
import pytest

from pipelines.recordings.io.frames import FrameTable

#: Start of the synthetic recordings (Unix time, s): a whole millisecond, as BLF stores it.
T0 = 1_700_000_000.5


def random_messages(n: int, seed: int, *, fd: bool = True, remote: bool = True,
                    error: bool = True, channels: int = 3,
                    names: tuple[str, ...] | None = None) -> list[can.Message]:
    """``n`` messages: classic/extended ids, FD (with BRS), remote and error frames."""
    rng = np.random.default_rng(seed)
    out = []
    t = T0
    for _ in range(n):
        t += float(rng.integers(1, 2000)) * 1e-6
        ext = bool(rng.random() < 0.5)
        is_err = error and rng.random() < 0.02
        is_fd = fd and not is_err and rng.random() < 0.2
        is_rem = remote and not is_fd and not is_err and rng.random() < 0.05
        size = int(rng.choice([0, 1, 8, 12, 24, 64])) if is_fd else int(rng.integers(0, 9))
        ch = int(rng.integers(0, len(names) if names else channels))
        out.append(can.Message(
            timestamp=round(t, 6), arbitration_id=int(rng.integers(0, 2**29 if ext else 2**11)),
            is_extended_id=ext, is_fd=is_fd, is_remote_frame=is_rem, is_error_frame=is_err,
            bitrate_switch=is_fd and bool(rng.random() < 0.5), dlc=size,
            data=None if is_rem or is_err else bytes(rng.integers(0, 256, size, np.uint8)),
            channel=names[ch] if names else ch, is_rx=bool(rng.random() < 0.8)))
    return out


def write_log(path: Path, messages: list[can.Message], **kwargs: object) -> Path:
    """Write with python-can's writer for the suffix (``.gz``: written plain, then zipped)."""
    plain = path.with_suffix("") if path.suffix == ".gz" else path
    writer = can.Logger(str(plain), **kwargs)
    for m in messages:
        writer.on_message_received(m)
    writer.stop()
    if path.suffix == ".gz":
        with open(plain, "rb") as src, gzip.open(path, "wb") as dst:
            shutil.copyfileobj(src, dst)
        plain.unlink()
    return path


def assert_matches_python_can(table: FrameTable, messages: list[can.Message], *,
                              tol_s: float, start_ns: int = 0,
                              channel: object = lambda c: str(c)) -> None:
    """Same frames as python-can's reader: timestamps within ``tol_s``, ids, flags, dlc, data,
    channel (``channel`` maps python-can's channel to our name; None skips it)."""
    assert len(table) == len(messages)
    t = (table.timestamp - start_ns) / 1e9
    pc_t = np.array([m.timestamp for m in messages])
    np.testing.assert_allclose(t, pc_t, rtol=0, atol=tol_s)
    err = np.array([m.is_error_frame for m in messages])
    np.testing.assert_array_equal(table.is_error, err)
    ok = ~err  # python-can's error frames carry no id or data (candump, ASC)
    for name, attr in (("arbitration_id", "arbitration_id"), ("is_extended", "is_extended_id"),
                       ("is_fd", "is_fd"), ("is_remote", "is_remote_frame"), ("dlc", "dlc")):
        ours = getattr(table, name)[ok]
        theirs = np.array([getattr(m, attr) for m in messages])[ok]
        np.testing.assert_array_equal(ours, theirs, err_msg=name)
    for k in np.flatnonzero(ok):
        m = messages[k]
        assert bytes(table.data[k, :len(m.data)]) == bytes(m.data), k
        assert not table.data[k, len(m.data):].any(), k
        if channel is not None:
            assert table.channels[table.channel[k]] == channel(m.channel), k  # type: ignore[operator]


@pytest.fixture(scope="session")
def messages() -> list[can.Message]:
    return random_messages(3000, seed=7)
