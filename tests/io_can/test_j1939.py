"""J1939 / ISOBUS: PGN matching (PDU1/PDU2), source address kept, NA/error ranges → NaN + flag."""

from __future__ import annotations

from pathlib import Path

import can
import cantools
import numpy as np
import pytest
from cantools.database.can import Database
from hypothesis import given, settings
from hypothesis import strategies as st

from pipelines.recordings.io.can import j1939
from pipelines.recordings.io.can.dbc import CanDecoder
from pipelines.recordings.io.frames import FrameTable

DBC = Path(__file__).resolve().parents[2] / "data" / "dbc" / "ptoid_synthetic.dbc"


def table(rows: list[tuple[int, bytes]], extended: bool = True) -> FrameTable:
    n = len(rows)
    data = np.zeros((n, 8), np.uint8)
    for i, (_, d) in enumerate(rows):
        data[i, :len(d)] = np.frombuffer(d, np.uint8)
    return FrameTable(np.arange(n, dtype=np.int64) * 10_000_000, np.zeros(n, np.int16),
                      np.array([r[0] for r in rows], np.uint32), np.full(n, extended),
                      np.zeros(n, bool), np.zeros(n, bool), np.zeros(n, bool),
                      np.array([len(r[1]) for r in rows], np.uint8), data, ("can0",))


def j1939_id(pgn: int, sa: int, priority: int = 3, da: int = 0xFF) -> int:
    pf = (pgn >> 8) & 0xFF
    ps = pgn & 0xFF if pf >= 240 else da
    return (priority << 26) | ((pgn >> 16) & 0x3) << 24 | pf << 16 | ps << 8 | sa


def eec1(speed_raw: int, torque_raw: int = 125) -> bytes:
    return bytes([0xF0, 0x7D, torque_raw, *speed_raw.to_bytes(2, "little"), 0, 0xFF, 0xFF])


# --------------------------------------------------------------------------- identifiers


def test_pgn_of_known_ids() -> None:
    assert j1939.pgn_of_id(0x0CF00400) == 61444  # EEC1, PDU2
    assert j1939.pgn_of_id(0x0CFE4380) == 65091  # ISOBUS rear p.t.o.
    assert j1939.pgn_of_id(0x0CFE4480) == 65092
    assert j1939.pgn_of_id(0x18FEF000) == 65264  # PTO
    assert j1939.pgn_of_id(0x0C000003) == 0      # TSC1 to address 0x00 (PDU1)
    assert j1939.pgn_of_id(0x18EAFF80) == 59904  # request, PDU1 global
    assert j1939.pgn_of_id(0x18EA0080) == 59904  # same PGN to another destination
    assert j1939.pgn_of_id(0x19F00400) == 0x1F004  # data page 1
    assert j1939.source_address_of_id(0x0CFE4380) == 0x80


@settings(max_examples=300, deadline=None)
@given(st.lists(st.integers(0, 2**29 - 1), min_size=1, max_size=50))
def test_vectorised_pgns_equal_scalar(ids: list[int]) -> None:
    arr = np.array(ids, np.uint32)
    assert j1939.pgns(arr).tolist() == [j1939.pgn_of_id(i) for i in ids]
    assert j1939.source_addresses(arr).tolist() == [i & 0xFF for i in ids]
    for i in ids[:5]:
        mask, value = j1939.pgn_match_mask(j1939.pgn_of_id(i))
        assert ((arr & mask) == value).tolist() == [j1939.pgn_of_id(k) == j1939.pgn_of_id(i)
                                                    for k in ids]


def test_shipped_dbc_marks_j1939() -> None:
    db = cantools.database.load_file(DBC)
    assert isinstance(db, Database)
    protocols = {m.name: m.protocol for m in db.messages}
    assert protocols == {"EEC1": "j1939", "PTO": "j1939", "RearPTO": "j1939",
                         "FrontPTO": "j1939", "PtoTorque": None, "PtoSpeed": None,
                         "RigStatus": None}
    assert db.get_message_by_name("EEC1").signals[3].spn == 190


# --------------------------------------------------------------------------- matching


