"""DBC decoding: vectorised decoder vs cantools ``decode_message`` (the reference), per frame.

Tolerances: values are compared exactly when cantools computes with exact integers and the
result is exactly representable; otherwise to 1e-12 relative to the size of the terms
``|raw * scale| + |offset|`` (both sides evaluate ``raw * scale + offset`` in float64, but
cantools keeps Python integers for integer scale/offset and rounds once at the end).
"""

from __future__ import annotations

import math
from pathlib import Path

import can
import cantools
import numpy as np
import pytest
from cantools.database.can import Database, Message, Signal
from cantools.database.conversion import BaseConversion
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pipelines.recordings.io.can.dbc import CanDecoder, DbcError, UnknownSignalError
from pipelines.recordings.io.frames import FrameTable

DBC = Path(__file__).resolve().parents[2] / "data" / "dbc" / "ptoid_synthetic.dbc"


# --------------------------------------------------------------------------- helpers


def frames_from_messages(msgs: list[can.Message], width: int = 8) -> FrameTable:
    """FrameTable from python-can messages (the readers' hand-off, built directly)."""
    n = len(msgs)
    chans = []
    for m in msgs:
        c = str(m.channel) if m.channel is not None else "0"
        if c not in chans:
            chans.append(c)
    data = np.zeros((n, width), np.uint8)
    for i, m in enumerate(msgs):
        data[i, :len(m.data)] = np.frombuffer(bytes(m.data), np.uint8)
    return FrameTable(
        np.array([round(m.timestamp * 1e9) for m in msgs], np.int64),
        np.array([chans.index(str(m.channel) if m.channel is not None else "0") for m in msgs],
                 np.int16),
        np.array([m.arbitration_id for m in msgs], np.uint32),
        np.array([m.is_extended_id for m in msgs], bool),
        np.array([m.is_fd for m in msgs], bool),
        np.array([m.is_remote_frame for m in msgs], bool),
        np.array([m.is_error_frame for m in msgs], bool),
        np.array([len(m.data) for m in msgs], np.uint8), data, tuple(chans))


def random_frames(ids: np.ndarray, ext: np.ndarray, n: int, rng: np.random.Generator,
                  width: int = 8, dlc: int = 8) -> tuple[FrameTable, np.ndarray]:
    """n frames with random payloads, ids drawn from ``ids``; returns (table, pick index)."""
    pick = rng.integers(0, len(ids), n)
    data = rng.integers(0, 256, (n, width), dtype=np.uint8)
    data[:, dlc:] = 0
    ft = FrameTable(np.arange(n, dtype=np.int64) * 1_000_000, np.zeros(n, np.int16),
                    ids[pick].astype(np.uint32), ext[pick].astype(bool), np.zeros(n, bool),
                    np.zeros(n, bool), np.zeros(n, bool), np.full(n, dlc, np.uint8), data, ("0",))
    return ft, pick


def close(got: float, want: float, raw: float | int, scale: float, offset: float) -> bool:
    if isinstance(want, float) and math.isnan(want):
        return math.isnan(got)
    if got == want:
        return True
    size = abs(float(raw) * scale) + abs(offset)
    return abs(got - float(want)) <= 1e-12 * max(size, abs(float(want)))


def cantools_decode(db: Database, frame_id: int, payload: bytes,
                    **kw: bool) -> dict[str, object]:
    """cantools' decode_message of one frame (no choices), as a plain dict."""
    vals = db.decode_message(frame_id, payload, decode_choices=False, **kw)
    assert isinstance(vals, dict)
    return dict(vals)


def reference(db: Database, ft: FrameTable, **kw: object) -> dict[str, list[tuple[int, object]]]:
    """cantools decode_message per frame → {"Message.Signal": [(row, value), ...]}."""
    out: dict[str, list[tuple[int, object]]] = {}
    for i in range(len(ft)):
        msg = db.get_message_by_frame_id(int(ft.arbitration_id[i]))
        payload = bytes(ft.data[i, :int(ft.dlc[i])])
        vals = db.decode_message(msg.frame_id, payload, decode_choices=False, **kw)  # type: ignore[arg-type]
        assert isinstance(vals, dict)
        for k, v in vals.items():
            out.setdefault(f"{msg.name}.{k}", []).append((i, v))
    return out


# --------------------------------------------------------------------------- random layouts


