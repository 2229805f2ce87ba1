"""MF4 bus logs through asammdf's record arrays, against python-can's MF4Reader (frame by
frame), the frames written (every layout), and asammdf's own ``extract_bus_logging``."""

from __future__ import annotations

from pathlib import Path

import can
import numpy as np
import pytest
from mf4_files import (
    BLF,
    DBC,
    assert_same_frames,
    frames_of,
    random_frames,
    write_bus_mf4,
)

from pipelines.recordings.io.can import iter_frames, read_frames
from pipelines.recordings.io.can.dbc import CanDecoder
from pipelines.recordings.io.frames import FrameTable, RecordingError


def _pycan_messages(frames: FrameTable) -> list[can.Message]:
    out = []
    for k in range(len(frames)):
        n = int(frames.dlc[k])
        out.append(can.Message(
            timestamp=frames.timestamp[k] / 1e9, arbitration_id=int(frames.arbitration_id[k]),
            is_extended_id=bool(frames.is_extended[k]), is_fd=bool(frames.is_fd[k]),
            is_remote_frame=bool(frames.is_remote[k]), is_error_frame=bool(frames.is_error[k]),
            bitrate_switch=bool(frames.is_fd[k]),
            error_state_indicator=bool(frames.is_fd[k] and k % 3 == 0), dlc=n,
            data=None if frames.is_remote[k] or frames.is_error[k]
            else frames.data[k, :n].tobytes(),
            channel=int(frames.channels[frames.channel[k]])))
    return out


def test_python_can_writer_file_frame_by_frame(tmp_path: Path) -> None:
    """python-can's MF4Writer (3 groups: data, error, remote; FD; 3 buses) read by both."""
    frames = random_frames(3000, seed=1, buses=3)
    path = tmp_path / "pc.mf4"
    w = can.Logger(str(path))
    for m in _pycan_messages(frames):
        w.on_message_received(m)
    w.stop()
    ours, rep = read_frames(path)
    theirs = list(can.LogReader(str(path)))
    assert len(ours) == len(theirs) == 3000 and rep.frames == 3000
    # times: python-can's float seconds since 1970 resolve 0.24 µs; 1 µs
    np.testing.assert_allclose(ours.timestamp / 1e9, [m.timestamp for m in theirs], rtol=0,
                               atol=1e-6)
    for name, attr in (("arbitration_id", "arbitration_id"), ("is_extended", "is_extended_id"),
                       ("is_fd", "is_fd"), ("is_remote", "is_remote_frame"),
                       ("is_error", "is_error_frame"), ("is_brs", "bitrate_switch"),
                       ("is_esi", "error_state_indicator")):
        np.testing.assert_array_equal(getattr(ours, name), [getattr(m, attr) for m in theirs],
                                      err_msg=name)
    ok = ~ours.is_error  # error frames: no payload to compare
    np.testing.assert_array_equal(ours.dlc[ok], [theirs[k].dlc for k in np.flatnonzero(ok)])
    for k in np.flatnonzero(ok):
        m = theirs[k]
        assert ours.data[k, :len(m.data)].tobytes() == bytes(m.data), k
        assert not ours.data[k, len(m.data):].any(), k
        assert ours.channels[ours.channel[k]] == str(m.channel), k
    # and against what was written: python-can kept every frame, in time order
    ref = frames_of(frames)
    np.testing.assert_allclose(ours.timestamp, ref.timestamp, rtol=0, atol=1000)
    np.testing.assert_array_equal(ours.arbitration_id, ref.arbitration_id)
    assert ours.is_fd.any() and ours.is_remote.any() and ours.is_error.any()
    assert ours.is_brs.any() and ours.is_esi.any() and not (ours.is_esi & ~ours.is_fd).any()
    assert ours.data.shape[1] == 64


@pytest.mark.parametrize("layout", ["full", "per_bus", "per_id"])
def test_layouts_give_the_frames_written(tmp_path: Path, layout: str) -> None:
    fd = layout != "per_id"
    frames = random_frames(4000, seed=len(layout), fd=fd, remote=layout == "full",
                           error=layout == "full", buses=1 if layout == "per_id" else 2,
                           ids=40 if layout == "per_id" else None)
    path = write_bus_mf4(tmp_path / f"{layout}.mf4", frames, layout)
    keep = np.ones(len(frames), bool) if layout == "full" else ~frames.is_remote & \
        ~frames.is_error
    ref = frames_of(frames, keep)
    if layout == "per_id":  # no BusChannel: bus "1"
        ref.channels = ("1",)
    ours, rep = read_frames(path)
    assert_same_frames(ours, ref)
    assert ours.absolute and rep.start_time_ns == int(ref.timestamp[0])
    # the writer sets BRS on every FD frame, ESI on none
    np.testing.assert_array_equal(ours.is_brs, ref.is_fd if layout != "per_id" else False)
    assert not ours.is_esi.any()
    # chunks of any size: the same frames (several groups merged block by block)
    parts = list(iter_frames(path, chunk_frames=333))
    assert max(len(p) for p in parts) == 333
    assert_same_frames(FrameTable.concat(parts), ref)


