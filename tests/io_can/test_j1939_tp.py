"""J1939 transport protocol (BAM, RTS/CTS), DM1, EC1 reference torque and the empty-source
diagnostic, on logs written with python-can's writers and checked against a plain-Python
per-frame reassembly written here."""

from __future__ import annotations

import json
from pathlib import Path

import can
import cantools
import numpy as np
import pytest
from cantools.database.can import Database

from pipelines.cli.main import main
from pipelines.recordings.io.can import j1939_tp
from pipelines.recordings.io.can.dbc import CanDecoder
from pipelines.recordings.io.can.registry import read_frames

T0 = 1_700_000_000.0

# --------------------------------------------------------------------------- log builders


def ext(pgn: int, sa: int, da: int = 0xFF, prio: int = 7) -> int:
    pf = (pgn >> 8) & 0xFF
    ps = pgn & 0xFF if pf >= 240 else da
    return (prio << 26) | ((pgn >> 16) & 0x3) << 24 | pf << 16 | ps << 8 | sa


def msg(t: float, arb: int, data: bytes, channel: int = 0) -> can.Message:
    return can.Message(timestamp=round(T0 + t, 6), arbitration_id=arb, is_extended_id=True,
                       data=data, dlc=len(data), channel=channel)


def cm(t: float, sa: int, da: int, ctrl: int, b1: int, b2: int, b3: int, b4: int,
       pgn: int) -> can.Message:
    return msg(t, ext(0xEC00, sa, da), bytes([ctrl, b1, b2, b3, b4, pgn & 0xFF,
                                              (pgn >> 8) & 0xFF, pgn >> 16]))


