"""``candump -L`` logs as can-utils writes them (:mod:`.candump_spec`), read by ptoid's
candump reader, checked against the specification and python-can's CanutilsLogReader.

python-can's deviations, asserted as such: an error frame comes back without its channel,
error class and data (ours keep them); a classic frame with can-utils' raw DLC suffix
(``..._C``, candump ``-8``) makes it raise ``ValueError`` for the whole file.
"""

from __future__ import annotations

from pathlib import Path

import can
import pytest

from pipelines.recordings.io.can import read_frames

from . import candump_spec
from .frames import assert_python_can, assert_spec, corpus

START_NS = 1_784_032_205_250_000_000  # 2026-07-14 12:30:05.25 UTC


def _pycan(path: Path) -> list[can.Message]:
    with can.CanutilsLogReader(str(path)) as r:
        return list(r)


def _check_names(table, frames) -> None:  # type: ignore[no-untyped-def]
    for k, f in enumerate(frames):
        assert table.channels[table.channel[k]] == f"can{f.bus - 1}"


@pytest.mark.parametrize("fdf", [True, False])
def test_fd_and_classic_lines(tmp_path: Path, fdf: bool) -> None:
    """Classic, remote, bus-error and FD lines (flags with and without FDF): the spec, and
    python-can frame by frame (without the raw DLC suffix, which it cannot read)."""
    frames = candump_spec.bus_errors(corpus(21, 300, big_dlc=False, buses=3))
    path = candump_spec.write_candump(tmp_path / "fd.log", frames, START_NS, fdf=fdf)
    table, report = read_frames(path)
    assert report.start_time_ns == START_NS + frames[0].t_ns and table.absolute
    assert_spec(table, frames, start_ns=START_NS, bus_names=False)
    _check_names(table, frames)
    assert table.is_brs.any() and table.is_esi.any() and (table.dlc == 64).any()
    assert_python_can(table, _pycan(path), channel=str, error_ids=False)
    assert "##5" in path.read_text() if fdf else "##5" not in path.read_text()


def test_classic_only_log(tmp_path: Path) -> None:
    frames = candump_spec.bus_errors(corpus(22, 300, fd=False, big_dlc=False))
    path = candump_spec.write_candump(tmp_path / "c.log", frames, START_NS)
    table, _ = read_frames(path)
    assert_spec(table, frames, start_ns=START_NS, bus_names=False)
    assert table.data.shape[1] == 8
    assert_python_can(table, _pycan(path), channel=str, error_ids=False)


def test_raw_dlc_suffix(tmp_path: Path) -> None:
    """``123#0011223344556677_C`` and ``123#R8_C``: DLC code 12, 8 bytes."""
    frames = candump_spec.bus_errors(corpus(23, 100, fd=False))
    path = candump_spec.write_candump(tmp_path / "raw.log", frames, START_NS)
    text = path.read_text()
    assert "_C" in text or "_9" in text
    table, _ = read_frames(path)
    assert_spec(table, frames, start_ns=START_NS, bus_names=False)
    with pytest.raises(ValueError):
        _pycan(path)
    plain = candump_spec.write_candump(tmp_path / "plain.log", frames, START_NS,
                                       raw_dlc=False)
    assert_python_can(table, _pycan(plain), channel=str, error_ids=False)


@pytest.mark.parametrize("bad", ["123#0011223344556677_3", "123##1001122_C", "123#0011_C"])
def test_bad_raw_dlc_is_named(tmp_path: Path, bad: str) -> None:
    path = tmp_path / "bad.log"
    path.write_text(f"(1784032205.250000) can0 123#00\n(1784032205.250100) can0 {bad}\n")
    with pytest.raises(Exception, match=r"bad\.log, line 2: cannot read this line"):
        read_frames(path)