@st.composite
def layouts(draw: st.DrawFn) -> tuple[Signal, int]:
    """One random signal and a message length (bytes) that holds it."""
    msg_len = draw(st.sampled_from([1, 2, 3, 4, 5, 6, 7, 8, 8, 8, 12, 16, 24, 64]))
    big = draw(st.booleans())
    is_float = draw(st.booleans()) if msg_len >= 2 else False
    if is_float:
        length = draw(st.sampled_from([l for l in (16, 32, 64) if l <= 8 * msg_len]))
    else:
        length = draw(st.integers(1, min(64, 8 * msg_len)))
    first = draw(st.integers(0, 8 * msg_len - length))  # LSB (Intel) / linear MSB (Motorola)
    start = 8 * (first // 8) + 7 - first % 8 if big else first
    signed = draw(st.booleans())
    kind = draw(st.sampled_from(["identity", "int", "float"]))
    scale: float
    offset: float
    if kind == "identity":
        scale, offset = 1, 0
    elif kind == "int":
        scale = draw(st.integers(-7, 7).filter(bool))
        offset = draw(st.integers(-10**6, 10**6))
    else:
        scale = draw(st.sampled_from([0.125, 0.01, 0.1, -0.5, 1e-6, 3.7, 1e3]))
        offset = draw(st.floats(-1e4, 1e4, allow_nan=False))
    conv = BaseConversion.factory(scale=scale, offset=offset, choices=None, is_float=is_float)
    sig = Signal("S", start, length, "big_endian" if big else "little_endian", signed,
                 conversion=conv)
    return sig, msg_len


@settings(max_examples=1000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(layouts(), st.integers(0, 2**32 - 1), st.booleans())
def test_random_layout_matches_cantools(layout: tuple[Signal, int], seed: int,
                                        wide: bool) -> None:
    sig, msg_len = layout
    db = Database(messages=[Message(0x123, "M", msg_len, [sig])])
    rng = np.random.default_rng(seed)
    n = 40
    width = 64 if wide or msg_len > 8 else 8
    data = rng.integers(0, 256, (n, width), dtype=np.uint8)
    data[:, msg_len:] = 0
    data[0, :msg_len] = 0xFF  # all ones: sign bit, NaN/inf patterns, top of range
    data[1, :msg_len] = 0x00
    ft = FrameTable(np.arange(n, dtype=np.int64), np.zeros(n, np.int16),
                    np.full(n, 0x123, np.uint32), np.zeros(n, bool), np.zeros(n, bool),
                    np.zeros(n, bool), np.zeros(n, bool), np.full(n, msg_len, np.uint8), data,
                    ("0",))
    got = CanDecoder(db).decode(ft)["M.S"]
    assert got.time.tolist() == list(range(n))
    for i in range(n):
        payload = bytes(data[i, :msg_len])
        want = cantools_decode(db, 0x123, payload, scaling=True)["S"]
        raw = cantools_decode(db, 0x123, payload, scaling=False)["S"]
        assert isinstance(want, (int, float)) and isinstance(raw, (int, float))
        assert close(float(got.value[i]), want, raw, sig.scale, sig.offset), (
            f"row {i}: {payload.hex()} {sig.byte_order} start {sig.start} len {sig.length} "
            f"signed {sig.is_signed} float {sig.is_float}: got {got.value[i]!r}, want {want!r}")
        if isinstance(want, int) and abs(want) < 2**53:
            assert got.value[i] == want  # integers exactly


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(1, 16), st.booleans(), st.booleans()), min_size=2,
                max_size=6), st.integers(0, 2**32 - 1))