def packets(payload: bytes) -> list[bytes]:
    n = -(-len(payload) // 7)
    pad = payload + b"\xff" * (7 * n - len(payload))
    return [bytes([k + 1]) + pad[7 * k:7 * k + 7] for k in range(n)]


def bam(t: float, sa: int, pgn: int, payload: bytes, gap: float = 0.05,
        order: list[int] | None = None, drop: tuple[int, ...] = (),
        dup: tuple[int, ...] = (), stall: tuple[int, float] | None = None
        ) -> list[can.Message]:
    """A BAM and its packets ``order`` (1-based numbers; default 1..n), ``gap`` apart;
    ``stall = (k, s)`` waits ``s`` seconds before the k-th packet sent."""
    pk = packets(payload)
    n = len(pk)
    out = [cm(t, sa, 0xFF, 32, len(payload) & 0xFF, len(payload) >> 8, n, 0xFF, pgn)]
    seq = [q for q in (order or list(range(1, n + 1))) if q not in drop]
    for q in dup:
        seq.insert(seq.index(q) + 1, q)
    for i, q in enumerate(seq):
        t += gap + (stall[1] if stall and stall[0] == i + 1 else 0.0)
        out.append(msg(t, ext(0xEB00, sa, 0xFF), pk[q - 1]))
    return out


def rts_cts(t: float, sa: int, da: int, pgn: int, payload: bytes, block: int = 3,
            abort_after: int | None = None, ack: bool = True,
            resend: int | None = None) -> list[can.Message]:
    """RTS from ``sa`` to ``da``, CTS blocks of ``block`` packets, the acknowledgement;
    ``abort_after``: the receiver aborts (reason 3) after that many packets; ``resend``: the
    receiver asks for that packet again after the first block."""
    pk = packets(payload)
    n = len(pk)
    out = [cm(t, sa, da, 16, len(payload) & 0xFF, len(payload) >> 8, n, block, pgn)]
    nxt, sent = 1, 0
    while nxt <= n:
        t += 0.01
        out.append(cm(t, da, sa, 17, min(block, n - nxt + 1), nxt, 0xFF, 0xFF, pgn))
        for q in range(nxt, min(n, nxt + block - 1) + 1):
            t += 0.01
            out.append(msg(t, ext(0xEB00, sa, da), pk[q - 1]))
            sent += 1
            if abort_after is not None and sent == abort_after:
                t += 0.01
                out.append(cm(t, da, sa, 255, 3, 0xFF, 0xFF, 0xFF, pgn))
                return out
        nxt += block
        if resend is not None:
            t += 0.01
            out.append(cm(t, da, sa, 17, 1, resend, 0xFF, 0xFF, pgn))
            t += 0.01
            out.append(msg(t, ext(0xEB00, sa, da), pk[resend - 1]))
            resend = None
    if ack:
        t += 0.01
        out.append(cm(t, da, sa, 19, len(payload) & 0xFF, len(payload) >> 8, n, 0xFF, pgn))
    return out


def write(path: Path, messages: list[can.Message]) -> Path:
    messages = sorted(messages, key=lambda m: m.timestamp)
    with can.Logger(str(path)) as w:
        for m in messages:
            w.on_message_received(m)
    return path


# --------------------------------------------------------------------------- the reference


def reference(messages: list[can.Message]) -> tuple[list[tuple[float, int, int, bytes]],
                                                     set[tuple[str, int, int]]]:
    """Plain-Python, frame-by-frame reassembly: delivered (time of the last packet used, SA,
    PGN, payload) and the problem kinds (kind, SA, PGN) it can tell: abort, timeout,
    missing, superseded, cut_by_end, and for delivered messages out_of_order and duplicate
    (a lost message is reported by why it was lost). A BAM is complete with its
    last missing packet; an RTS/CTS transfer at its acknowledgement (or an abort, or its end,
    when every packet is in), the last copy of a packet sent again used."""
    sessions: dict[tuple[object, int, int], dict[str, object]] = {}
    out: list[tuple[float, int, int, bytes]] = []
    probs: set[tuple[str, int, int]] = set()
    end = max(m.timestamp for m in messages)

    def deliver(s: dict[str, object]) -> None:
        pk = s["pk"]
        assert isinstance(pk, dict)
        data = b"".join(pk[k] for k in range(1, len(pk) + 1))[:s["size"]]  # type: ignore[misc,index]
        out.append((s["last_dt"], s["sa"], s["pgn"], data))  # type: ignore[arg-type]
        probs.update(s["notes"])  # type: ignore[arg-type]
        s["state"] = "done"

    def complete(s: dict[str, object]) -> bool:
        return len(s["pk"]) == s["n"]  # type: ignore[arg-type]

    def finish(s: dict[str, object], at: float | None) -> None:
        """An open session closes: at a new announcement (``at``) or at the end."""
        pk = s["pk"]
        assert isinstance(pk, dict)
        if s["state"] == "open" and complete(s):  # RTS/CTS without its acknowledgement
            deliver(s)
        if s["state"] == "open":
            stop = end if at is None else at
            if pk and max(pk) == s["n"]:
                kind = "missing"
            elif stop - s["last_dt"] > 0.75:  # type: ignore[operator]
                kind = "timeout"
            else:
                kind = "superseded" if at is not None else "cut_by_end"
            probs.add((kind, s["sa"], s["pgn"]))  # type: ignore[arg-type]
        s["state"] = "closed"

    for m in messages:
        if not m.is_extended_id or m.is_error_frame or m.is_remote_frame:
            continue
        i, d, t = m.arbitration_id, bytes(m.data), m.timestamp
        pf, ps, sa = (i >> 16) & 0xFF, (i >> 8) & 0xFF, i & 0xFF
        if pf == 0xEC:
            ctrl, pgn = d[0], d[5] | d[6] << 8 | d[7] << 16
            if ctrl in (16, 32):
                old = sessions.get((m.channel, sa, ps))
                if old is not None:
                    finish(old, t)
                sessions[(m.channel, sa, ps)] = {
                    "pgn": pgn, "size": d[1] | d[2] << 8, "n": d[3], "pk": {}, "last": t,
                    "last_dt": t, "state": "open", "sa": sa, "bam": ctrl == 32, "maxq": 0,
                    "notes": set()}  # packet oddities: reported with the message
            elif ctrl in (17, 19):
                s = sessions.get((m.channel, ps, sa))
                if s is not None and s["pgn"] == pgn:
                    s["last"] = t
                    if ctrl == 19 and s["state"] == "open" and complete(s):
                        deliver(s)
            elif ctrl == 255:
                for key in ((m.channel, sa, ps), (m.channel, ps, sa)):
                    s = sessions.get(key)
                    if s is not None and s["pgn"] == pgn and s["state"] in ("open", "done"):
                        if s["state"] == "open" and complete(s):
                            deliver(s)  # every packet was on the bus before the abort
                        elif s["state"] == "open":
                            s["state"] = "aborted"
                        probs.add(("abort", s["sa"], pgn))  # type: ignore[arg-type]
                        break
        elif pf == 0xEB:
            s = sessions.get((m.channel, sa, ps))
            if s is None or s["state"] != "open":
                if s is not None and s["state"] == "done":
                    probs.add(("duplicate", sa, s["pgn"]))  # type: ignore[arg-type]
                continue
            if t - s["last"] > 0.75:  # type: ignore[operator]
                s["state"] = "timeout"
                probs.add(("timeout", sa, s["pgn"]))  # type: ignore[arg-type]
                continue
            s["last"] = s["last_dt"] = t
            q = d[0]
            pk = s["pk"]
            assert isinstance(pk, dict)
            notes = s["notes"]
            assert isinstance(notes, set)
            if q in pk:
                notes.add(("duplicate", sa, s["pgn"]))
                if s["bam"]:
                    continue
            elif q < s["maxq"]:  # type: ignore[operator]
                notes.add(("out_of_order", sa, s["pgn"]))
            s["maxq"] = max(q, s["maxq"])  # type: ignore[call-overload]
            pk[q] = d[1:8]  # RTS/CTS: a packet sent again replaces the first copy
            if s["bam"] and complete(s):  # RTS/CTS: at the acknowledgement
                deliver(s)
    for s in sessions.values():
        finish(s, None)
    return sorted(out), probs


def ours(path: Path) -> tuple[list[tuple[float, int, int, bytes]], set[tuple[str, int, int]],
                              j1939_tp.TpResult]:
    frames, _ = read_frames(path)
    res = j1939_tp.reassemble(frames)
    m = res.messages
    got = []
    for k in range(len(m)):
        pgn = (int(m.arbitration_id[k]) >> 8) & 0x3FFFF
        got.append((round(int(m.timestamp[k]) / 1e9 - 0, 6), int(m.arbitration_id[k]) & 0xFF,
                    pgn, bytes(m.data[k, :int(m.dlc[k])])))
    kinds = {"abort", "timeout", "missing", "out_of_order", "duplicate", "retransmitted",
             "superseded", "cut_by_end"}
    probs = {("duplicate" if p.kind == "retransmitted" else p.kind, p.source_address,
              int(p.pgn)) for p in res.problems if p.kind in kinds and p.pgn is not None}
    return sorted(got), probs, res


def payload(n: int, seed: int) -> bytes:
    return bytes(np.random.default_rng(seed).integers(0, 256, n, dtype=np.uint8))


EC1, DM1 = 0xFEE3, 0xFECA


# --------------------------------------------------------------------------- transport


@pytest.mark.parametrize("suffix", [".blf", ".asc"])
def test_bam_and_rts_cts_with_abort_timeout_and_disorder(tmp_path: Path, suffix: str) -> None:
    """A mixed log: good BAM and RTS/CTS sessions from two senders, interleaved, plus one
    aborted, one timed out, one out of order, one with a lost packet and one duplicate."""
    ms = (bam(0.0, 0x00, EC1, payload(39, 1))                      # good BAM, 6 packets
          + bam(0.02, 0x03, DM1, payload(14, 2))                   # good, interleaved
          + rts_cts(0.5, 0x00, 0xF9, EC1, payload(39, 3))          # good RTS/CTS
          + rts_cts(1.5, 0x03, 0xF9, 0xFEDA, payload(30, 4), abort_after=2)  # aborted
          + bam(2.0, 0x00, DM1, payload(22, 5), stall=(3, 1.0))    # timeout before packet 3
          + bam(4.0, 0x00, EC1, payload(39, 6), order=[1, 3, 2, 4, 5, 6])  # out of order
          + bam(5.0, 0x03, EC1, payload(39, 7), drop=(4,))         # packet 4 lost
          + bam(6.0, 0x03, DM1, payload(18, 8), dup=(2,))          # packet 2 twice
          + rts_cts(7.0, 0x00, 0xF9, 0xFEDA, payload(60, 9), block=4, resend=2))
    path = write(tmp_path / f"tp{suffix}", ms)
    theirs = list(can.LogReader(str(path)))
    want, want_p = reference(theirs)
    got, got_p, res = ours(path)
    # times from the first frame (python-can's ASC reader starts at 0, ours at the header)
    frames, _ = read_frames(path)
    got = [(round(t - frames.timestamp[0] / 1e9, 6), sa, pgn, d) for t, sa, pgn, d in got]
    want = [(round(t - theirs[0].timestamp, 6), sa, pgn, d) for t, sa, pgn, d in want]
    assert len(want) == 6  # 2 good BAMs, 2 RTS/CTS, the disordered and the doubled BAM
    assert got == want
    assert got_p == want_p
    assert {p.kind for p in res.problems} >= {"abort", "timeout", "out_of_order", "missing",
                                              "duplicate", "retransmitted"}
    assert res.sessions == 9 and res.bam == 6 and res.rts == 3
    ab = next(p for p in res.problems if p.kind == "abort")
    assert "reason 3: timeout" in ab.text and "after 2 of 5 packets" in ab.text
    to = next(p for p in res.problems if p.kind == "timeout")
    assert to.pgn == DM1 and to.source_address == 0 and "after 2 of 4 packets" in to.text
    # the reassembled message keeps its sender and the announced size
    m = res.messages
    assert m.dlc.dtype == np.uint16 and sorted(set(m.dlc.tolist())) == [14, 18, 39, 60]
    assert {int(i) >> 26 for i in m.arbitration_id} == {j1939_tp.MESSAGE_PRIORITY}


@pytest.mark.parametrize("seed", [42, 3, 120, 777])
def test_random_sessions_agree_with_the_reference(tmp_path: Path, seed: int) -> None:
    """Thirty random sessions (senders, sizes; BAMs with a lost, doubled or swapped packet or
    a stall; RTS/CTS with aborts, packets asked for again, no acknowledgement; interleaved,
    back to back) give the messages of the per-frame reference byte for byte, and the same
    problems. (300 seeds agreed when this was written.)"""
    rng = np.random.default_rng(seed)
    ms: list[can.Message] = []
    busy: dict[int, float] = {}
    for k in range(30):
        sa = int(rng.choice([0x00, 0x03, 0x0B]))
        t = max(busy.get(sa, 0.0), float(rng.uniform(0, 15)))
        size = int(rng.integers(9, 80))
        data = payload(size, seed * 100 + k)
        n = -(-size // 7)
        pgn = int(rng.choice([EC1, DM1, 0xFEDA]))
        if rng.random() < 0.6:
            order = list(range(1, n + 1))
            drop: tuple[int, ...] = ()
            dup: tuple[int, ...] = ()
            stall = None
            r2 = rng.random()
            if r2 < 0.15 and n > 2:
                i = int(rng.integers(0, n - 1))
                order[i], order[i + 1] = order[i + 1], order[i]
            elif r2 < 0.3:
                drop = (int(rng.integers(1, n + 1)),)
            elif r2 < 0.45:
                dup = (int(rng.integers(1, n + 1)),)
            elif r2 < 0.55 and n > 1:
                stall = (int(rng.integers(2, n + 1)), float(rng.choice([0.5, 0.9])))
            part = bam(t, sa, pgn, data, gap=float(rng.uniform(0.01, 0.15)), order=order,
                       drop=drop, dup=dup, stall=stall)
        else:
            part = rts_cts(t, sa, 0xF9, pgn, data, block=int(rng.integers(1, 8)),
                           abort_after=int(rng.integers(1, n + 1)) if rng.random() < 0.2
                           else None,
                           resend=int(rng.integers(1, n + 1)) if rng.random() < 0.2 else None,
                           ack=bool(rng.random() < 0.9))
        busy[sa] = part[-1].timestamp - T0 + float(rng.choice([0.05, 1.0]))
        ms += part
    path = write(tmp_path / "random.blf", ms)
    want, want_p = reference(list(can.LogReader(str(path))))
    got, got_p, res = ours(path)
    assert len(want) > 15
    assert got == want
    assert got_p == want_p
    # both paths ran: clean BAMs (checked all at once) and sessions checked one by one
    assert len(res.problems) > 5 and len(res.messages) > len(
        {(p.source_address, p.pgn, p.time_ns) for p in res.problems if p.delivered})


def test_orphans_and_bad_announcements_are_reported(tmp_path: Path) -> None:
    ms = [msg(0.1, ext(0xEB00, 0x05), bytes([1, 1, 2, 3, 4, 5, 6, 7])),   # no session
          cm(0.2, 0x05, 0xFF, 32, 20, 0, 9, 0xFF, EC1),                  # 20 bytes, 9 packets
          cm(0.3, 0x06, 0x00, 19, 9, 0, 2, 0xFF, EC1)]                   # ack of nothing
    frames, _ = read_frames(write(tmp_path / "odd.blf", ms))
    res = j1939_tp.reassemble(frames)
    kinds = sorted(p.kind for p in res.problems)
    assert kinds == ["bad_announcement", "orphan", "orphan"]
    assert len(res.messages) == 0
    assert any("announces 20 bytes in 9 packets" in p.text for p in res.problems)
    assert json.dumps(res.to_dict())  # JSON-ready


# --------------------------------------------------------------------------- DBC decoding


TP_DBC = """VERSION ""
NS_ :
BS_:
BU_: N
BO_ 2566841342 EC1: 39 N
 SG_ EngSpeedAtIdlePoint1 : 0|16@1+ (0.125,0) [0|8031.875] "rpm" N
 SG_ EngReferenceTorque : 152|16@1+ (1,0) [0|64255] "Nm" N
 SG_ EngMomentaryOverspeedEnable : 304|2@1+ (1,0) [0|3] "" N
BO_ 2364540158 EEC1: 8 N
 SG_ ActualEngPercentTorque : 16|8@1+ (1,-125) [-125|125] "%" N
 SG_ EngSpeed : 24|16@1+ (0.125,0) [0|8031.875] "rpm" N
BA_DEF_ "ProtocolType" STRING ;
BA_ "ProtocolType" "J1939";
"""


def ec1_payload(ref_nm: int, idle_rpm: float = 800.0) -> bytes:
    b = bytearray(b"\xff" * 39)
    b[0:2] = int(idle_rpm / 0.125).to_bytes(2, "little")
    b[19:21] = ref_nm.to_bytes(2, "little")
    b[38] = 0xFC | 0x01
    return bytes(b)


def test_reassembled_ec1_decodes_through_the_dbc_like_cantools(tmp_path: Path) -> None:
    dbc = tmp_path / "tp.dbc"
    dbc.write_text(TP_DBC)
    ms = (bam(0.0, 0x00, EC1, ec1_payload(2300)) + rts_cts(1.0, 0x01, 0xF9, EC1,
                                                            ec1_payload(1500, 700.0)))
    frames, _ = read_frames(write(tmp_path / "ec1.blf", ms))
    res = j1939_tp.reassemble(frames)
    out = CanDecoder(dbc).decode(res.messages)
    db = cantools.database.load_file(dbc)
    assert isinstance(db, Database)
    want = [db.decode_message("EC1", bytes(res.messages.data[k, :39]), decode_choices=False)
            for k in range(2)]
    for sig in ("EngReferenceTorque", "EngSpeedAtIdlePoint1", "EngMomentaryOverspeedEnable"):
        assert out[f"EC1.{sig}"].value.tolist() == [w[sig] for w in want]  # type: ignore[index,call-overload]
    assert out["EC1.EngReferenceTorque"].value.tolist() == [2300.0, 1500.0]
    assert out["EC1.EngReferenceTorque"].source_address.tolist() == [0x00, 0x01]  # type: ignore[union-attr]
    # the raw frames alone hold no EC1 (it is never a single frame)
    assert len(CanDecoder(dbc).decode(frames, ["EC1.EngReferenceTorque"])[
        "EC1.EngReferenceTorque"]) == 0


# --------------------------------------------------------------------------- DM1, EC1, ingest


def dm1_payload(lamps: int, dtcs: list[tuple[int, int, int, int]]) -> bytes:
    """Lamp byte, flash byte 0xFF, then (SPN, FMI, CM, OC) per DTC; one DTC is a single
    frame padded with 0xFF, none is SPN 0 / FMI 0."""
    b = bytearray([lamps, 0xFF])
    for spn, fmi, cm_bit, oc in dtcs or [(0, 0, 0, 0)]:
        b += bytes([spn & 0xFF, (spn >> 8) & 0xFF, ((spn >> 11) & 0xE0) | fmi,
                    (cm_bit << 7) | oc])
    return bytes(b) + b"\xff" * (8 - len(b)) if len(b) < 8 else bytes(b)


def dm1_reference(messages: list[can.Message]) -> dict[tuple[int, int, int], dict[str, object]]:
    """Plain Python: every DM1 (single frames and the reference's reassembly), per DTC:
    first/last time, number of messages, last OC, MIL and amber of the last message."""
    singles = [(m.timestamp, m.arbitration_id & 0xFF, bytes(m.data)) for m in messages
               if m.is_extended_id and (m.arbitration_id >> 8) & 0x3FFFF == DM1]
    multi, _ = reference(messages)
    allm = sorted(singles + [(t, sa, d) for t, sa, pgn, d in multi if pgn == DM1])
    out: dict[tuple[int, int, int], dict[str, object]] = {}
    for t, sa, d in allm:
        for k in range((len(d) - 2) // 4):
            b2, b3, b4, b5 = d[2 + 4 * k:6 + 4 * k]
            spn, fmi = b2 | b3 << 8 | (b4 & 0xE0) << 11, b4 & 0x1F
            if (spn == 0 and fmi == 0) or (b2, b3, b4, b5) == (255, 255, 255, 255):
                continue
            e = out.setdefault((sa, spn, fmi), {"first": t, "n": 0})
            e.update(last=t, oc=b5 & 0x7F, cm=b5 >> 7, n=int(e["n"]) + 1,  # type: ignore[call-overload]
                     mil=("off", "on")[(d[0] >> 6) & 3] if (d[0] >> 6) & 3 < 2 else "?",
                     amber=("off", "on")[(d[0] >> 2) & 3] if (d[0] >> 2) & 3 < 2 else "?")
    return out


def engine_log(tmp_path: Path, *, ec1: bool = True, sa: int = 0x00) -> tuple[Path, np.ndarray]:
    """10 s of EEC1 at 100 Hz from ``sa`` (percent torque 40 ± 20 %), EC1 by BAM twice,
    DM1: one DTC in single frames, two by BAM from 4 s, cleared from 8 s."""
    k = np.arange(1000)
    pct = np.round(40 + 20 * np.sin(2 * np.pi * 0.5 * k / 100)).astype(int)
    speed = int(1900 / 0.125).to_bytes(2, "little")
    ms = [msg(i / 100, ext(0xF004, sa, prio=3), bytes([0xF0, 0x7D, p + 125, *speed, sa, 0xFF,
                                                       0xFF]))
          for i, p in zip(k.tolist(), pct.tolist(), strict=True)]
    if ec1:
        ms += bam(0.503, sa, EC1, ec1_payload(2300)) + bam(5.503, sa, EC1, ec1_payload(2300))
    for i in range(10):
        t = i + 0.25
        if i < 4:
            ms.append(msg(t, ext(DM1, sa, prio=6), dm1_payload(0b00_00_01_00,
                                                               [(110, 0, 0, 3)])))
        elif i < 8:
            ms += bam(t, sa, DM1, dm1_payload(0b01_00_01_00, [(110, 0, 0, 3 + (i > 5)),
                                                              (520_000, 31, 0, 1)]))
        else:
            ms.append(msg(t, ext(DM1, sa, prio=6), dm1_payload(0, [])))
    return write(tmp_path / "engine.blf", ms), pct


MAP = """dbc = ["{dbc}"]
{extra}
[resample]
rate_hz = 100.0
[channels.drive_torque]
source = "EEC1.ActualEngPercentTorque"
unit = "%"
ratio = 3.52
{channel}
"""


def write_map(tmp_path: Path, dbc_text: str = TP_DBC, extra: str = "", channel: str = ""
              ) -> Path:
    dbc = tmp_path / "j.dbc"
    dbc.write_text(dbc_text)
    m = tmp_path / "m.toml"
    m.write_text(MAP.format(dbc=dbc, extra=extra, channel=channel), encoding="utf-8")
    return m


def test_ingest_drive_torque_from_percent_and_ec1(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    """`ptoid ingest` of EEC1 + EC1: drive torque in N·m at the p.t.o. = % / 100 × 2300 N·m
    × 3.52; the report lists EC1's reference and the DM1 faults as the per-frame reference
    reads them."""
    rec, pct = engine_log(tmp_path)
    m = write_map(tmp_path)
    out = tmp_path / "o.parquet"
    assert main(["ingest", str(rec), "--signals", str(m), "--out", str(out)]) == 0
    import pandas as pd

    df = pd.read_parquet(out)
    # the grid is the samples' nominal times; the log keeps them to ~1 µs, and a 1 µs shift
    # on the steepest 10 ms step (1 % = 81 N·m) moves a value by 0.008 N·m
    np.testing.assert_allclose(df["drive_torque"].to_numpy(), pct / 100 * 2300 * 3.52,
                               rtol=0, atol=0.01)
    rep = json.loads((tmp_path / "o.report.json").read_text())
    j = rep["j1939"]
    assert j["reference_torque_Nm"] == {"0x00": [2300.0]}
    assert rep["channels"][0]["reference_torque_Nm"] == 2300.0
    assert j["transport"]["sessions"] == 6 and j["transport"]["problem_count"] == 0
    want = dm1_reference(list(can.LogReader(str(rec))))
    got = {(f["source_address"], f["spn"], f["fmi"]): f for f in j["dm1"]}
    assert set(got) == set(want) == {(0, 110, 0), (0, 520_000, 31)}
    t0 = 0.0  # the table starts at the first EEC1, the recording's first frame
    for key, w in want.items():
        g = got[key]
        assert g["first_s"] == pytest.approx(float(w["first"]) - T0 - t0, abs=1e-6)  # type: ignore[arg-type]
        assert g["last_s"] == pytest.approx(float(w["last"]) - T0 - t0, abs=1e-6)  # type: ignore[arg-type]
        assert (g["messages"], g["occurrence_count"], g["conversion_method"]) == (
            w["n"], w["oc"], w["cm"])
        assert (g["lamp_mil"], g["lamp_amber_warning"]) == (w["mil"], w["amber"])
        assert g["active_at_end"] is False  # cleared by the last DM1
    assert got[(0, 110, 0)]["max_occurrence_count"] == 4
    text = capsys.readouterr().out
    assert "DM1 from 0x00: SPN 110 FMI 0, OC 4" in text and "6 session(s) (6 BAM" in text
    assert "100 % = 2300 N·m" in text


def test_reference_torque_from_the_map_or_a_one_line_error(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rec, pct = engine_log(tmp_path, ec1=False)
    m = write_map(tmp_path)
    assert main(["ingest", str(rec), "--signals", str(m), "--out",
                 str(tmp_path / "o.parquet")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    assert "channels.drive_torque.reference_torque" in err
    assert "no EC1 (PGN 65251, SPN 544) from source address 0x00" in err
    m = write_map(tmp_path, channel="reference_torque = 2000.0")
    assert main(["ingest", str(rec), "--signals", str(m), "--out",
                 str(tmp_path / "o.parquet")]) == 0
    import pandas as pd

    np.testing.assert_allclose(pd.read_parquet(tmp_path / "o.parquet")["drive_torque"],
                               pct / 100 * 2000 * 3.52, rtol=0, atol=0.01)  # as above
    # the map's value wins over the record's, with a warning
    rec, _ = engine_log(tmp_path)
    assert main(["ingest", str(rec), "--signals", str(m), "--out",
                 str(tmp_path / "o.parquet")]) == 0
    assert "the map's reference_torque = 2000 N·m is used; the recording's EC1 states 2300" \
        in capsys.readouterr().out


BARE_DBC = TP_DBC.replace('BA_DEF_ "ProtocolType" STRING ;\nBA_ "ProtocolType" "J1939";\n', "")


def test_bare_j1939_dbc_gets_the_diagnostic_and_j1939_true_decodes(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Issue 12 item 3: EEC1 with SA 0xFE in a DBC without VFrameFormat/ProtocolType, a record
    from SA 0x00: the error names the id, the PGN, the senders and the fix; `j1939 = true`
    (or the channel's source_address) decodes it."""
    assert "ProtocolType" not in BARE_DBC
    rec, pct = engine_log(tmp_path)
    m = write_map(tmp_path, BARE_DBC)
    assert main(["ingest", str(rec), "--signals", str(m), "--out",
                 str(tmp_path / "o.parquet")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    assert "'EEC1.ActualEngPercentTorque' (channel 'drive_torque') has 0 sample(s)" in err
    assert "29-bit id 0x0CF004FE (PGN 61444 = 0xF004, source address 0xFE)" in err
    assert "1,000 frame(s) of PGN 61444, from source address 0x00 (1,000)" in err
    assert "j1939 = true" in err and "source_address = 0x00" in err
    import pandas as pd

    for extra, channel in (("j1939 = true", ""), ("", "source_address = 0")):
        m = write_map(tmp_path, BARE_DBC, extra=extra, channel=channel)
        assert main(["ingest", str(rec), "--signals", str(m), "--out",
                     str(tmp_path / "o.parquet")]) == 0, (extra, channel)
        np.testing.assert_allclose(pd.read_parquet(tmp_path / "o.parquet")["drive_torque"],
                                   pct / 100 * 2300 * 3.52, rtol=0, atol=0.01)  # as above
    capsys.readouterr()


def test_a_lost_ec1_is_named_in_the_error(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    """EC1 mapped directly whose only BAM lost a packet: the error says the TP message of
    that PGN was lost, and why."""
    ms = bam(0.0, 0x00, EC1, ec1_payload(2300), drop=(3,)) + [
        msg(0.01 * i, ext(0xF004, 0, prio=3), bytes(8)) for i in range(50)]
    rec = write(tmp_path / "lost.blf", ms)
    dbc = tmp_path / "j.dbc"
    dbc.write_text(TP_DBC)
    m = tmp_path / "m.toml"
    m.write_text(f'dbc = ["{dbc}"]\n[channels.torque]\nsource = "EC1.EngReferenceTorque"\n'
                 'unit = "N·m"\n', encoding="utf-8")
    assert main(["ingest", str(rec), "--signals", str(m), "--out",
                 str(tmp_path / "o.parquet")]) == 2
    err = capsys.readouterr().err
    assert "1 transport-protocol message(s) of PGN 65251 were lost" in err
    assert "5 of 6 packets (missing 3): not delivered" in err
    # EC1 not mapped: the loss is in the report and its warnings
    m.write_text(f'dbc = ["{dbc}"]\n[channels.speed_in]\nsource = "EEC1.EngSpeed"\n'
                 'unit = "rpm"\n', encoding="utf-8")
    assert main(["ingest", str(rec), "--signals", str(m), "--out",
                 str(tmp_path / "o.parquet")]) == 0
    rep = json.loads((tmp_path / "o.report.json").read_text())
    (p,) = rep["j1939"]["transport"]["problems"]
    assert (p["kind"], p["pgn"], p["delivered"]) == ("missing", EC1, False)
    # said at its last packet (6, the fifth sent, 0.25 s; the table starts at 0 with EEC1)
    assert p["time_s"] == pytest.approx(0.25, abs=1e-6)
    assert any("J1939 transport: 1 message(s) lost (missing)" in w for w in rep["warnings"])
    capsys.readouterr()


def test_single_frame_dm1_without_tp(tmp_path: Path) -> None:
    """DM1 parse on its own: CM = 1 kept, padding and the no-fault slot dropped."""
    from pipelines.recordings.io.can.j1939_dm1 import active_faults

    ms = [msg(0.0, ext(DM1, 0x17, prio=6), dm1_payload(0b11_10_01_00, [(524_287 - 1, 5, 1,
                                                                         126)])),
          msg(1.0, ext(DM1, 0x17, prio=6), dm1_payload(0b00_00_00_01, []))]
    frames, _ = read_frames(write(tmp_path / "dm1.blf", ms))
    (f,) = active_faults([frames])
    assert (f.source_address, f.spn, f.fmi, f.conversion_method, f.occurrence_count) == (
        0x17, 524_286, 5, 1, 126)
    assert f.lamps == {"mil": "not available", "red_stop": "reserved",
                       "amber_warning": "on", "protect": "off"}
    assert not f.active_at_end and f.messages == 1


def test_html_report_shows_the_dm1_faults(tmp_path: Path) -> None:
    """`ptoid report` of a synthetic rig recording with DM1 added: the Ingest section lists
    the faults (sender, SPN, FMI, OC, lamps) and the TP sessions."""
    from pipelines.products.report import make_report

    data = Path(__file__).resolve().parents[2] / "data" / "synthetic"
    base = list(can.BLFReader(str(data / "linear.blf")))
    t0 = base[0].timestamp - T0
    extra = bam(t0 + 1.0, 0x00, DM1, dm1_payload(0b01_00_01_00, [(110, 0, 0, 3),
                                                                  (190, 2, 0, 7)]))
    rec = write(tmp_path / "rig.blf", base + extra)
    smap = tmp_path / "rig.blf.signals.toml"
    smap.write_text((data / "linear.blf.signals.toml").read_text().replace(
        "../dbc/", str(data.parent / "dbc") + "/"))
    res = make_report(rec, smap, tmp_path / "r", driveline=data / "configs" / "linear.toml",
                      model="linear")
    page = (tmp_path / "r" / "report.html").read_text()
    assert "J1939 DM1 active fault codes" in page
    row = ('<td>0x00</td><td class="num">190</td><td class="num">2</td>'
           '<td class="num">7</td><td class="num">0</td>')
    assert row in page and "<td>MIL, amber warning</td>" in page
    assert "1 session(s) (1 BAM, 0 RTS/CTS), 1 message(s) reassembled" in page
    assert [f["spn"] for f in res.ingest.j1939["dm1"]] == [110, 190]
    chromium = Path("/usr/bin/chromium")
    if chromium.exists():  # the page's own layout check (report/html.py SCRIPT) with the table
        import subprocess

        dom = subprocess.run(
            [str(chromium), "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
             f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=5000",
             "--dump-dom", (tmp_path / "r" / "report.html").resolve().as_uri()],
            capture_output=True, text=True, timeout=180, check=False)
        assert 'data-layout="ok"' in dom.stdout, dom.stderr[-2000:]


def test_bare_dbc_multi_packet_message_gets_the_diagnostic(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """EC1 only ever travels by BAM: the hint counts the reassembled messages by sender."""
    rec, _ = engine_log(tmp_path)
    dbc = tmp_path / "bare.dbc"
    dbc.write_text(BARE_DBC)
    m = tmp_path / "m.toml"
    body = ('[channels.torque]\nsource = "EC1.EngReferenceTorque"\nunit = "N·m"\n')
    m.write_text(f'dbc = ["{dbc}"]\n' + body, encoding="utf-8")
    assert main(["ingest", str(rec), "--signals", str(m), "--out",
                 str(tmp_path / "o.parquet")]) == 2
    err = capsys.readouterr().err
    assert "the recording has 2 message(s) of PGN 65251, from source address 0x00 (2)" in err
    assert "j1939 = true" in err
    m.write_text(f'dbc = ["{dbc}"]\nj1939 = true\n' + body, encoding="utf-8")
    assert main(["ingest", str(rec), "--signals", str(m), "--out",
                 str(tmp_path / "o.parquet")]) == 0
    capsys.readouterr()


def test_rts_cts_timers_and_session_ends(tmp_path: Path) -> None:
    """J1939-21 timers of RTS/CTS (T2 after a CTS, T4 after a hold), a BAM superseded by the
    next one, a BAM cut by the end of the recording, a BAM packet twice with other data."""
    p = packets(payload(20, 11))  # 3 packets

    def rts(t: float, sa: int, hold: float | None = None, cts_gap: float = 0.01
            ) -> list[can.Message]:
        out = [cm(t, sa, 0xF9, 16, 20, 0, 3, 3, 0xFEDA)]
        if hold is not None:  # the receiver holds (0 packets), then clears
            out.append(cm(t + 0.01, 0xF9, sa, 17, 0, 1, 0xFF, 0xFF, 0xFEDA))
            t += hold
        out.append(cm(t + 0.01, 0xF9, sa, 17, 3, 1, 0xFF, 0xFF, 0xFEDA))
        t += 0.01 + cts_gap
        out += [msg(t + 0.01 * k, ext(0xEB00, sa, 0xF9), p[k]) for k in range(3)]
        out.append(cm(t + 0.04, 0xF9, sa, 19, 20, 0, 3, 0xFF, 0xFEDA))
        return out

    ms = (rts(0.0, 0x10, cts_gap=1.2)        # 1.2 s < T2 = 1.25 s: delivered
          + rts(3.0, 0x11, cts_gap=1.3)      # > T2: timeout
          + rts(6.0, 0x12, hold=1.0)         # hold 1.0 s < T4 = 1.05 s: delivered
          + rts(9.0, 0x13, hold=1.1)         # > T4: timeout
          + bam(12.0, 0x14, DM1, payload(20, 12), drop=(3,))[:-1]
          + bam(12.4, 0x14, DM1, payload(20, 13))  # supersedes the first (packet 3 not sent)
          + [msg(13.0, ext(0xEB00, 0x15), bytes([2, *range(7)])),
             msg(13.05, ext(0xEB00, 0x15), bytes([2, *range(1, 8)]))]  # orphans
          + bam(14.0, 0x16, DM1, payload(20, 14))[:2]  # the recording ends here
          )
    conflict = bam(13.5, 0x17, DM1, payload(20, 15), dup=(2,))
    conflict[3] = msg(conflict[3].timestamp - T0, conflict[3].arbitration_id,
                      bytes([2]) + b"\x00" * 7)
    frames, _ = read_frames(write(tmp_path / "timers.blf", ms + conflict))
    res = j1939_tp.reassemble(frames)
    by_sa: dict[int, list[str]] = {}
    for pr in res.problems:
        by_sa.setdefault(pr.source_address, []).append(pr.kind)
    assert sorted({int(i) & 0xFF for i in res.messages.arbitration_id}) == [0x10, 0x12, 0x14]
    assert by_sa.get(0x10) is None and by_sa.get(0x12) is None
    assert by_sa[0x11] == ["timeout"] and by_sa[0x13] == ["timeout"]
    t2 = next(pr for pr in res.problems if pr.source_address == 0x11)
    assert "limit 1.25 s" in t2.text and "after 0 of 3 packets" in t2.text
    t4 = next(pr for pr in res.problems if pr.source_address == 0x13)
    assert "limit 1.05 s" in t4.text
    assert by_sa[0x14] == ["superseded"] and by_sa[0x15] == ["orphan"]
    assert by_sa[0x16] == ["cut_by_end"] and by_sa[0x17] == ["conflicting_duplicate"]


@pytest.mark.parametrize(("extra", "channel", "message"), [
    ("", 'unit = "%"', "channels.speed_in.unit: unit '%' (percent of the engine's reference "
                       "torque) is for torque channels"),
    ("", "reference_torque = 2300", "channels.speed_in.reference_torque: reference_torque "
                                    "belongs to a torque channel"),
    ("j1939 = 1", "", "j1939: expected true or false, found 1"),
])
def test_map_keys_are_checked(extra: str, channel: str, message: str) -> None:
    import tomllib

    from pipelines.recordings.signals import signal_map_from_dict
    from sim.errors import ConfigError

    text = f'{extra}\n[channels.speed_in]\nsource = "EEC1.EngSpeed"\n{channel}\n'
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        signal_map_from_dict(tomllib.loads(text), source="m.toml")
    bad = '[channels.drive_torque]\nsource = "E.P"\nunit = "%"\nreference_torque = -1\n'
    with pytest.raises(ConfigError, match="reference_torque: expected a positive finite"):
        signal_map_from_dict(tomllib.loads(bad), source="m.toml")


def test_session_of_split_files_merges_the_j1939_layer(tmp_path: Path) -> None:
    """A logger's two files (cut at 6.1 s, inside the 4-8 s stretch of DM1 BAMs): the
    session's DM1 faults, EC1 and transport counts are the joined recording's."""
    from pipelines.recordings.ingest import ingest
    from pipelines.recordings.session import Session

    rec, _ = engine_log(tmp_path)
    ms = list(can.BLFReader(str(rec)))
    cut = T0 + 6.1
    first = write(tmp_path / "run_000.blf", [m for m in ms if m.timestamp < cut])
    second = write(tmp_path / "run_001.blf", [m for m in ms if m.timestamp >= cut])
    smap = write_map(tmp_path)
    joined = ingest(rec, smap).report.j1939
    split = ingest(Session([second, first]), smap).report.j1939
    key = ("source_address", "spn", "fmi", "occurrence_count", "max_occurrence_count",
           "messages", "active_at_end")
    assert [{k: f[k] for k in key} for f in split["dm1"]] == [
        {k: f[k] for k in key} for f in joined["dm1"]]
    assert len(split["dm1"]) == 2  # SPN 110 in both files, SPN 520000 in both
    for a, b in zip(split["dm1"], joined["dm1"], strict=True):
        assert abs(a["first_s"] - b["first_s"]) < 1e-5 and abs(a["last_s"] - b["last_s"]) < 1e-5
    assert split["reference_torque_Nm"] == joined["reference_torque_Nm"] == {"0x00": [2300.0]}
    for k in ("sessions", "bam", "delivered"):
        assert split["transport"][k] == joined["transport"][k], k


def test_channels_listing_includes_reassembled_messages(tmp_path: Path) -> None:
    """`ptoid channels` (and init-signals, which reads its listing) shows EC1, which only
    travels by the transport protocol, with the count of messages reassembled."""
    from pipelines.cli.channels import contents

    rec, _ = engine_log(tmp_path)
    dbc = write_map(tmp_path).parent / "j.dbc"
    listing = contents(rec, [str(dbc)])
    row = listing[listing["name"] == "EC1.EngReferenceTorque"]
    assert len(row) == 1 and int(row["count"].iloc[0]) == 2
    assert row["source_addresses"].iloc[0] == "0x00"