def test_matched_by_pgn_whatever_the_source_address_and_priority() -> None:
    rows = [(j1939_id(61444, sa, prio), eec1(8 * (1000 + k)))
            for k, (sa, prio) in enumerate([(0x00, 3), (0x01, 3), (0x3D, 6), (0xFE, 7)])]
    rows.append((j1939_id(65091, 0x26), bytes([0x40, 0x43, 0, 0, 0x40, 0xFF, 0xFF, 0xFF])))
    out = CanDecoder(DBC).decode(table(rows))
    s = out["EEC1.EngSpeed"]
    assert s.value.tolist() == [1000.0, 1001.0, 1002.0, 1003.0]
    assert s.source_address is not None and s.source_address.dtype == np.uint8
    assert s.source_address.tolist() == [0x00, 0x01, 0x3D, 0xFE]
    assert out["RearPTO.RearPTOSpeed"].value.tolist() == [2152.0]
    assert out["RearPTO.RearPTOSpeed"].source_address.tolist() == [0x26]  # type: ignore[union-attr]
    assert out["RearPTO.RearPTOEngagement"].value.tolist() == [1.0]


def test_standard_frames_never_match_j1939() -> None:
    out = CanDecoder(DBC).decode(table([(0x0CF00400 & 0x7FF, eec1(8000))], extended=False))
    assert len(out["EEC1.EngSpeed"]) == 0


PDU1_DBC = """VERSION ""
NS_ :
BS_:
BU_: N
BO_ 2348875774 TSC1: 8 N
 SG_ OverrideCtrlMode : 0|2@1+ (1,0) [0|3] "" N
 SG_ ReqSpeed : 8|16@1+ (0.125,0) [0|8031.875] "rpm" N
 SG_ ReqTorque : 24|8@1+ (1,-125) [-125|125] "%" N
BO_ 2365473790 EEC1SA_FE: 8 N
 SG_ Speed : 24|16@1+ (0.125,0) [0|8031.875] "rpm" N
BO_ 2364539905 EEC1_A: 8 N
 SG_ SpeedA : 24|16@1+ (0.125,0) [0|8031.875] "rpm" N
BO_ 2364539906 EEC1_B: 8 N
 SG_ SpeedB : 24|16@1+ (0.125,0) [0|8031.875] "rpm" N
BO_ 2364539912 NotJ1939: 8 N
 SG_ Raw : 24|16@1+ (1,0) [0|0] "" N
BA_DEF_ BO_ "VFrameFormat" ENUM "StandardCAN","ExtendedCAN","reserved","J1939PG";
BA_DEF_DEF_ "VFrameFormat" "J1939PG";
BA_ "VFrameFormat" BO_ 2364539912 1;
"""


@pytest.fixture
def pdu1_dbc(tmp_path: Path) -> Path:
    p = tmp_path / "pdu1.dbc"
    p.write_text(PDU1_DBC)
    return p


def test_pdu1_destination_is_not_part_of_the_pgn(pdu1_dbc: Path) -> None:
    """TSC1 (PGN 0, PDU1): the DBC id says destination 0xFF, the bus sends to 0x00 and 0x03."""
    db = cantools.database.load_file(pdu1_dbc)
    assert isinstance(db, Database)
    assert db.get_message_by_name("TSC1").frame_id == 0x0C00FFFE
    rows = [(j1939_id(0, sa=0x27, da=da), bytes([1, *int(8 * (900 + da)).to_bytes(2, "little"),
                                                  125, 0, 0, 0, 0])) for da in (0x00, 0x03, 0xFF)]
    # a PDU2 message defined with source address 0xFE in the DBC, seen from 0x00 on the bus
    rows.append((0x0CFE43_00, bytes(8)))
    out = CanDecoder(pdu1_dbc).decode(table(rows))
    assert out["TSC1.ReqSpeed"].value.tolist() == [900.0, 903.0, 1155.0]
    assert out["TSC1.ReqSpeed"].source_address.tolist() == [0x27] * 3  # type: ignore[union-attr]
    assert out["TSC1.ReqTorque"].value.tolist() == [0.0] * 3
    assert len(out["EEC1SA_FE.Speed"]) == 1