def test_packed_message_matches_cantools(fields: list[tuple[int, bool, bool]], seed: int) -> None:
    """Several adjacent signals (mixed byte order per message) share one payload word."""
    big = fields[0][2]
    signals = []
    pos = 0
    for k, (length, signed, _) in enumerate(fields):
        if pos + length > 64:
            break
        start = 8 * (pos // 8) + 7 - pos % 8 if big else pos
        signals.append(Signal(f"S{k}", start, length, "big_endian" if big else "little_endian",
                              signed, conversion=BaseConversion.factory(0.5, -3)))
        pos += length
    db = Database(messages=[Message(0x7FF, "P", 8, signals)])
    rng = np.random.default_rng(seed)
    ft, _ = random_frames(np.array([0x7FF]), np.array([False]), 30, rng)
    got = CanDecoder(db).decode(ft)
    ref = reference(db, ft)
    for name, rows in ref.items():
        assert [v for _, v in rows] == pytest.approx(got[name].value.tolist(), rel=1e-12)


# --------------------------------------------------------------------------- shipped DBC


def test_shipped_dbc_matches_cantools_on_random_frames() -> None:
    db = cantools.database.load_file(DBC)
    assert isinstance(db, Database)
    rng = np.random.default_rng(20240611)
    ids = np.array([m.frame_id for m in db.messages])
    ext = np.array([m.is_extended_frame for m in db.messages])
    ft, pick = random_frames(ids, ext, 3000, rng)
    mux_rows = ids[pick] == db.get_message_by_name("RigStatus").frame_id
    ft.data[mux_rows, 0] %= 3  # pages 0-2 (cantools raises on others; see the mux test)
    got = CanDecoder(DBC, j1939_ranges=False).decode(ft)
    ref = reference(db, ft)
    assert set(ref) <= set(got)
    for name, rows in ref.items():
        s = got[name]
        assert s.time.tolist() == [ft.timestamp[i] for i, _ in rows], name
        want = np.array([v for _, v in rows], float)
        np.testing.assert_allclose(s.value, want, rtol=1e-12, atol=0, equal_nan=True,
                                   err_msg=name)
        assert not s.flag.any()  # type: ignore[union-attr]
    for name, s in got.items():  # nothing decoded that cantools does not decode
        assert len(s) == len(ref.get(name, [])), name


def test_shipped_dbc_layout() -> None:
    """The documented layout: EEC1 / ISOBUS p.t.o. per J1939-71 / ISO 11783-7."""
    dec = CanDecoder(DBC)
    speed = 1000.0  # rpm
    eec1 = bytes([0xF0, 0x7D, 125 + 40, *int(speed / 0.125).to_bytes(2, "little"), 0, 0xFF,
                  0xFF])
    rear = bytes([*int(540 / 0.125).to_bytes(2, "little"),
                  *int(540 / 0.125).to_bytes(2, "little"), 0b01_00_00_00, 0xFF, 0xFF, 0xFF])
    tq = int(-1234.56 * 100) & 0xFFFFFF
    ptotq = tq.to_bytes(3, "little") + (4321).to_bytes(3, "little") + bytes([7, 1])
    spd = (54012).to_bytes(3, "big") + (int(-1.5 * 100) & 0xFFFFFF).to_bytes(3, "big") \
        + (18000).to_bytes(2, "big")
    ft = frames_from_messages([
        can.Message(timestamp=0.0, arbitration_id=0x0CF00400, data=eec1),
        can.Message(timestamp=0.01, arbitration_id=0x0CFE4380, data=rear),
        can.Message(timestamp=0.02, arbitration_id=0x100, is_extended_id=False, data=ptotq),
        can.Message(timestamp=0.03, arbitration_id=0x101, is_extended_id=False, data=spd),
    ])
    out = dec.decode(ft)
    assert out["EEC1.EngSpeed"].value.tolist() == [speed]
    assert out["EEC1.EngSpeed"].unit == "rpm"
    assert out["EEC1.ActualEngPercentTorque"].value.tolist() == [40.0]
    assert out["RearPTO.RearPTOSpeed"].value.tolist() == [540.0]
    assert out["RearPTO.RearPTOEngagement"].value.tolist() == [1.0]
    assert out["RearPTO.RearPTO1000Mode"].value.tolist() == [0.0]
    assert out["RearPTO.RearPTOEngagement"].is_state
    assert out["RearPTO.RearPTOEngagement"].choices[1] == "engaged"
    assert out["PtoTorque.ShaftTorque"].value.tolist() == pytest.approx([-1234.56], abs=1e-9)
    assert out["PtoTorque.ShaftTorque"].unit == "N.m"
    assert out["PtoTorque.LoadTorque"].value.tolist() == pytest.approx([43.21], abs=1e-9)
    assert out["PtoSpeed.SpeedIn"].value.tolist() == pytest.approx([540.12], abs=1e-9)
    assert out["PtoSpeed.SpeedOut"].value.tolist() == pytest.approx([-1.5], abs=1e-9)
    assert out["PtoSpeed.AngleOut"].value.tolist() == pytest.approx([180.0], abs=1e-9)
    assert out["PtoTorque.ShaftTorque"].source_address is None
    assert out["EEC1.EngSpeed"].source_address.tolist() == [0x00]  # type: ignore[union-attr]
    assert out["RearPTO.RearPTOSpeed"].source_address.tolist() == [0x80]  # type: ignore[union-attr]


def test_shipped_dbc_multiplexed_and_value_tables() -> None:
    dec = CanDecoder(DBC)
    freq = np.float32(12.5).tobytes()
    msgs = [
        can.Message(timestamp=0.0, arbitration_id=0x180, is_extended_id=False,
                    data=bytes([0, 0x21, 0x10, 0x27, 0, 0, 0, 0])),  # page 0
        can.Message(timestamp=0.1, arbitration_id=0x180, is_extended_id=False,
                    data=bytes([1, 0xF6, 0xFF, 0x2C, 0x01, 0, 0, 0])),  # page 1: -1.0, 30.0
        can.Message(timestamp=0.2, arbitration_id=0x180, is_extended_id=False,
                    data=bytes([2, 0, 0, 0, *freq])),  # page 2: float32
        can.Message(timestamp=0.3, arbitration_id=0x180, is_extended_id=False,
                    data=bytes([9, 0, 0, 0, 0, 0, 0, 0])),  # undefined page
    ]
    out = dec.decode(frames_from_messages(msgs))
    ns = 1_000_000_000
    assert out["RigStatus.StatusPage"].value.tolist() == [0, 1, 2, 9]
    assert out["RigStatus.RigState"].time.tolist() == [0]
    assert out["RigStatus.RigState"].value.tolist() == [1.0]
    assert out["RigStatus.ClutchState"].value.tolist() == [2.0]
    assert out["RigStatus.SupplyVoltage"].value.tolist() == pytest.approx([10.0])
    assert out["RigStatus.BearingTemp"].time.tolist() == [ns // 10]
    assert out["RigStatus.BearingTemp"].value.tolist() == pytest.approx([-1.0])
    assert out["RigStatus.OilTemp"].value.tolist() == pytest.approx([30.0])
    assert out["RigStatus.ExcitationFrequency"].time.tolist() == [2 * ns // 10]
    assert out["RigStatus.ExcitationFrequency"].value.tolist() == [12.5]
    rig = out["RigStatus.RigState"]
    assert rig.is_state and rig.choices == {0: "idle", 1: "running", 2: "overrun",
                                            3: "slipping", 4: "fault"}
    assert not out["RigStatus.SupplyVoltage"].is_state


NESTED_DBC = """VERSION ""
NS_ :
BS_:
BU_: N
BO_ 512 Nested: 8 N
 SG_ Outer M : 0|8@1+ (1,0) [0|0] "" N
 SG_ Inner m1M : 8|8@1+ (1,0) [0|0] "" N
 SG_ OnlyOuter2 m2 : 8|16@1+ (1,0) [0|0] "" N
 SG_ A m3 : 16|16@1+ (0.5,0) [0|0] "" N
 SG_ B m4 : 16|16@1- (1,0) [0|0] "" N

SG_MUL_VAL_ 512 Inner Outer 1-1;
SG_MUL_VAL_ 512 OnlyOuter2 Outer 2-2;
SG_MUL_VAL_ 512 A Inner 3-3, 5-6;
SG_MUL_VAL_ 512 B Inner 4-4;
"""


def test_nested_multiplexing_matches_cantools(tmp_path: Path) -> None:
    path = tmp_path / "nested.dbc"
    path.write_text(NESTED_DBC)
    db = cantools.database.load_file(path)
    assert isinstance(db, Database)
    rng = np.random.default_rng(7)
    ft, _ = random_frames(np.array([512]), np.array([False]), 400, rng)
    ft.data[:, 0] = rng.integers(1, 3, len(ft))  # cantools raises on undefined mux values
    ft.data[:, 1] = rng.integers(3, 7, len(ft))
    got = CanDecoder(path).decode(ft)
    ref = reference(db, ft)
    assert {"Nested.A", "Nested.B", "Nested.OnlyOuter2"} <= set(ref)
    for name in got:
        rows = ref.get(name, [])
        assert got[name].time.tolist() == [ft.timestamp[i] for i, _ in rows], name
        assert got[name].value.tolist() == [float(v) for _, v in rows], name  # type: ignore[arg-type]
    # undefined mux values select nothing below them (cantools raises DecodeError instead)
    ft.data[:3, 0] = [0, 1, 2]
    ft.data[:3, 1] = [3, 7, 3]
    ft.data[:3, 2] = 0
    out = CanDecoder(path).decode(ft.select(np.arange(3)))
    assert out["Nested.Outer"].value.tolist() == [0, 1, 2]
    assert out["Nested.Inner"].value.tolist() == [7]
    assert len(out["Nested.A"]) == len(out["Nested.B"]) == 0
    assert out["Nested.OnlyOuter2"].value.tolist() == [3]


def test_short_frames_drop_the_signals_they_do_not_hold() -> None:
    """Like cantools ``allow_truncated=True``: a signal is present only if the frame holds it."""
    db = cantools.database.load_file(DBC)
    assert isinstance(db, Database)
    rng = np.random.default_rng(3)
    ft, _ = random_frames(np.array([0x100]), np.array([False]), 200, rng)
    ft.dlc[:] = rng.integers(0, 9, len(ft))
    for i, d in enumerate(ft.dlc):
        ft.data[i, d:] = 0
    got = CanDecoder(DBC).decode(ft, ["PtoTorque.ShaftTorque", "PtoTorque.TorqueSensorState"])
    for name in got:
        sig = name.split(".")[1]
        want = []
        for i in range(len(ft)):
            vals = db.decode_message(0x100, bytes(ft.data[i, :ft.dlc[i]]), decode_choices=False,
                                     allow_truncated=True)
            assert isinstance(vals, dict)
            if sig in vals:
                want.append((int(ft.timestamp[i]), vals[sig]))
        assert got[name].time.tolist() == [t for t, _ in want]
        assert got[name].value.tolist() == pytest.approx([v for _, v in want], rel=1e-12)


def test_remote_and_error_frames_are_skipped() -> None:
    ft = frames_from_messages([
        can.Message(timestamp=0.0, arbitration_id=0x100, is_extended_id=False, data=bytes(8)),
        can.Message(timestamp=0.1, arbitration_id=0x100, is_extended_id=False,
                    is_remote_frame=True, dlc=8),
        can.Message(timestamp=0.2, arbitration_id=0x100, is_extended_id=False,
                    is_error_frame=True, data=bytes(8)),
    ])
    dec = CanDecoder(DBC)
    assert dec.decode(ft, ["PtoTorque.ShaftTorque"])["PtoTorque.ShaftTorque"].time.tolist() == [0]
    assert len(dec.unknown_ids(ft)) == 0


def test_frame_format_must_match() -> None:
    """An extended frame with the id of a standard message is not that message."""
    ft = frames_from_messages([
        can.Message(timestamp=0.0, arbitration_id=0x100, is_extended_id=True, data=bytes(8)),
    ])
    dec = CanDecoder(DBC)
    assert len(dec.decode(ft, ["PtoTorque.ShaftTorque"])["PtoTorque.ShaftTorque"]) == 0
    unk = dec.unknown_ids(ft)
    assert unk["arbitration_id"].tolist() == [0x100] and unk["is_extended"].tolist() == [True]


# --------------------------------------------------------------------------- several DBCs


DBC_A = """VERSION ""
NS_ :
BS_:
BU_: N
BO_ 100 Alpha: 8 N
 SG_ X : 0|16@1+ (0.1,0) [0|0] "N.m" N
BO_ 101 Shared: 8 N
 SG_ Y : 0|8@1+ (1,0) [0|0] "" N
"""

DBC_B = """VERSION ""
NS_ :
BS_:
BU_: N
BO_ 101 SharedB: 8 N
 SG_ Y : 0|8@1+ (2,0) [0|0] "" N
BO_ 200 Beta: 8 N
 SG_ Z : 7|16@0- (1,0) [0|0] "rpm" N
"""


@pytest.fixture
def two_dbcs(tmp_path: Path) -> tuple[Path, Path]:
    a, b = tmp_path / "a.dbc", tmp_path / "b.dbc"
    a.write_text(DBC_A)
    b.write_text(DBC_B)
    return a, b


def _bus_frames() -> FrameTable:
    msgs: list[can.Message] = []
    for k, bus in enumerate(["can0", "can1", "can2"]):
        for fid in (100, 101, 200):
            msgs.append(can.Message(timestamp=0.1 * len(msgs), arbitration_id=fid,
                                    is_extended_id=False, channel=bus,
                                    data=bytes([k + 1, 0x01, 0, 0, 0, 0, 0, 0])))
    return frames_from_messages(msgs)


def test_several_dbcs_union_first_wins(two_dbcs: tuple[Path, Path]) -> None:
    a, b = two_dbcs
    ft = _bus_frames()
    dec = CanDecoder([a, b])
    out = dec.decode(ft)
    assert set(out) == {"Alpha.X", "Shared.Y", "Beta.Z"}  # id 101 comes from a.dbc
    assert out["Alpha.X"].value.tolist() == pytest.approx([25.7, 25.8, 25.9])
    assert out["Shared.Y"].value.tolist() == [1, 2, 3]
    assert out["Beta.Z"].value.tolist() == [0x0101, 0x0201, 0x0301]
    assert dec.sources_ == sorted([str(a), str(b)])


def test_dbc_per_bus(two_dbcs: tuple[Path, Path]) -> None:
    a, b = two_dbcs
    ft = _bus_frames()
    dec = CanDecoder({"can0": a, "can1": [b]})
    out = dec.decode(ft)
    assert set(out) == {"Alpha.X", "Shared.Y", "SharedB.Y", "Beta.Z"}
    assert out["Shared.Y"].value.tolist() == [1]      # can0 with a.dbc
    assert out["SharedB.Y"].value.tolist() == [4]     # can1 with b.dbc (scale 2)
    assert out["Beta.Z"].value.tolist() == [0x0201]   # only on can1
    unk = dec.unknown_ids(ft)
    assert sorted(zip(unk["bus"], unk["arbitration_id"], strict=True)) == [
        ("can0", 200), ("can1", 100), ("can2", 100), ("can2", 101), ("can2", 200)]
    # a default DBC for the other buses; a message defined for two buses gets qualified names
    dec2 = CanDecoder({"can0": a, "*": [a, b]})
    out2 = dec2.decode(ft)
    assert out2["can0:Alpha.X"].time.tolist() == [ft.timestamp[0]]
    assert out2["*:Alpha.X"].time.tolist() == [ft.timestamp[3], ft.timestamp[6]]
    assert out2["Beta.Z"].value.tolist() == [0x0201, 0x0301]
    with pytest.raises(UnknownSignalError, match="can0:Alpha.X"):
        dec2.decode(ft, ["Alpha.X"])
    # qualified names are accepted where the plain name is unique
    only = dec.decode(ft, ["can1:Beta.Z"])
    assert only["can1:Beta.Z"].value.tolist() == [0x0201]


def test_integer_bus_keys(two_dbcs: tuple[Path, Path]) -> None:
    a, _ = two_dbcs
    msgs = [can.Message(timestamp=0, arbitration_id=100, is_extended_id=False, channel=1,
                        data=bytes([1, 0, 0, 0, 0, 0, 0, 0]))]
    ft = frames_from_messages(msgs)
    assert CanDecoder({1: a}).decode(ft)["Alpha.X"].value.tolist() == pytest.approx([0.1])


def test_duplicate_message_name_across_dbcs(tmp_path: Path, two_dbcs: tuple[Path, Path]) -> None:
    a, _ = two_dbcs
    c = tmp_path / "c.dbc"
    c.write_text(DBC_A.replace("BO_ 100 Alpha", "BO_ 300 Alpha"))
    with pytest.raises(DbcError, match=r"Alpha.*0x64.*a\.dbc.*0x12C.*c\.dbc"):
        CanDecoder([a, c])


# --------------------------------------------------------------------------- reports


def test_contents_and_unknown_ids() -> None:
    msgs = [can.Message(timestamp=i * 0.001, arbitration_id=0x100, is_extended_id=False,
                        data=bytes(8)) for i in range(101)]
    msgs += [can.Message(timestamp=i * 0.01, arbitration_id=0x0CF00401, data=bytes(8))
             for i in range(11)]
    msgs += [can.Message(timestamp=i * 0.5, arbitration_id=0x555, is_extended_id=False,
                         data=bytes(8)) for i in range(3)]
    ft = frames_from_messages(msgs)
    df = CanDecoder(DBC).contents(ft)
    known = df[df["known"]].set_index("name")
    assert known.loc["PtoTorque.ShaftTorque", "count"] == 101
    assert known.loc["PtoTorque.ShaftTorque", "rate_hz"] == pytest.approx(1000.0)
    assert known.loc["PtoTorque.ShaftTorque", "unit"] == "N.m"
    assert known.loc["EEC1.EngSpeed", "rate_hz"] == pytest.approx(100.0)
    assert known.loc["EEC1.EngSpeed", "source_addresses"] == "0x01"
    assert known.loc["EEC1.EngSpeed", "first_ns"] == 0
    assert known.loc["EEC1.EngSpeed", "last_ns"] == 100_000_000
    assert "RigStatus.RigState" not in known.index  # no frames: not listed
    unknown = df[~df["known"]]
    assert unknown["arbitration_id"].tolist() == [0x555]
    assert unknown["count"].tolist() == [3]
    assert unknown["rate_hz"].tolist() == pytest.approx([2.0])
    assert len(CanDecoder(DBC).contents(ft, include_empty=True)) > len(df)


def test_empty_frame_table() -> None:
    dec = CanDecoder(DBC)
    out = dec.decode(FrameTable.empty())
    assert out and all(len(s) == 0 for s in out.values())
    assert len(dec.unknown_ids(FrameTable.empty())) == 0
    assert len(dec.contents(FrameTable.empty())) == 0


# --------------------------------------------------------------------------- bad input


def test_missing_dbc_names_the_file(tmp_path: Path) -> None:
    with pytest.raises(DbcError, match="DBC file not found: .*nope.dbc"):
        CanDecoder(tmp_path / "nope.dbc")
    with pytest.raises(DbcError, match="not a file"):
        CanDecoder(tmp_path)
    with pytest.raises(DbcError, match="no DBC"):
        CanDecoder([])


def test_dbc_syntax_error_names_file_and_cantools_message(tmp_path: Path) -> None:
    bad = tmp_path / "bad.dbc"
    bad.write_text(DBC_A.replace(' SG_ X : 0|16@1+ (0.1,0)', ' SG_ X : 0|16@1+ (0.1;0)'))
    with pytest.raises(DbcError) as exc:
        CanDecoder(bad)
    text = str(exc.value)
    assert str(bad) in text and "Invalid syntax" in text and "line 6" in text


def test_unknown_signal_lists_alternatives() -> None:
    dec = CanDecoder(DBC)
    with pytest.raises(UnknownSignalError) as exc:
        dec.decode(FrameTable.empty(), ["EEC1.EngineSpeed"])
    text = str(exc.value)
    assert "'EngineSpeed'" in text and "EEC1" in text and "EngSpeed" in text
    assert "ActualEngPercentTorque" in text  # the message's signals are listed
    with pytest.raises(UnknownSignalError, match="no message 'PtoTorq'.*PtoTorque.ShaftTorque"):
        dec.decode(FrameTable.empty(), ["PtoTorq.ShaftTorque"])
    with pytest.raises(UnknownSignalError, match="Message.Signal"):
        dec.decode(FrameTable.empty(), ["ShaftTorque"])
    assert isinstance(exc.value, LookupError)


def test_requested_names_keep_order_and_empty_series() -> None:
    dec = CanDecoder(DBC)
    names = ["PtoSpeed.SpeedOut", "EEC1.EngSpeed", "PtoSpeed.SpeedIn"]
    out = dec.decode(FrameTable.empty(), names)
    assert list(out) == names
    assert out["EEC1.EngSpeed"].unit == "rpm" and len(out["EEC1.EngSpeed"]) == 0


def test_many_messages_prefilter_agrees_with_single_requests() -> None:
    """With many messages the decoder lists distinct ids first; results must not change."""
    msgs = [Message(0x200 + k, f"M{k}", 8,
                    [Signal("V", 8 * (k % 7), 16, "little_endian", k % 2 == 1,
                            conversion=BaseConversion.factory(0.5, k))])
            for k in range(20)]
    db = Database(messages=msgs)
    rng = np.random.default_rng(5)
    ft, _ = random_frames(np.array([0x200, 0x205, 0x213, 0x7FF]), np.zeros(4, bool), 500, rng)
    dec = CanDecoder(db)
    every = dec.decode(ft)
    assert len(every) == 20
    for name in ("M0.V", "M5.V", "M19.V", "M3.V"):
        one = dec.decode(ft, [name])[name]
        assert one.time.tolist() == every[name].time.tolist()
        assert one.value.tolist() == every[name].value.tolist()
    assert len(every["M3.V"]) == 0 and len(every["M19.V"]) > 0
    assert not every["M0.V"].time.flags.writeable  # shared by the message's signals
