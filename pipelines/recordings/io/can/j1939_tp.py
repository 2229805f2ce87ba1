"""SAE J1939-21 transport protocol: multi-packet messages reassembled from a FrameTable.

A parameter group longer than 8 bytes (DM1 with several fault codes, EC1's 39 bytes) travels
as a connection-management frame TP.CM (PGN 60416, 0xEC00) and 7-byte data packets TP.DT
(PGN 60160, 0xEB00):

* **BAM** (broadcast announce, control byte 32) to the global address 0xFF, then the packets
  1..n, no handshake;
* **RTS/CTS** (16/17) point to point: request to send, clear to send (byte 1: packets that may
  follow, byte 2: the next packet number; 0 packets = hold), the packets, and the end-of-
  message acknowledgement (19); connection abort (255, byte 1 the reason) from either side.

Sessions are keyed by (bus, source address, destination address); the PGN they carry is in
the TP.CM frame. A TP.DT belongs to the latest BAM/RTS of its (bus, SA, DA) at or before it:
packets are matched to sessions by one sort of all TP frames (no Python per packet); the
checks run per session (vectorised inside).

Timeouts (J1939-21 5.10.2.4), seconds: Tr 0.2 response, Th 0.5 hold, T1 0.75 (between
packets, and from a BAM to its first packet), T2 1.25 (from a CTS to its first packet), T3
1.25 (from the last packet of a block or an RTS to the CTS/acknowledgement), T4 1.05 (from a
CTS hold to the next CTS). A BAM sender keeps its packets 50-200 ms apart; a gap above T1 is
a timeout (the receiver drops the message), a gap of 200 ms to T1 is reported (``slow``) and
the message kept. Gaps below 50 ms are not reported (many ECUs send BAM packets 10 ms apart,
and ISO 11783-3 receivers accept them).

What is reported (:class:`TpProblem`, never patched silently): aborts (with the reason;
after the last packet the message is kept, the data being the sender's),
timeouts, missing packets, packets out of order (the message is still put together by the
sequence numbers, which are unambiguous: ``delivered`` True), duplicate packets (identical
copies kept once; different copies in a BAM drop the message; in RTS/CTS the later copy wins,
a CTS may ask for packets again), packets with a sequence number beyond the announced count,
packets too short for their bytes, a session replaced by a new BAM/RTS before it completed,
an RTS/CTS transfer without its acknowledgement (delivered), a session cut by the end of the
recording, an announcement whose size and packet count disagree (9-1785 bytes, n = ⌈size/7⌉),
and TP frames that belong to no session.

A reassembled message is a frame: the time of the last packet used, the carried PGN's
identifier with the sender's source address kept (priority 6, the J1939 default of the
information PGNs that travel this way; PDU1 PGNs carry the session's destination in PS),
``dlc`` = the announced size (uint16: up to 1785 bytes) and the payload matrix as wide as the
longest message. It decodes through the DBC like any frame
(:class:`~pipelines.recordings.io.can.dbc.CanDecoder`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pipelines.recordings.io.can import j1939
from pipelines.recordings.io.frames import FrameTable

TP_CM = 0xEC00
TP_DT = 0xEB00
RTS, CTS, EOMA, BAM, ABORT = 16, 17, 19, 32, 255

#: J1939-21 timeouts, ns
TR, TH, T1, T2, T3, T4 = (int(x * 1e9) for x in (0.2, 0.5, 0.75, 1.25, 1.25, 1.05))
#: the slowest BAM packet spacing a sender may use, ns
BAM_MAX_GAP = 200_000_000
#: the largest multi-packet message, bytes (255 packets of 7)
MAX_SIZE = 1785
#: priority of a reassembled message's identifier
MESSAGE_PRIORITY = 6

#: J1939-21 connection-abort reasons (byte 1 of an abort)
ABORT_REASONS = {
    1: "already in one or more sessions", 2: "resources needed elsewhere",
    3: "timeout", 4: "CTS received while a transfer was in progress",
    5: "maximum retransmit request limit reached", 6: "unexpected data transfer packet",
    7: "bad sequence number", 8: "duplicate sequence number",
    9: "message size over 1785 bytes", 250: "other", 254: "other",
}

#: event kinds inside a session
_OPEN, _DT, _CTS, _EOMA, _ABORT = 0, 1, 2, 3, 4


@dataclass(frozen=True)
class TpProblem:
    """One thing that went wrong (or was unusual) in a transport-protocol session.

    Attributes
    ----------
    kind : str
        ``abort``, ``timeout``, ``missing``, ``out_of_order``, ``duplicate``,
        ``conflicting_duplicate``, ``retransmitted``, ``bad_sequence``, ``short_packet``,
        ``superseded``, ``no_ack``, ``cut_by_end``, ``bad_announcement``, ``slow``,
        ``orphan`` (TP frames outside any session).
    bus : str
        Bus name.
    source_address, destination : int
        The session's sender and receiver (0xFF: BAM).
    pgn : int or None
        The PGN carried (None for orphan data packets).
    time_ns : int
        When it happened (recording clock, ns).
    text : str
        One line saying what, where, and what became of the message.
    delivered : bool
        Whether the message was still reassembled.
    """

    kind: str
    bus: str
    source_address: int
    destination: int
    pgn: int | None
    time_ns: int
    text: str
    delivered: bool = False

    def to_dict(self, t0_ns: int = 0) -> dict[str, Any]:
        """JSON-ready form (``time_s`` from ``t0_ns``)."""
        return {"kind": self.kind, "bus": self.bus,
                "source_address": self.source_address, "destination": self.destination,
                "pgn": self.pgn, "time_ns": self.time_ns,
                "time_s": (self.time_ns - t0_ns) / 1e9, "text": self.text,
                "delivered": self.delivered}


@dataclass
class TpResult:
    """The reassembled messages and what the sessions showed.

    Attributes
    ----------
    messages : FrameTable
        One frame per delivered message (see the module docstring), in time order.
    problems : list of TpProblem
        In time order.
    sessions : int
        BAM and RTS announcements seen.
    bam, rts : int
        Of which BAM / RTS.
    """

    messages: FrameTable
    problems: list[TpProblem] = field(default_factory=list)
    sessions: int = 0
    bam: int = 0
    rts: int = 0

    def to_dict(self, limit: int = 100, t0_ns: int = 0) -> dict[str, Any]:
        """JSON-ready summary (the first ``limit`` problems; ``time_s`` from ``t0_ns``)."""
        return {"sessions": self.sessions, "bam": self.bam, "rts_cts": self.rts,
                "delivered": len(self.messages), "problem_count": len(self.problems),
                "problems": [p.to_dict(t0_ns) for p in self.problems[:limit]]}


def _at(ns: int | np.integer[Any]) -> str:
    """A time of the recording, from its first frame."""
    return f"{int(ns) / 1e9:.3f} s"


def _fmt_pgn(pgn: int) -> str:
    return f"PGN {pgn} (0x{pgn:04X})"


@dataclass
class _Session:
    """One announced session and its events (time order)."""

    bus: str
    sa: int
    da: int
    pgn: int
    size: int
    packets: int
    mode: int            # BAM or RTS
    t_open: int
    kind: np.ndarray     # event kinds (_OPEN first)
    t: np.ndarray        # event times, ns
    rows: np.ndarray     # frame rows of the events
    seq: np.ndarray      # DT: sequence number; CTS: next packet number
    count: np.ndarray    # CTS: packets allowed; abort: reason; else 0
    carried: np.ndarray  # PGN carried by control frames (-1 for DT)
    next_open: int | None  # time of the next announcement of the same key, ns


def reassemble(frames: FrameTable) -> TpResult:
    """Reassemble the J1939 transport-protocol messages of a recording.

    Parameters
    ----------
    frames : FrameTable
        The recording's frames (any mix; only extended TP.CM/TP.DT data frames are read).

    Returns
    -------
    TpResult
        The delivered messages as frames and the problems (see the module docstring).
    """
    n = len(frames)
    empty = _no_messages(frames)
    if n == 0:
        return TpResult(empty)
    ids = np.asarray(frames.arbitration_id, np.uint32)
    ok = (np.asarray(frames.is_extended, bool) & ~np.asarray(frames.is_remote, bool)
          & ~np.asarray(frames.is_error, bool))
    pf = (ids >> np.uint32(16)) & np.uint32(0x3FF)   # EDP, DP and PF: 0xEC / 0xEB on page 0
    cm_rows = np.flatnonzero(ok & (pf == (TP_CM >> 8)))
    dt_rows = np.flatnonzero(ok & (pf == (TP_DT >> 8)))
    if cm_rows.size == 0 and dt_rows.size == 0:
        return TpResult(empty)
    names = list(frames.channels) + [str(i) for i in range(len(frames.channels),
                                                           int(frames.channel.max()) + 1)]
    problems: list[TpProblem] = []
    end_of_record = int(np.max(frames.timestamp))
    t0 = int(np.min(frames.timestamp))  # problems say times from the first frame

    # ------------------------------------------------------------ control frames (vectorised)
    cdlc = frames.dlc[cm_rows].astype(np.int64)
    short_cm = cdlc < 8
    for r in cm_rows[short_cm][:20].tolist():
        problems.append(TpProblem(
            "bad_announcement", names[frames.channel[r]], int(ids[r] & 0xFF),
            int((ids[r] >> 8) & 0xFF), None, int(frames.timestamp[r]),
            f"TP.CM frame 0x{int(ids[r]):08X} at {_at(frames.timestamp[r] - t0)} has "
            f"{int(frames.dlc[r])} byte(s), 8 expected: ignored"))
    cm_rows = cm_rows[~short_cm]
    cd = frames.data[cm_rows, :8].astype(np.int64)
    ctrl = cd[:, 0]
    csa = (ids[cm_rows] & 0xFF).astype(np.int64)
    cda = ((ids[cm_rows] >> 8) & 0xFF).astype(np.int64)
    cbus = frames.channel[cm_rows].astype(np.int64)
    ct = frames.timestamp[cm_rows].astype(np.int64)
    carried = cd[:, 5] | (cd[:, 6] << 8) | ((cd[:, 7] & 0x03) << 16)
    is_open = (ctrl == BAM) | (ctrl == RTS)
    is_back = (ctrl == CTS) | (ctrl == EOMA)       # from the receiver: key reversed
    is_abort = ctrl == ABORT
    # session key: bus, originator SA, receiver DA
    key_cm = np.where(is_back, (cbus << 16) | (cda << 8) | csa, (cbus << 16) | (csa << 8) | cda)
    # an abort may come from either side: a second event with the key reversed
    key_ab = (cbus << 16) | (cda << 8) | csa
    dsa = (ids[dt_rows] & 0xFF).astype(np.int64)
    dda = ((ids[dt_rows] >> 8) & 0xFF).astype(np.int64)
    dbus = frames.channel[dt_rows].astype(np.int64)
    key_dt = (dbus << 16) | (dsa << 8) | dda

    used = is_open | is_back | is_abort
    ev_key = np.concatenate([key_cm[used], key_ab[is_abort], key_dt])
    ev_t = np.concatenate([ct[used], ct[is_abort], frames.timestamp[dt_rows].astype(np.int64)])
    ev_row = np.concatenate([cm_rows[used], cm_rows[is_abort], dt_rows])
    kind_cm = np.select([ctrl == CTS, ctrl == EOMA, is_abort], [_CTS, _EOMA, _ABORT], _OPEN)
    ev_kind = np.concatenate([kind_cm[used], np.full(int(is_abort.sum()), _ABORT),
                              np.full(dt_rows.size, _DT)])
    ev_carried = np.concatenate([carried[used], carried[is_abort], np.full(dt_rows.size, -1)])
    ev_b1 = np.concatenate([cd[used, 1], cd[is_abort, 1], np.zeros(dt_rows.size, np.int64)])
    ev_b2 = np.concatenate([cd[used, 2], cd[is_abort, 2],  # DT: the sequence number
                            frames.data[dt_rows, 0].astype(np.int64)])
    ev_mirror = np.concatenate([np.zeros(int(used.sum()), bool), np.ones(int(is_abort.sum()),
                                                                          bool),
                                np.zeros(dt_rows.size, bool)])
    other = int((~used).sum())
    if other:
        r = int(cm_rows[~used][0])
        problems.append(TpProblem(
            "bad_announcement", names[frames.channel[r]], int(ids[r] & 0xFF),
            int((ids[r] >> 8) & 0xFF), None, int(frames.timestamp[r]),
            f"{other} TP.CM frame(s) with an unknown control byte (first {int(frames.data[r, 0])} "
            f"at {_at(frames.timestamp[r] - t0)}): ignored"))

    # ------------------------------------------------------------ events → sessions (one sort)
    order = np.lexsort((ev_row, ev_t, ev_key))
    ev_key, ev_t, ev_row, ev_kind = ev_key[order], ev_t[order], ev_row[order], ev_kind[order]
    ev_carried, ev_b1, ev_b2 = ev_carried[order], ev_b1[order], ev_b2[order]
    ev_mirror = ev_mirror[order]
    opener = ev_kind == _OPEN
    num = np.cumsum(opener) - 1                     # latest announcement so far (global)
    open_pos = np.flatnonzero(opener)
    sid = np.full(ev_key.size, -1, np.int64)
    has = num >= 0
    same = np.zeros(ev_key.size, bool)
    same[has] = ev_key[open_pos[num[has]]] == ev_key[has]
    sid[same] = num[same]
    # control frames of another PGN are not that session's (an abort's reversed copy
    # landing on the other direction's session, a late CTS)
    mism = (ev_kind != _DT) & (ev_kind != _OPEN) & (sid >= 0)
    mism[mism] = ev_carried[mism] != ev_carried[open_pos[sid[mism]]]
    sid[mism] = -1
    # orphans: TP frames of no session; an abort counts once, and not when either of its two
    # copies found its session
    lost = sid < 0
    if lost.any():
        ab = ev_kind == _ABORT
        found = np.isin(ev_row, ev_row[ab & ~lost]) & ab
        _orphans(problems, lost & ~(ab & ev_mirror) & ~found, ev_key, ev_t, ev_kind,
                 ev_carried, names, t0)

    # per-session columns (one entry per announcement)
    n_s = open_pos.size
    s_key = ev_key[open_pos]
    s_row = ev_row[open_pos]
    s_head = frames.data[s_row, :4].astype(np.int64)
    s_mode, s_size, s_pk = s_head[:, 0], s_head[:, 1] | (s_head[:, 2] << 8), s_head[:, 3]
    s_pgn, s_t = ev_carried[open_pos], ev_t[open_pos]
    fast = _clean_bams(sid, ev_kind, ev_t, ev_b2, ev_row, frames, n_s, s_key, s_mode, s_size,
                       s_pk)
    # packets of the clean BAMs: in sequence order already
    on = sid >= 0
    take = on & (ev_kind == _DT) & fast[np.where(on, sid, 0)]
    pk_sess, pk_rows, pk_seq = sid[take], ev_row[take], ev_b2[take]
    done = np.zeros(n_s, np.int64)
    np.maximum.at(done, pk_sess, ev_t[take])
    msg_sess = [np.flatnonzero(fast)]
    msg_t = [done[fast]]
    parts_sess, parts_rows, parts_seq = [pk_sess], [pk_rows], [pk_seq]
    stops = np.append(open_pos[1:], ev_key.size)
    for i in np.flatnonzero(~fast).tolist():  # the others, one by one
        a, b = int(open_pos[i]), int(stops[i])
        k = int(s_key[i])
        sel = slice(a, b)
        keep = sid[sel] == i
        nxt = int(ev_t[b]) if b < ev_key.size and int(ev_key[b]) == k else None
        sess = _Session(
            names[k >> 16], (k >> 8) & 0xFF, k & 0xFF, int(s_pgn[i]), int(s_size[i]),
            int(s_pk[i]), int(s_mode[i]), int(s_t[i]), ev_kind[sel][keep], ev_t[sel][keep],
            ev_row[sel][keep], ev_b2[sel][keep], ev_b1[sel][keep], ev_carried[sel][keep], nxt)
        got = _check_session(sess, frames, problems, end_of_record, t0)
        if got is not None:
            rows_used, seq_used, t_done = got
            parts_sess.append(np.full(rows_used.size, i, np.int64))
            parts_rows.append(rows_used)
            parts_seq.append(seq_used)
            msg_sess.append(np.array([i]))
            msg_t.append(np.array([t_done], np.int64))
    problems.sort(key=lambda p: p.time_ns)
    ms = np.concatenate(msg_sess)
    messages = _assemble(frames, ms, np.concatenate(msg_t), s_key[ms], s_pgn[ms], s_size[ms],
                         np.concatenate(parts_sess), np.concatenate(parts_rows),
                         np.concatenate(parts_seq))
    return TpResult(messages, problems, n_s, int(np.count_nonzero(s_mode == BAM)),
                    int(np.count_nonzero(s_mode == RTS)))


def _clean_bams(sid: np.ndarray, kind: np.ndarray, t: np.ndarray, seq: np.ndarray,
                rows: np.ndarray, frames: FrameTable, n_s: int, key: np.ndarray,
                mode: np.ndarray, size: np.ndarray, packets: np.ndarray) -> np.ndarray:
    """Which sessions are BAMs to 0xFF with a valid announcement whose events are exactly
    the packets 1..n in order, each long enough, at most 200 ms apart: they need no
    per-session check (vectorised over all sessions; everything else goes one by one)."""
    on = np.flatnonzero(sid >= 0)
    ks, kk, kt, kq = sid[on], kind[on], t[on], seq[on]
    first = np.flatnonzero(kk == _OPEN)           # compacted: sessions are contiguous
    count = np.diff(np.append(first, on.size))
    rank = np.arange(on.size) - np.repeat(first, count)
    ok = ((mode == BAM) & ((key & 0xFF) == 0xFF) & (size >= 9) & (size <= MAX_SIZE)
          & (packets == -(-size // 7)) & (count == packets + 1))
    pos = rank > 0
    bad = pos & ((kk != _DT) | (kq != rank))
    gap = np.zeros(on.size, np.int64)
    gap[1:] = np.diff(kt)
    bad |= pos & (gap > BAM_MAX_GAP)
    need = np.minimum(7, size[ks] - (rank - 1) * 7) + 1
    bad |= pos & (frames.dlc[rows[on]].astype(np.int64) < need)
    ok &= np.bincount(ks[bad], minlength=n_s) == 0
    return ok


def _orphans(problems: list[TpProblem], rep: np.ndarray, key: np.ndarray, t: np.ndarray,
             kind: np.ndarray, carried: np.ndarray, names: list[str], t0: int) -> None:
    """One problem per (key, kind) of TP frames that belong to no session."""
    idx = np.flatnonzero(rep)
    label = {_DT: "TP.DT packet(s)", _CTS: "CTS frame(s)", _EOMA: "end-of-message ack(s)",
             _ABORT: "abort(s)"}
    pairs = key[idx] * 8 + kind[idx]
    uniq, first, counts = np.unique(pairs, return_index=True, return_counts=True)
    for u, f, c in zip(uniq.tolist(), first.tolist(), counts.tolist(), strict=True):
        k, kd = u // 8, u % 8
        j = idx[f]
        pgn = None if kd == _DT else int(carried[j])
        sa, da = (k >> 8) & 0xFF, k & 0xFF
        problems.append(TpProblem(
            "orphan", names[k >> 16], sa, da, pgn, int(t[j]),
            f"{c} {label[kd]} from 0x{sa:02X} to 0x{da:02X}"
            + (f" ({_fmt_pgn(pgn)})" if pgn is not None else "")
            + f" outside any BAM/RTS session, first at {_at(t[j] - t0)}: not used"))


def _check_session(s: _Session, frames: FrameTable, problems: list[TpProblem],
                   end_of_record: int, t0: int) -> tuple[np.ndarray, np.ndarray, int] | None:
    """The rows and sequence numbers of the packets that make the message, and its time;
    None when the message cannot be delivered. Problems are appended."""
    mode = "BAM" if s.mode == BAM else "RTS/CTS"
    where = (f"{mode} {_fmt_pgn(s.pgn)} from 0x{s.sa:02X} to 0x{s.da:02X} on bus {s.bus} "
             f"announced at {_at(s.t_open - t0)}")

    def report(kind: str, text: str, at: int, delivered: bool = False) -> None:
        problems.append(TpProblem(kind, s.bus, s.sa, s.da, s.pgn, at, f"{where}: {text}",
                                  delivered))

    if not (9 <= s.size <= MAX_SIZE) or s.packets != -(-s.size // 7):
        report("bad_announcement", f"announces {s.size} bytes in {s.packets} packets "
               f"(9-{MAX_SIZE} bytes in ceil(size/7) packets expected): not reassembled",
               s.t_open)
        return None
    if s.mode == BAM and s.da != 0xFF:
        report("bad_announcement", "a BAM to a single destination (0xFF expected); "
               "reassembled as announced", s.t_open, True)
    kind, t = s.kind, s.t
    is_dt = kind == _DT

    def seen_before(j: int) -> int:
        q = s.seq[:j][is_dt[:j]]
        return int(np.unique(q[(q >= 1) & (q <= s.packets)]).size)

    aborts = np.flatnonzero(kind == _ABORT)
    if aborts.size:
        j = int(aborts[0])
        reason = int(s.count[j])
        sender = int(frames.arbitration_id[s.rows[j]]) & 0xFF
        what = (f"aborted by 0x{sender:02X} at {_at(t[j] - t0)} (reason {reason}: "
                f"{ABORT_REASONS.get(reason, 'reserved')}) after {seen_before(j)} of "
                f"{s.packets} packets")
        if seen_before(j) < s.packets:
            report("abort", f"{what}: not delivered", int(t[j]))
            return None
        # every packet was on the bus before the abort: the data is the sender's
        report("abort", f"{what}, the data complete: delivered", int(t[j]), True)
        s = dataclasses.replace(s, kind=kind[:j], t=t[:j], rows=s.rows[:j], seq=s.seq[:j],
                                count=s.count[:j], carried=s.carried[:j])
        kind, t = s.kind, s.t
        is_dt = kind == _DT
    # time limits between consecutive events of the session (J1939-21)
    prev, cur = kind[:-1], kind[1:]
    gap = np.diff(t)
    if s.mode == BAM:
        limit = np.full(gap.size, T1)
    else:
        hold = (prev == _CTS) & (s.count[:-1] == 0)
        limit = np.select([(prev == _CTS) & (cur == _DT), hold & (cur == _CTS), cur == _DT],
                          [T2, T4, T1], T3)
    over = np.flatnonzero(gap > limit)
    if over.size:
        j = int(over[0])
        seen = seen_before(j + 1)
        if seen < s.packets:
            report("timeout", f"{gap[j] / 1e9:.3f} s without a frame after {_at(t[j] - t0)} "
                   f"(limit {limit[j] / 1e9:g} s) after {seen} of {s.packets} packets: "
                   "not delivered", int(t[j]) + int(limit[j]))
            return None
    if s.mode == BAM:
        slow = np.flatnonzero((gap > BAM_MAX_GAP) & (gap <= T1))
        if slow.size:
            j = int(slow[0])
            report("slow", f"{slow.size} packet gap(s) above 0.2 s (first {gap[j] / 1e9:.3f} s "
                   f"at {_at(t[j] - t0)}; a BAM sender keeps 50-200 ms, receivers wait "
                   "0.75 s): delivered", int(t[j]), True)
    dt = np.flatnonzero(is_dt)
    rows, seq, td = s.rows[dt], s.seq[dt], t[dt]
    bad = (seq < 1) | (seq > s.packets)
    if bad.any():
        j = int(np.flatnonzero(bad)[0])
        report("bad_sequence", f"{int(bad.sum())} packet(s) with a sequence number outside "
               f"1-{s.packets} (first {seq[j]} at {_at(td[j] - t0)}): ignored", int(td[j]),
               True)
        rows, seq, td = rows[~bad], seq[~bad], td[~bad]
    # completion: the first moment every sequence number has been seen
    first = np.zeros(seq.size, bool)
    first[np.unique(seq, return_index=True)[1]] = True
    done = np.flatnonzero(np.cumsum(first) == s.packets)[:1]
    if done.size == 0:
        _incomplete(s, seq, td, end_of_record, t0, report)
        return None
    c = int(done[0])
    extra = np.arange(seq.size) > c
    if s.mode == RTS:  # a CTS whose next-packet number was sent already asks for it again
        cts = np.flatnonzero(kind == _CTS)
        block = np.searchsorted(t[cts], td, side="right") - 1
        asked = (block >= 0) & (seq >= s.seq[cts][np.maximum(block, 0)])
        extra &= ~asked
    if extra.any():
        j = int(np.flatnonzero(extra)[0])
        report("duplicate", f"{int(extra.sum())} packet(s) after the message was complete "
               f"(first, seq {seq[j]}, at {_at(td[j] - t0)}): ignored", int(td[j]), True)
        rows, seq, td, first = rows[~extra], seq[~extra], td[~extra], first[~extra]
    uniq, cnt = np.unique(seq, return_counts=True)
    if (cnt > 1).any():
        dups = uniq[cnt > 1]
        shown = ", ".join(map(str, dups[:12].tolist()))
        at = int(td[~first & np.isin(seq, dups)][0])
        payload = frames.data[rows, 1:8]
        differ = [q for q in dups.tolist()
                  if (payload[seq == q] != payload[seq == q][0]).any()]
        if s.mode == RTS:
            report("retransmitted", f"packet(s) {shown} sent more than once (a CTS may ask "
                   "again): the last copy used", at, True)
        elif differ:
            report("conflicting_duplicate", f"packet(s) {', '.join(map(str, differ[:12]))} "
                   "received twice with different data: not delivered", at)
            return None
        else:
            report("duplicate", f"packet(s) {shown} received twice with the same data: kept "
                   "once", at, True)
    fs, ft = seq[first], td[first]
    ooo = np.flatnonzero(np.diff(fs) < 0)
    if ooo.size:
        j = int(ooo[0]) + 1
        report("out_of_order", f"{ooo.size} packet(s) out of order (first: packet {fs[j]} at "
               f"{_at(ft[j] - t0)} after packet {fs[j - 1]}); put in place by their sequence "
               "numbers: delivered", int(ft[j]), True)
    pick = _pick(seq, last=s.mode == RTS)
    rows_p, seq_p = rows[pick], seq[pick]
    need = np.minimum(7, s.size - (seq_p - 1) * 7)
    have = frames.dlc[rows_p].astype(np.int64) - 1
    short = have < need
    if short.any():
        j = int(np.flatnonzero(short)[0])
        report("short_packet", f"packet {seq_p[j]} has {have[j] + 1} byte(s), {need[j] + 1} "
               "needed: not delivered", int(frames.timestamp[rows_p[j]]))
        return None
    t_done = int(td[pick].max())
    if s.mode == RTS and not (kind == _EOMA).any():
        report("no_ack", "no end-of-message acknowledgement from the receiver; the data is "
               "complete: delivered", t_done, True)
    return rows_p, seq_p, t_done


def _incomplete(s: _Session, seq: np.ndarray, td: np.ndarray, end_of_record: int, t0: int,
                report: Any) -> None:
    """Say why a session ended without all its packets."""
    have = sorted(set(seq.tolist()))
    missing = sorted(set(range(1, s.packets + 1)) - set(have))
    shown = ", ".join(map(str, missing[:12])) + (" ..." if len(missing) > 12 else "")
    last = int(td.max()) if td.size else s.t_open
    stop = s.next_open if s.next_open is not None else end_of_record
    got = f"{len(have)} of {s.packets} packets (missing {shown})"
    if have and have[-1] == s.packets:  # the sender got to the end: packets were lost
        report("missing", f"{got}: not delivered", last)
    elif stop - last > T1:
        report("timeout", f"no packet for {(stop - last) / 1e9:.3f} s after "
               f"{_at(last - t0)} (limit 0.75 s) after {got}: not delivered", last + T1)
    elif s.next_open is not None:
        report("superseded", f"a new announcement at {_at(s.next_open - t0)} after {got}: "
               "not delivered", s.next_open)
    else:
        report("cut_by_end", f"the recording ends after {got}: not delivered", end_of_record)


def _pick(seq: np.ndarray, last: bool) -> np.ndarray:
    """Index of the first (or last) copy of each sequence number, in sequence order."""
    if last:
        rev = seq[::-1]
        _, idx = np.unique(rev, return_index=True)
        return seq.size - 1 - idx
    _, idx = np.unique(seq, return_index=True)
    return idx


def _no_messages(frames: FrameTable) -> FrameTable:
    """An empty message table of the recording (dlc uint16 as for messages)."""
    out = FrameTable.empty(8, frames.source)
    out.channels = frames.channels
    out.absolute = frames.absolute
    out.dlc = out.dlc.astype(np.uint16)
    return out


def _assemble(frames: FrameTable, sess: np.ndarray, t: np.ndarray, key: np.ndarray,
              pgn: np.ndarray, size: np.ndarray, pk_sess: np.ndarray, pk_rows: np.ndarray,
              pk_seq: np.ndarray) -> FrameTable:
    """The delivered messages as a FrameTable, the payload put together in one scatter.

    ``sess``, ``t``, ``key``, ``pgn``, ``size``: per message (its session number, time,
    bus/SA/DA key, PGN, announced size); ``pk_*``: per packet used (session number, frame
    row, sequence number)."""
    m = sess.size
    if m == 0:
        return _no_messages(frames)
    width = max(8, int(size.max()))
    slot = np.full(int(sess.max()) + 1, -1, np.int64)
    slot[sess] = np.arange(m)
    # each packet's 7 bytes in place (7 columns of spare room for the last packet's
    # padding), then the padding past each message's size cleared
    full = np.zeros((m, 7 * (-(-width // 7)) + 7), np.uint8)
    start = slot[pk_sess] * full.shape[1] + (pk_seq - 1) * 7
    full.reshape(-1)[start[:, None] + np.arange(7)] = frames.data[pk_rows, 1:8]
    data = full[:, :width]
    data[np.arange(width)[None, :] >= size[:, None]] = 0
    order = np.argsort(t, kind="stable")
    sa, da = (key >> 8) & 0xFF, key & 0xFF
    pf = (pgn >> 8) & 0xFF
    ps = np.where(pf >= j1939.PDU2_FIRST_PF, pgn & 0xFF, da)
    ids = ((MESSAGE_PRIORITY << 26) | ((pgn & 0x3FF00) << 8) | (ps << 8) | sa).astype(np.uint32)
    z = np.zeros(m, bool)
    return FrameTable(t[order], (key >> 16).astype(np.int16)[order], ids[order],
                      np.ones(m, bool), z, z.copy(), z.copy(), size.astype(np.uint16)[order],
                      data[order], frames.channels, frames.absolute, frames.source)