def test_pgn_defined_twice_matches_each_source_address(pdu1_dbc: Path) -> None:
    """EEC1_A (SA 0x01) and EEC1_B (SA 0x02) share PGN 61444: each keeps its own sender; an
    ordinary (non-J1939) extended message with the same PGN takes its exact id first."""
    rows = [(0x0CF00401, eec1(8)), (0x0CF00402, eec1(16)), (0x18F00401, eec1(24)),
            (0x0CF00408, eec1(32)), (0x0CF00409, eec1(40))]
    dec = CanDecoder(pdu1_dbc)
    out = dec.decode(table(rows))
    assert out["EEC1_A.SpeedA"].value.tolist() == [1.0, 3.0]
    assert out["EEC1_A.SpeedA"].source_address.tolist() == [1, 1]  # type: ignore[union-attr]
    assert out["EEC1_B.SpeedB"].value.tolist() == [2.0]
    assert out["NotJ1939.Raw"].value.tolist() == [32.0]
    assert out["NotJ1939.Raw"].source_address is None
    unk = dec.unknown_ids(table(rows))
    assert unk["arbitration_id"].tolist() == [0x0CF00409]


# --------------------------------------------------------------------------- ranges


def test_not_available_and_error_ranges() -> None:
    rows = [(0x0CF00400, eec1(0xFAFF, 0xFA)),   # largest valid values
            (0x0CF00400, eec1(0xFB00, 0xFB)),   # parameter-specific / reserved → NA
            (0x0CF00400, eec1(0xFE00, 0xFE)),   # error
            (0x0CF00400, eec1(0xFEFF, 0xFE)),
            (0x0CF00400, eec1(0xFFFF, 0xFF)),   # not available
            (0x0CF00400, eec1(0x0000, 0x00))]
    out = CanDecoder(DBC).decode(table(rows), ["EEC1.EngSpeed", "EEC1.ActualEngPercentTorque"])
    speed, torque = out["EEC1.EngSpeed"], out["EEC1.ActualEngPercentTorque"]
    assert speed.flag is not None and torque.flag is not None
    assert speed.flag.tolist() == [0, 1, 2, 2, 1, 0]
    assert torque.flag.tolist() == [0, 1, 2, 2, 1, 0]
    np.testing.assert_array_equal(speed.value, [8031.875, np.nan, np.nan, np.nan, np.nan, 0.0])
    np.testing.assert_array_equal(torque.value, [125.0, np.nan, np.nan, np.nan, np.nan, -125.0])
    raw = CanDecoder(DBC, j1939_ranges=False).decode(table(rows), ["EEC1.EngSpeed"])
    assert raw["EEC1.EngSpeed"].value.tolist() == [v * 0.125 for v in
                                                  (0xFAFF, 0xFB00, 0xFE00, 0xFEFF, 0xFFFF, 0)]
    assert not raw["EEC1.EngSpeed"].flag.any()  # type: ignore[union-attr]


def test_two_bit_states() -> None:
    rows = [(0x0CFE4380, bytes([0, 0, 0, 0, state << 6 | mode << 4, 0xFF, 0xFF, 0xFF]))
            for state, mode in [(0, 0), (1, 1), (2, 3), (3, 2)]]
    out = CanDecoder(DBC).decode(table(rows))
    eng = out["RearPTO.RearPTOEngagement"]
    assert eng.flag.tolist() == [0, 0, 2, 1]  # type: ignore[union-attr]
    np.testing.assert_array_equal(eng.value, [0.0, 1.0, np.nan, np.nan])
    assert eng.is_state and eng.choices[3] == "not available"
    assert out["RearPTO.RearPTO1000Mode"].flag.tolist() == [0, 0, 1, 2]  # type: ignore[union-attr]


