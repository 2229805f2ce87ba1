"""Every reader against python-can's reader on files written by python-can's writers."""

from __future__ import annotations

import builtins
from pathlib import Path

import can
import numpy as np
import pytest
from conftest import T0, assert_matches_python_can, random_messages, write_log

from pipelines.recordings.io.can import SUPPORTED_SUFFIXES, read_frames
from pipelines.recordings.io.frames import RecordingError

# Tolerances: the files store µs (ASC, candump, TRC at 3 decimals of ms) or ns (BLF); python-can
# returns float64 seconds since 1970, whose resolution there is 0.24 µs. 1 µs (2 µs for TRC,
# whose start time is a float number of days) is the file's resolution plus that rounding.
CASES: dict[str, tuple[dict[str, object], dict[str, object], object, float]] = {
    # suffix: (writer kwargs, message options, our channel name from python-can's, tol)
    ".blf": ({}, {}, str, 1e-6),
    ".asc": ({}, {}, str, 1e-6),
    ".log": ({}, {"names": ("can0", "can1", "vcan2")}, str, 1e-6),
    ".trc": ({}, {"fd": False, "remote": False, "error": False}, lambda c: str(c - 1), 2e-6),
    ".csv": ({}, {"fd": False}, None, 1e-6),
    ".mf4": ({}, {}, str, 1e-6),
}


def _roundtrip(tmp_path: Path, suffix: str, gz: bool = False, n: int = 3000) -> None:
    kwargs, opts, chan, tol = CASES[suffix]
    msgs = random_messages(n, seed=len(suffix) * 11 + gz, **opts)  # type: ignore[arg-type]
    path = write_log(tmp_path / f"rec{suffix}{'.gz' if gz else ''}", msgs, **kwargs)
    table, report = read_frames(path)
    theirs = list(can.LogReader(str(path)))
    start = 0
    if suffix == ".asc":  # python-can's ASC times are relative to the trigger block
        assert table.absolute and report.start_time_ns is not None
        start = report.start_time_ns  # the trigger block's date: the first frame, to the ms
        assert abs(start / 1e9 - msgs[0].timestamp) < 1e-3
        # python-can reads a CANFD line of data length 0 as a remote frame; its writer's
        # flags column says a data frame (EDL set, no RTR), as the messages written were
        for m, w in zip(theirs, msgs, strict=True):
            if m.is_fd and m.is_remote_frame:
                assert not w.is_remote_frame and not w.data
                m.is_remote_frame = False
    assert_matches_python_can(table, theirs, tol_s=tol, start_ns=start, channel=chan)
    assert report.frames == len(table) and not report.garbled and report.damage == ""
    assert report.truncated_at is None
    if suffix in (".blf", ".log", ".csv", ".trc", ".mf4"):
        assert table.absolute
        assert abs(report.start_time_ns / 1e9 - T0) < 0.01  # type: ignore[operator]
    if suffix in (".blf", ".asc", ".log", ".mf4"):
        assert table.is_fd.any() and table.data.shape[1] == 64
    assert len(table.channels) == len(set(table.channel.tolist()))


@pytest.mark.parametrize("suffix", [".blf", ".asc", ".log", ".trc", ".csv", ".mf4"])
def test_same_frames_as_python_can(tmp_path: Path, suffix: str) -> None:
    _roundtrip(tmp_path, suffix)


@pytest.mark.parametrize("suffix", [".blf", ".asc", ".log", ".trc", ".csv"])
def test_gzip(tmp_path: Path, suffix: str) -> None:
    _roundtrip(tmp_path, suffix, gz=True, n=800)


def test_blf_uncompressed_and_small_containers(tmp_path: Path) -> None:
    """Objects straddle containers (python-can cuts them at a fixed size); method 0 too."""
    msgs = random_messages(2000, seed=3)
    for level, size in ((0, 4096), (6, 1000)):
        path = tmp_path / f"c{level}.blf"
        w = can.BLFWriter(str(path), compression_level=level, max_container_size=size)
        for m in msgs:
            w.on_message_received(m)
        w.stop()
        table, _ = read_frames(path)
        assert_matches_python_can(table, list(can.LogReader(str(path))), tol_s=1e-6)