def test_per_bus_layout_agrees_with_python_can(tmp_path: Path) -> None:
    """CANedge-style groups (one per bus, no IDE): python-can's reader reads them too; ids,
    payloads, buses and times agree (its extended flag defaults to True without IDE)."""
    frames = random_frames(2000, seed=5, remote=False, error=False)
    path = write_bus_mf4(tmp_path / "edge.mf4", frames, "per_bus")
    ours, _ = read_frames(path)
    theirs = list(can.LogReader(str(path)))
    assert len(theirs) == len(ours)
    np.testing.assert_allclose(ours.timestamp / 1e9, [m.timestamp for m in theirs], rtol=0,
                               atol=1e-6)
    np.testing.assert_array_equal(ours.arbitration_id, [m.arbitration_id for m in theirs])
    np.testing.assert_array_equal(ours.is_fd, [m.is_fd for m in theirs])
    for k, m in enumerate(theirs):
        assert ours.data[k, :ours.dlc[k]].tobytes() == bytes(m.data), k
        assert ours.channels[ours.channel[k]] == str(m.channel)


@pytest.mark.parametrize("layout", ["full", "per_bus"])
def test_signals_equal_asammdf_extract_bus_logging(tmp_path: Path, layout: str) -> None:
    """The synthetic BLF's frames as MF4: ptoid's decode of ptoid's read equals asammdf's
    ``extract_bus_logging`` (its own reader and decoder) sample by sample."""
    from asammdf import MDF

    blf, _ = read_frames(BLF)
    frames = blf.select(np.ones(len(blf), bool))
    path = write_bus_mf4(tmp_path / "bl.mf4", frames, layout)
    ours, _ = read_frames(path)
    assert_same_frames(ours, frames_of(blf))
    names = ["PtoTorque.ShaftTorque", "PtoSpeed.SpeedIn", "PtoSpeed.SpeedOut"]
    series = CanDecoder([DBC]).decode(ours, names)
    with MDF(path) as mdf:
        ext = mdf.extract_bus_logging({"CAN": [(DBC, 0)]})
        start = int(mdf.header.abs_time)
        for name in names:
            sig = ext.get(name.split(".")[1])
            s = series[name]
            assert len(s) == len(sig) > 1000
            np.testing.assert_allclose(s.value, sig.samples, rtol=1e-12, atol=0)
            # asammdf's float seconds from the start: 1 µs
            np.testing.assert_allclose((s.time - start) / 1e9, sig.timestamps, rtol=0,
                                       atol=1e-6)
        ext.close()


def test_decoded_signal_file_is_no_bus_log(tmp_path: Path) -> None:
    from asammdf import MDF, Signal

    path = tmp_path / "daq.mf4"
    with MDF(version="4.10") as mdf:
        mdf.append([Signal(np.arange(10.0), np.arange(10) / 10, name="torque", unit="N·m")])
        mdf.save(path)
    with pytest.raises(RecordingError, match="no CAN bus logging"):
        read_frames(path)


def test_damaged_file_is_one_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.mf4"
    path.write_bytes(b"MDF     4.10    " + b"\x00" * 100)
    with pytest.raises(RecordingError, match=r"bad\.mf4: not a readable MF4 file"):
        read_frames(path)


def test_variable_length_payloads() -> None:
    """``DataBytes`` as one bytes object per record (a VLSD channel, as some loggers write
    it): the same matrix as a plain per-record copy, zero-padded, cut at 64 bytes."""
    from pipelines.recordings.io.can.mf4 import _payload

    rng = np.random.default_rng(4)
    items = [bytes(rng.integers(0, 256, int(k), np.uint8)) for k in
             rng.choice([0, 1, 8, 12, 64, 70], 200)]
    got = _payload(np.array(items, dtype=object), len(items))
    ref = np.zeros((len(items), 64), np.uint8)
    for k, b in enumerate(items):
        ref[k, :min(len(b), 64)] = list(b[:64])
    np.testing.assert_array_equal(got, ref)


def test_file_cut_short_is_one_line(tmp_path: Path) -> None:
    frames = random_frames(3000, seed=9, remote=False, error=False)
    path = write_bus_mf4(tmp_path / "cut.mf4", frames, "full")
    data = path.read_bytes()
    path.write_bytes(data[:len(data) // 2])
    with pytest.raises(RecordingError, match=r"cut\.mf4: not a readable MF4 file \("):
        read_frames(path)