def test_range_rule_only_on_unsigned_integer_j1939_signals() -> None:
    """Rig telemetry (not J1939): 0xFF is a value; lengths without a reserved range stay."""
    rows = [(0x100, bytes([0xFF] * 8))]
    out = CanDecoder(DBC).decode(table(rows, extended=False))
    assert out["PtoTorque.TorqueCounter"].value.tolist() == [255.0]
    assert out["PtoTorque.ShaftTorque"].value.tolist() == [-0.01]
    assert not out["PtoTorque.TorqueCounter"].flag.any()  # type: ignore[union-attr]
    assert j1939.range_flags(np.array([7], np.uint64), 3) is None
    assert j1939.range_flags(np.array([0xE, 0xF, 0xD], np.uint64), 4).tolist() == [2, 1, 0]  # type: ignore[union-attr]
    flags = j1939.range_flags(np.array([0xFAFFFFFF, 0xFB000000, 0xFE123456, 0xFFFFFFFF],
                                       np.uint64), 32)
    assert flags is not None and flags.tolist() == [0, 1, 2, 1]


def test_shipped_dbc_ranges_agree_with_cantools_raw_values() -> None:
    """On random J1939 payloads, flags follow the rule on cantools' raw values, and the valid
    samples equal cantools' scaled values."""
    db = cantools.database.load_file(DBC)
    assert isinstance(db, Database)
    rng = np.random.default_rng(11)
    msgs = [m for m in db.messages if m.protocol == "j1939"]
    rows = []
    for _ in range(500):
        m = msgs[rng.integers(len(msgs))]
        sa = int(rng.integers(0, 256))
        rows.append(((m.frame_id & ~0xFF) | sa, rng.integers(0, 256, 8, dtype=np.uint8).tobytes()))
    ft = table(rows)
    out = CanDecoder(DBC).decode(ft)
    for m in msgs:
        pick = [i for i, (fid, _) in enumerate(rows) if j1939.pgn_of_id(fid) ==
                j1939.pgn_of_id(m.frame_id)]
        for sig in m.signals:
            s = out[f"{m.name}.{sig.name}"]
            assert s.source_address.tolist() == [rows[i][0] & 0xFF for i in pick]  # type: ignore[union-attr]
            for k, i in enumerate(pick):
                raw_vals = db.decode_message(m.frame_id, rows[i][1], decode_choices=False,
                                             scaling=False)
                vals = db.decode_message(m.frame_id, rows[i][1], decode_choices=False)
                assert isinstance(raw_vals, dict) and isinstance(vals, dict)
                raw, val = raw_vals[sig.name], vals[sig.name]
                assert isinstance(raw, int)
                L = sig.length
                top = raw >> (L - 8) if L >= 8 else raw
                if L >= 8:
                    want = 0 if top <= 0xFA else (2 if top == 0xFE else 1)
                elif L in (2, 4):
                    full = (1 << L) - 1
                    want = 2 if raw == full - 1 else (1 if raw == full else 0)
                else:
                    want = 0
                assert s.flag[k] == want, (m.name, sig.name, raw)  # type: ignore[index]
                if want == 0:
                    assert s.value[k] == pytest.approx(val, rel=1e-12)
                else:
                    assert np.isnan(s.value[k])


def test_can_message_list_round_trip() -> None:
    """Frames built from python-can messages encoded by cantools decode back (rel 1e-12)."""
    db = cantools.database.load_file(DBC)
    assert isinstance(db, Database)
    m = db.get_message_by_name("FrontPTO")
    vals = {"FrontPTOSpeed": 1000.125, "FrontPTOSetPoint": 1000.0, "FrontPTOEconomyMode": 0,
            "FrontPTO1000Mode": 1, "FrontPTOEngagement": 1}
    msg = can.Message(arbitration_id=(m.frame_id & ~0xFF) | 0x2A, data=m.encode(vals))
    ft = table([(msg.arbitration_id, bytes(msg.data))])
    out = CanDecoder(DBC).decode(ft, [f"FrontPTO.{k}" for k in vals])
    for k, v in vals.items():
        assert out[f"FrontPTO.{k}"].value.tolist() == [v]
        assert out[f"FrontPTO.{k}"].source_address.tolist() == [0x2A]  # type: ignore[union-attr]
