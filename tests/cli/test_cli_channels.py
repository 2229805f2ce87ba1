"""``ptoid channels``: CAN ids in hex with the J1939 PGN and source address, times in seconds
from the recording's first frame and its absolute start in ISO 8601."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipelines.cli.channels import can_id_text, j1939_fields, pgn_text, start_text
from pipelines.cli.main import main
from pipelines.recordings.io.can.registry import read_frames

DATA = Path(__file__).resolve().parents[2] / "data" / "synthetic"
DBC = DATA.parent / "dbc" / "ptoid_synthetic.dbc"


def test_j1939_fields_pdu1_and_pdu2() -> None:
    # INGEST.md: EEC1 0x0CF004xx is PGN 61444 (0xF004); PDU1: PS is a destination address
    assert j1939_fields(0x0CF00400) == (61444, 0x00, None)
    assert j1939_fields(0x18FE4380) == (65091, 0x80, None)  # ISOBUS rear p.t.o.
    assert j1939_fields(0x18EC00F9) == (0xEC00, 0xF9, 0x00)  # TP.CM to address 0
    assert j1939_fields(0x1CEBFF00) == (0xEB00, 0x00, 0xFF)  # TP.DT broadcast
    assert j1939_fields(0x19FEF100) == (0x1FEF1, 0x00, None)  # DP = 1
    assert pgn_text(0x18EC00F9, True) == "60416 (0xEC00) to 0x00"
    assert pgn_text(0x100, False) == ""
    assert can_id_text(0x18FEF100, True) == "0x18FEF100"
    assert can_id_text(0x0CF00400, True) == "0x0CF00400"
    assert can_id_text(0x7F, False) == "0x07F"


def test_start_text() -> None:
    assert start_text(1_780_300_800_000_083_923) == (
        "recording start: 2026-06-01T08:00:00.000083Z (UTC); times in s from it")
    assert "not stated" in start_text(12_345)


def test_raw_listing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rec = DATA / "backlash.blf"
    csv = tmp_path / "ids.csv"
    assert main(["channels", str(rec), "--csv", str(csv)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "recording start: 2026-06-01T08:00:00.000000Z (UTC); times in s from it"
    row = next(x.split() for x in out if x.strip().startswith("0x18FEF100"))
    assert row[:5] == ["0x18FEF100", "65265", "(0xFEF1)", "0x00", "30"]
    assert not any("1780300800" in x for x in out)  # no raw nanoseconds
    frames, _ = read_frames(rec)
    df = pd.read_csv(csv, keep_default_na=False)
    assert int(df["count"].sum()) == len(frames)
    eec1 = df[df["id"] == "0x0CF00400"].iloc[0]
    sel = frames.arbitration_id == 0x0CF00400
    t0 = int(frames.timestamp.min())
    assert eec1["pgn"] == "61444 (0xF004)" and eec1["sa"] == "0x00"
    assert eec1["first_s"] == pytest.approx((frames.timestamp[sel].min() - t0) / 1e9, abs=1e-9)
    assert eec1["last_s"] == pytest.approx((frames.timestamp[sel].max() - t0) / 1e9, abs=1e-9)
    assert set(df[df["pgn"] == ""]["id"]) == {f"0x{i:03X}" for i in
                                              np.unique(frames.arbitration_id[
                                                  ~frames.is_extended])}


def test_dbc_listing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    csv = tmp_path / "signals.csv"
    assert main(["channels", str(DATA / "backlash.blf"), "--dbc", str(DBC),
                 "--csv", str(csv)]) == 0
    out = capsys.readouterr().out
    assert "EEC1.EngSpeed" in out and "0x0CF00400" in out and "61444 (0xF004)" in out
    assert "first_ns" not in out and "1780300800" not in out
    df = pd.read_csv(csv, keep_default_na=False).set_index("name")
    assert df.loc["PtoTorque.ShaftTorque", "id"] == "0x100"
    assert df.loc["PtoTorque.ShaftTorque", "pgn"] == ""
    assert df.loc["RearPTO.RearPTOSpeed", "pgn"] == "65091 (0xFE43)"
    assert 2.9 < df.loc["EEC1.EngSpeed", "last_s"] < 3.0
    assert "arbitration_id" not in df.columns
