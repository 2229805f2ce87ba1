"""Sessions of split files: three BLF files cut from one recording give the joined file's
signal table and rainflow counts; gaps are reported and counted across; overlaps refused."""

from __future__ import annotations

import json
from pathlib import Path

import can
import numpy as np
import pytest

from ident import fatigue as F
from pipelines.analyse import fatigue_summary, read
from pipelines.cli.main import main
from pipelines.recordings.ingest import ingest
from pipelines.recordings.io.frames import RecordingError
from pipelines.recordings.session import Session, count_mask, expand

REPO = Path(__file__).resolve().parents[2]
BLF = REPO / "data" / "synthetic" / "backlash.blf"
DBC = REPO / "data" / "dbc" / "ptoid_synthetic.dbc"


@pytest.fixture(scope="module")
def messages() -> list[can.Message]:
    return list(can.LogReader(str(BLF)))


@pytest.fixture()
def smap(tmp_path: Path) -> Path:
    side = Path(str(BLF) + ".signals.toml").read_text()
    m = tmp_path / "map.toml"
    m.write_text(side.replace('dbc = ["../dbc/ptoid_synthetic.dbc"]', f'dbc = ["{DBC}"]'))
    return m


def _write(path: Path, msgs: list[can.Message], start: float | None) -> Path:
    w = can.BLFWriter(str(path), channel=1)
    if start is not None:
        w.start_timestamp = start  # the header's start (s, whole ms)
    for m in msgs:
        w.on_message_received(m)
    w.stop()
    return path


