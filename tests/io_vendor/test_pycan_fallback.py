"""Unknown suffixes fall back to python-can's ``LogReader`` (issue 12 item 8): its own
``.db`` reader and the reader plugins of installed packages (entry-point group
``can.io.message_reader``), with the report naming the reader; an unreadable file and an
unknown suffix are one-line messages."""

from __future__ import annotations

import json
import sqlite3
import zlib
from collections.abc import Iterator
from pathlib import Path

import can
import numpy as np
import pandas as pd
import pytest
from can.io.player import MESSAGE_READERS

from pipelines.cli.main import main
from pipelines.recordings.io.can import read_frames
from pipelines.recordings.io.frames import RecordingError

from .frames import assert_python_can

ROOT = Path(__file__).resolve().parents[2]
SYN = ROOT / "data" / "synthetic"

PLUGIN = '''
"""A logger vendor's format: candump -L text, zlib-compressed (a test plugin)."""
import io
import zlib

from can.io.canutils import CanutilsLogReader
from can.io.generic import MessageReader


class ZcanReader(MessageReader):
    def __init__(self, file, **kwargs):
        with open(file, "rb") as fh:
            self._text = zlib.decompress(fh.read()).decode("ascii")
        self.file = None

    def __iter__(self):
        yield from CanutilsLogReader(io.StringIO(self._text))

    def stop(self):
        pass
'''


@pytest.fixture
def zcan_plugin(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """An installed package registering a python-can reader for ``.zcan``."""
    site = tmp_path / "site"
    site.mkdir()
    (site / "zcan_plugin.py").write_text(PLUGIN)
    info = site / "zcan_plugin-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: zcan-plugin\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text("[can.io.message_reader]\n.zcan = zcan_plugin:"
                                           "ZcanReader\n")
    monkeypatch.syspath_prepend(str(site))
    yield
    MESSAGE_READERS.pop(".zcan", None)


def _map(tmp_path: Path) -> Path:
    m = tmp_path / "map.toml"
    text = (SYN / "linear.blf.signals.toml").read_text()
    m.write_text(text.replace('"../dbc/', f'"{(ROOT / "data" / "dbc").as_posix()}/'))
    return m


def test_sqlite_db_through_python_can(tmp_path: Path) -> None:
    """python-can's own ``.db`` (SQLite) format: the frames of linear.blf, as python-can
    reads them back, and the reader named."""
    msgs = list(can.LogReader(str(SYN / "linear.blf")))[:2000]
    db = tmp_path / "run.db"
    # python-can's table layout (its SqliteWriter's thread may drop the last buffer on stop)
    with sqlite3.connect(db) as conn:
        conn.execute("CREATE TABLE messages (ts REAL, arbitration_id INTEGER, extended "
                     "INTEGER, remote INTEGER, error INTEGER, dlc INTEGER, data BLOB)")
        conn.executemany("INSERT INTO messages VALUES (?, ?, ?, ?, ?, ?, ?)",
                         [(m.timestamp, m.arbitration_id, m.is_extended_id,
                           m.is_remote_frame, m.is_error_frame, m.dlc, bytes(m.data))
                          for m in msgs])
    table, report = read_frames(db)
    assert report.reader == "python-can SqliteReader (can.io.sqlite)"
    theirs = list(can.LogReader(str(db)))
    assert len(theirs) == len(msgs) == report.frames
    assert_python_can(table, theirs, channel=None)  # SQLite stores no channel
    assert table.absolute and report.start_time_ns == round(msgs[0].timestamp * 1e9)


def test_a_reader_plugin_is_used_and_named(zcan_plugin: None, tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "run.log"
    with can.Logger(str(log)) as w:
        for m in can.LogReader(str(SYN / "linear.blf")):
            w.on_message_received(m)
    rec = tmp_path / "run.zcan"
    rec.write_bytes(zlib.compress(log.read_bytes()))
    table, report = read_frames(rec)
    assert report.reader == "python-can ZcanReader (zcan_plugin)"
    native, _ = read_frames(log)  # the same frames through ptoid's candump reader
    # python-can's times are float seconds: 0.24 µs resolution at today's epoch
    np.testing.assert_allclose(table.timestamp - native.timestamp, 0, atol=500)
    np.testing.assert_array_equal(table.arbitration_id, native.arbitration_id)
    np.testing.assert_array_equal(table.data, native.data)
    smap = _map(tmp_path)
    out = tmp_path / "z.parquet"
    assert main(["ingest", str(rec), "--signals", str(smap), "--out", str(out)]) == 0
    said = capsys.readouterr().out
    assert "read with python-can ZcanReader (zcan_plugin) through can.LogReader" in said
    rep = json.loads(out.with_name("z.report.json").read_text())
    assert rep["reader"]["reader"] == "python-can ZcanReader (zcan_plugin)"
    ref = tmp_path / "ref.parquet"
    assert main(["ingest", str(log), "--signals", str(smap), "--out", str(ref)]) == 0
    a, b = pd.read_parquet(out), pd.read_parquet(ref)
    # the same signals; python-can's float times (0.24 µs steps) move the grid by ns: 10 ppm
    pd.testing.assert_frame_equal(a, b, check_exact=False, rtol=1e-5, atol=1e-6)
    assert (a.columns == b.columns).all() and len(a) == len(b) > 0
    assert json.loads(ref.with_name("ref.report.json").read_text())["reader"]["reader"] == \
        "ptoid candump -L"


def test_unreadable_plugin_file_and_unknown_suffix_are_one_line(
        zcan_plugin: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.zcan"
    bad.write_bytes(b"not zlib at all")
    with pytest.raises(RecordingError, match=r"bad\.zcan: python-can's reader for this file "
                                             r"could not open it: error: "):
        read_frames(bad)
    smap = _map(tmp_path)
    out = tmp_path / "x.parquet"
    capsys.readouterr()
    assert main(["ingest", str(bad), "--signals", str(smap), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "bad.zcan" in err and "could not open it" in err and len(err.splitlines()) == 1
    other = tmp_path / "run.qqq"
    other.write_bytes(b"\0" * 10)
    assert main(["ingest", str(other), "--signals", str(smap), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "No read support for unknown log format '.qqq'" in err
    assert ".zcan" in err and ".db" in err and len(err.splitlines()) == 1