def test_asc_relative_timestamps_dec_base_and_events(tmp_path: Path) -> None:
    """``timestamps relative`` is summed (python-can ignores it); dec base; events skipped."""
    path = tmp_path / "rel.asc"
    path.write_text(
        "date Tue Nov 14 22:13:20.500 2023\n"
        "base dec  timestamps relative\n"
        "no internal events logged\n"
        "// version 13.0.0\n"
        "Begin Triggerblock Tue Nov 14 22:13:20.500 2023\n"
        "   0.000000 Start of measurement\n"
        "   0.001000 1  256             Rx   d 2 1 255\n"
        "   0.002000 2  1000x           Tx   d 1 16\n"
        "   0.000500 CAN 1 Status:chip status error active\n"
        "   0.000500 1  Statistic: D 0 R 0 XD 0 XR 0 E 0 O 0 B 0.00%\n"
        "  -0.000100 1  ErrorFrame\n"
        "End TriggerBlock\n")
    table, report = read_frames(path)
    start = report.start_time_ns
    assert start is not None and table.absolute
    np.testing.assert_array_equal(table.timestamp - start, [1_000_000, 3_000_000, 3_900_000])
    np.testing.assert_array_equal(table.arbitration_id, [256, 1000, 0])
    np.testing.assert_array_equal(table.is_extended, [False, True, False])
    np.testing.assert_array_equal(table.is_error, [False, False, True])
    assert table.data[0, :2].tolist() == [1, 255] and table.data[1, 0] == 16
    assert table.channels == ("0", "1") and table.channel.tolist() == [0, 1, 0]
    assert report.skipped_lines == 9 and not report.garbled


def test_asc_negative_timestamp_kept(tmp_path: Path) -> None:
    """python-can drops lines with negative times (pre-trigger); they are frames."""
    path = tmp_path / "neg.asc"
    path.write_text("base hex  timestamps absolute\n"
                    "  -0.250000 1  123  Rx   d 1 AA\n"
                    "   0.250000 1  124  Rx   d 1 BB\n")
    table, report = read_frames(path)
    assert not table.absolute and report.start_time_ns is None
    assert table.timestamp.tolist() == [-250_000_000, 250_000_000]


def test_candump_variants(tmp_path: Path) -> None:
    path = tmp_path / "v.log"
    path.write_text("(1700000000.000001) can0 123#DEADBEEF\n"
                    "(1700000000.000002) can1 1ABCDEF0#01 T\n"
                    "(1700000000.000003) can0 123#R\n"
                    "(1700000000.000004) can0 123#R3 R\n"
                    "(1700000000.000005) can1 7FF##3" + "11" * 12 + "\n"
                    "\n"
                    "(1700000000.000006) vcan0 20000004#0004000000000000")
    table, report = read_frames(path)
    assert table.channels == ("can0", "can1", "vcan0")
    assert table.arbitration_id.tolist() == [0x123, 0x1ABCDEF0, 0x123, 0x123, 0x7FF, 4]
    assert table.is_extended.tolist() == [False, True, False, False, False, True]
    assert table.is_remote.tolist() == [False, False, True, True, False, False]
    assert table.is_fd.tolist() == [False, False, False, False, True, False]
    assert table.is_error.tolist() == [False] * 5 + [True]
    assert table.dlc.tolist() == [4, 1, 0, 3, 12, 8]
    assert table.data[4, :12].tolist() == [0x11] * 12
    assert report.skipped_lines == 1 and table.timestamp[-1] == 1_700_000_000_000_006_000


def test_unknown_suffix() -> None:
    with pytest.raises(RecordingError, match=r'No read support for unknown log format ".xyz" '
                                             r"\(file run.xyz\); supported: .asc, .blf"):
        read_frames("run.xyz")
    with pytest.raises(RecordingError, match=r'unknown log format ".mf4.gz"'):
        read_frames("run.mf4.gz")
    assert ".log.gz" in SUPPORTED_SUFFIXES and ".BLF" not in SUPPORTED_SUFFIXES


def test_suffix_case_insensitive(tmp_path: Path) -> None:
    path = write_log(tmp_path / "a.blf", random_messages(10, seed=1))
    upper = path.rename(tmp_path / "A.BLF")
    assert len(read_frames(upper)[0]) == 10


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="no such file"):
        read_frames(tmp_path / "none.blf")


def test_mf4_without_extra(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "x.mf4"
    path.write_bytes(b"MDF     4.10    ")
    real_import = builtins.__import__

    def no_asammdf(name: str, *args: object, **kwargs: object) -> object:
        if name == "asammdf":
            raise ImportError("no asammdf")
        return real_import(name, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(builtins, "__import__", no_asammdf)
    with pytest.raises(RecordingError, match=r"pip install 'ptoid\[mf4\]'"):
        read_frames(path)