def _split(tmp_path: Path, msgs: list[can.Message], *, own_start: bool,
           drop: slice | None = None) -> tuple[Path, list[Path]]:
    """The joined file and three pieces (cut at thirds; ``drop``: frames left out of the
    pieces, a gap)."""
    start = int(msgs[0].timestamp * 1000) / 1000
    joined = _write(tmp_path / "joined.blf", msgs, start)
    n = len(msgs)
    cuts = [0, n // 3, 2 * n // 3, n]
    keep = np.ones(n, bool)
    if drop is not None:
        keep[drop] = False
    pieces = []
    for k in range(3):
        part = [m for i, m in enumerate(msgs[cuts[k]:cuts[k + 1]], cuts[k]) if keep[i]]
        own = int(part[0].timestamp * 1000) / 1000 if own_start else start
        pieces.append(_write(tmp_path / f"run_{k:03d}.blf", part, own))
    return joined, pieces


def test_three_split_blf_files_equal_the_joined_file(tmp_path: Path, messages: list,
                                                     smap: Path) -> None:
    """Shared header start: the frames' times are the same ns, so the table is the same
    bit for bit and the counts are the same cycles; the order given does not matter."""
    joined, pieces = _split(tmp_path, messages, own_start=False)
    ref = ingest(joined, smap)
    ses = ingest(Session([pieces[2], pieces[0], pieces[1]]), smap)
    a, b = ref.table, ses.table
    assert list(a.columns) == list(b.columns) and len(a) == len(b) == 3000
    for c in a.columns:
        np.testing.assert_array_equal(a[c].to_numpy(), b[c].to_numpy(), err_msg=c)
    assert b.attrs["start_time_utc"] == a.attrs["start_time_utc"]
    prov = b.attrs["session"]
    assert [Path(r["file"]).name for r in prov] == ["run_000.blf", "run_001.blf", "run_002.blf"]
    assert prov[0]["first_row"] == 0 and prov[-1]["last_row"] == len(b) - 1
    assert all(r["gap_before_s"] < 2e-3 for r in prov[1:])  # one frame interval
    assert ses.report.reader.frames == ref.report.reader.frames == len(messages)
    fa, fb = fatigue_summary(a), fatigue_summary(b)
    assert fa.summary["total_count"] == fb.summary["total_count"] > 3
    np.testing.assert_array_equal(fa.cycles.range, fb.cycles.range)
    np.testing.assert_array_equal(fa.cycles.count, fb.cycles.count)
    np.testing.assert_array_equal(fa.cycles.mean, fb.cycles.mean)


def test_own_header_starts_agree_to_the_clock_resolution(tmp_path: Path, messages: list,
                                                        smap: Path) -> None:
    """Each piece with its own header start (the first frame, to the ms, as python-can's
    writer does): python-can's float offsets put a frame within 1 µs of the joined file's,
    so the table agrees to that (a 3 Hz, 1 kN·m torque moves < 0.02 N·m in 1 µs), and the
    count finds the same cycles."""
    joined, pieces = _split(tmp_path, messages, own_start=True)
    a = ingest(joined, smap).table
    b = ingest(Session(pieces), smap).table
    assert len(a) == len(b)
    np.testing.assert_allclose(b["torque"], a["torque"], rtol=0, atol=0.05)
    fa, fb = fatigue_summary(a), fatigue_summary(b)
    assert fa.summary["total_count"] == fb.summary["total_count"]
    np.testing.assert_allclose(fb.cycles.range, fa.cycles.range, rtol=0, atol=0.1)


def test_gap_reported_and_counted_across(tmp_path: Path, messages: list, smap: Path) -> None:
    """A 0.3 s hole between the second and third file: reported, NaN on the grid, and the
    count continues across it (= the count of the torque with the hole's rows left out),
    where the joined table's own NaN split would count two separate histories."""
    n = len(messages)
    t = np.array([m.timestamp for m in messages])
    cut = 2 * n // 3
    drop = np.flatnonzero((t >= t[cut] - 0.3) & (t < t[cut]))
    _joined, pieces = _split(tmp_path, messages, own_start=False,
                             drop=slice(int(drop[0]), int(drop[-1]) + 1))
    res = ingest(Session(pieces), smap)
    tab = res.table
    assert any("gap of 0.3" in w and "run_001.blf and run_002.blf" in w
               for w in res.report.warnings)
    gap = tab.attrs["session"][2]["gap_before_s"]
    assert 0.299 < gap < 0.302
    # the ingest report (its JSON, the HTML report's Ingest section) lists the files
    assert res.report.session == tab.attrs["session"]
    assert [Path(x["file"]).name for x in res.report.to_dict()["session"]] == [
        "run_000.blf", "run_001.blf", "run_002.blf"]
    torque = tab["torque"].to_numpy()
    assert np.isnan(torque).sum() > 250
    keep = count_mask(tab)
    assert keep is not None and (~keep).sum() == np.isnan(torque).sum()
    fs = fatigue_summary(tab)
    h = fs.summary["hysteresis_Nm"]
    across = F.rainflow(torque[keep], tab["time"].to_numpy()[keep], hysteresis=h)
    split = F.rainflow(torque, tab["time"].to_numpy(), hysteresis=h, nan_policy="split")
    assert fs.summary["total_count"] == across.total_count
    np.testing.assert_array_equal(fs.cycles.range, across.range)
    assert split.total_count != across.total_count or not np.array_equal(
        np.sort(split.range), np.sort(across.range))


def test_overlap_is_an_error_or_trimmed(tmp_path: Path, messages: list, smap: Path) -> None:
    n = len(messages)
    a = _write(tmp_path / "a.blf", messages[:n // 2 + 100], None)
    b = _write(tmp_path / "b.blf", messages[n // 2:], None)
    with pytest.raises(RecordingError, match=r"b\.blf starts 0\.0\d+ s before a\.blf ends.*"
                       "--salvage"):
        ingest(Session([a, b]), smap)
    res = ingest(Session([a, b]), smap, salvage=True)
    assert any("dropped (--salvage)" in w for w in res.report.warnings)
    assert res.table.attrs["session"][1]["gap_before_s"] < 0


def test_expand_and_errors(tmp_path: Path, messages: list) -> None:
    for k in range(3):
        _write(tmp_path / f"r{k}.blf", messages[k * 100:(k + 1) * 100], None)
    (tmp_path / "r0.blf.signals.toml").write_text("")
    assert [p.name for p in expand([], str(tmp_path))] == ["r0.blf", "r1.blf", "r2.blf"]
    assert [p.name for p in expand([], str(tmp_path / "r[12].blf"))] == ["r1.blf", "r2.blf"]
    from sim.errors import ConfigError

    with pytest.raises(ConfigError, match="not both"):
        expand(["x.blf"], str(tmp_path))
    with pytest.raises(ConfigError, match="no recording"):
        expand([], str(tmp_path / "*.mcap"))
    with pytest.raises(ConfigError, match="given twice"):
        expand([str(tmp_path / "r0.blf"), str(tmp_path / "r0.blf")])


def test_cli_ingest_and_fatigue_of_a_session(tmp_path: Path, messages: list, smap: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    joined, pieces = _split(tmp_path, messages, own_start=False)
    folder = tmp_path / "session"
    folder.mkdir()
    for p in pieces:
        p.rename(folder / p.name)
    out = tmp_path / "s.parquet"
    assert main(["ingest", "--session", str(folder), "--signals", str(smap), "--out",
                 str(out)]) == 0
    ref, _ = read(joined, smap)
    back, _ = read(out)
    for c in ref.columns:
        np.testing.assert_array_equal(back[c].to_numpy(), ref[c].to_numpy(), err_msg=c)
    assert len(back.attrs["session"]) == 3
    doc = json.loads((tmp_path / "s.report.json").read_text())
    assert [Path(r["file"]).name for r in doc["session"]] == [p.name for p in pieces]
    assert "session file run_002.blf" in capsys.readouterr().out
    j1, j2 = tmp_path / "f1.json", tmp_path / "f2.json"
    files = sorted(str(p) for p in folder.iterdir())
    assert main(["fatigue", *files, "--signals", str(smap), "--json", str(j1)]) == 0
    assert main(["fatigue", str(joined), "--signals", str(smap), "--json", str(j2)]) == 0
    r1, r2 = json.loads(j1.read_text()), json.loads(j2.read_text())
    assert r1["total_count"] == r2["total_count"] and r1["del"] == r2["del"]
    assert main(["fatigue", "--session", str(folder)]) == 2  # no map: one line
    assert "no channel map" in capsys.readouterr().err


def test_session_of_decoded_signal_mf4_files(tmp_path: Path) -> None:
    """Two DAQ MF4 files (absolute header starts, units from the files) given in reverse
    order: the table of one file holding both halves."""
    import datetime as dt

    from asammdf import MDF, Signal

    t = np.arange(4000) / 1000.0
    tq = 0.5 + 0.2 * np.sin(2 * np.pi * 2.0 * t)
    start = dt.datetime(2024, 5, 6, 7, 8, 9, tzinfo=dt.UTC)

    def daq(path: Path, sl: slice) -> Path:
        with MDF(version="4.10") as mdf:
            mdf.header.start_time = start + dt.timedelta(seconds=float(t[sl][0]))
            mdf.append([Signal(tq[sl], t[sl] - t[sl][0], name="T", unit="kN·m")])
            mdf.save(path, overwrite=True)
        return path

    whole = daq(tmp_path / "whole.mf4", slice(0, 4000))
    a, b = daq(tmp_path / "a.mf4", slice(0, 2500)), daq(tmp_path / "b.mf4", slice(2500, 4000))
    m = tmp_path / "m.toml"
    m.write_text('[resample]\nrate_hz = 1000.0\n[channels.torque]\nsource = "T"\n')
    ref = ingest(whole, m).table
    ses = ingest(Session([b, a]), m).table
    np.testing.assert_allclose(ses["torque"], ref["torque"], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(ses["torque"].to_numpy()[:10], tq[:10] * 1000.0, rtol=1e-12)
    assert ses.attrs["start_time_utc"] == ref.attrs["start_time_utc"] == start.isoformat()
    assert [Path(r["file"]).name for r in ses.attrs["session"]] == ["a.mf4", "b.mf4"]


def test_report_lists_the_session_files(tmp_path: Path, messages: list, smap: Path) -> None:
    from pipelines.products.report.core import make_report

    _joined, pieces = _split(tmp_path, messages, own_start=True)
    make_report(Session(pieces[::-1]), smap, tmp_path / "rep", operating_point=False)
    page = (tmp_path / "rep" / "report.html").read_text(encoding="utf-8")
    assert "Files of the session" in page
    at = [page.index(f"<td>run_{k:03d}.blf</td>") for k in range(3)]
    assert at == sorted(at)  # in time order, whatever order they were given in
