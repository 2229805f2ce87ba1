"""A CAN recording's J1939 side: transport-protocol messages decoded with the single frames,
DM1 fault codes, and EC1's engine reference torque.

:func:`decode_j1939` decodes the mapped sources from the frames *and* from the reassembled
multi-packet messages (:mod:`~pipelines.recordings.io.can.j1939_tp`), so that a DBC message
longer than 8 bytes (EC1, DM1, software identification...) decodes like any other. The
:class:`J1939Info` it returns carries the session problems, the active DM1 faults
(:mod:`~pipelines.recordings.io.can.j1939_dm1`) and the reference torques of EC1
(PGN 65251, SPN 544, bytes 20-21, 1 N·m/bit), read from the message layout of J1939-71,
not from the DBC, which need not define EC1.

A torque mapped in unit ``%`` (EEC1 actual engine percent torque, SPN 513) is the engine's
indicated torque as a share of that reference: :func:`reference_torque_for` finds the value
for the channel (the map's ``reference_torque`` wins; otherwise the EC1 of the same sender
as the percent torque), or says in one line why there is none.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from pipelines.recordings.io.can.j1939_dm1 import ActiveFault, active_faults
from pipelines.recordings.io.can.j1939_tp import TpResult, reassemble
from pipelines.recordings.io.frames import FrameTable, SignalSeries
from sim.errors import ConfigError

if TYPE_CHECKING:
    from pipelines.recordings.io.can.dbc import CanDecoder
    from pipelines.recordings.signals import ChannelSpec

EC1_PGN = 0xFEE3
#: SPN 544 Engine Reference Torque: bytes 20-21 (1-based), 1 N·m/bit, up to 0xFAFF valid
EC1_REFERENCE_BYTE = 19


@dataclass
class J1939Info:
    """What the J1939 layer of a recording showed.

    Attributes
    ----------
    tp : TpResult
        Transport-protocol messages and problems.
    faults : list of ActiveFault
        DM1 active fault codes.
    reference_torques : dict of int to list of float
        Valid EC1 reference torques (N·m), distinct values per source address, in order of
        appearance.
    """

    tp: TpResult
    faults: list[ActiveFault] = field(default_factory=list)
    reference_torques: dict[int, list[float]] = field(default_factory=dict)

    def to_dict(self, t0_ns: int = 0) -> dict[str, Any]:
        """JSON-ready form (times in s from ``t0_ns``)."""
        return {"transport": self.tp.to_dict(t0_ns=t0_ns),
                "dm1": [f.to_dict(t0_ns) for f in self.faults],
                "reference_torque_Nm": {f"0x{sa:02X}": v
                                        for sa, v in self.reference_torques.items()}}

    def __bool__(self) -> bool:
        return bool(self.tp.sessions or self.tp.problems or self.faults
                    or self.reference_torques)


def merge_info(infos: Sequence[J1939Info | None]) -> J1939Info | None:
    """The J1939 layer of split files read as one recording (times stay on the recording's
    clock): transport messages and problems in time order, session counts summed; a DM1 code
    of the same sender, bus, SPN and FMI in several files is one fault (first and last time
    over all, messages summed, the highest occurrence count, the last file's count, lamps
    and whether it is active at the end); EC1 values per sender in order of appearance. A
    transport session cut by a file boundary stays reported as a problem of its file."""
    got = [i for i in infos if i]
    if not got:
        return None
    if len(got) == 1:
        return got[0]
    # the files come in time order, each file's messages in time order
    tp = TpResult(FrameTable.concat([i.tp.messages for i in got]),
                  sorted((p for i in got for p in i.tp.problems), key=lambda p: p.time_ns),
                  sum(i.tp.sessions for i in got), sum(i.tp.bam for i in got),
                  sum(i.tp.rts for i in got))
    faults: dict[tuple[str, int, int, int], ActiveFault] = {}
    for i in got:
        for f in i.faults:
            key = (f.bus, f.source_address, f.spn, f.fmi)
            old = faults.get(key)
            if old is None:
                faults[key] = dataclasses.replace(f)
                continue
            late = f if old.last_ns <= f.last_ns else old
            faults[key] = dataclasses.replace(
                late, first_ns=min(old.first_ns, f.first_ns), messages=old.messages + f.messages,
                max_occurrence_count=max(old.max_occurrence_count, f.max_occurrence_count))
    refs: dict[int, list[float]] = {}
    for i in got:
        for sa, vals in i.reference_torques.items():
            refs.setdefault(sa, [])
            refs[sa] += [v for v in vals if v not in refs[sa]]
    return J1939Info(tp, sorted(faults.values(), key=lambda f: f.first_ns), refs)


def engine_reference_torques(parts: Sequence[FrameTable]) -> dict[int, list[float]]:
    """EC1 reference torques (N·m) per source address, from frames long enough to hold
    SPN 544 (the reassembled EC1 messages); "not available"/error values left out."""
    out: dict[int, list[float]] = {}
    for f in parts:
        if len(f) == 0 or f.data.shape[1] < EC1_REFERENCE_BYTE + 2:
            continue
        ids = np.asarray(f.arbitration_id, np.uint32)
        rows = np.flatnonzero(np.asarray(f.is_extended, bool) & ~np.asarray(f.is_remote, bool)
                              & ~np.asarray(f.is_error, bool)
                              & (((ids >> np.uint32(8)) & np.uint32(0x3FFFF)) == EC1_PGN)
                              & (f.dlc >= EC1_REFERENCE_BYTE + 2))
        if rows.size == 0:
            continue
        d = f.data[rows].astype(np.int64)
        raw = d[:, EC1_REFERENCE_BYTE] | (d[:, EC1_REFERENCE_BYTE + 1] << 8)
        pair = ((ids[rows] & 0xFF).astype(np.int64) << 16) | raw
        pair = pair[raw <= 0xFAFF]
        uniq, first = np.unique(pair, return_index=True)
        for p in uniq[np.argsort(first)].tolist():  # distinct (sender, value): a handful
            seen = out.setdefault(p >> 16, [])
            if float(p & 0xFFFF) not in seen:
                seen.append(float(p & 0xFFFF))
    return out


def decode_j1939(dec: CanDecoder, frames: FrameTable, names: Sequence[str]
                 ) -> tuple[dict[str, SignalSeries], J1939Info]:
    """Decode ``names`` from the frames and the reassembled multi-packet messages.

    Returns
    -------
    series : dict of str to SignalSeries
        As :meth:`CanDecoder.decode`; a source found in both (a PGN sent as a single frame
        and by BAM) has both, in time order.
    info : J1939Info
    """
    series = dec.decode(frames, names)
    tp = reassemble(frames)
    if len(tp.messages):
        more = dec.decode(tp.messages, names)
        for name, s in more.items():
            if len(s):
                series[name] = _merge(series[name], s)
    parts = [frames, tp.messages]
    return series, J1939Info(tp, active_faults(parts), engine_reference_torques(parts))


def _merge(a: SignalSeries, b: SignalSeries) -> SignalSeries:
    if len(a) == 0:
        return b
    t = np.concatenate([a.time, b.time])
    order = np.argsort(t, kind="stable")

    def cat(x: np.ndarray | None, y: np.ndarray | None, n: int, m: int,
            dtype: Any) -> np.ndarray | None:
        if x is None and y is None:
            return None
        x = np.zeros(n, dtype) if x is None else x
        y = np.zeros(m, dtype) if y is None else y
        return np.concatenate([x, y])[order]

    return SignalSeries(a.name, t[order], np.concatenate([a.value, b.value])[order], a.unit,
                        cat(a.flag, b.flag, len(a), len(b), np.uint8),
                        cat(a.source_address, b.source_address, len(a), len(b), np.uint8),
                        a.is_state, a.choices)


def reference_torque_for(ch: ChannelSpec, senders: list[int], info: J1939Info | None,
                         source: str) -> tuple[float, str | None]:
    """The reference torque (N·m) of a percent torque channel, and a warning or None.

    Parameters
    ----------
    ch : ChannelSpec
        The channel (its ``reference_torque`` wins when given).
    senders : list of int
        J1939 source addresses of the samples kept (the engine).
    info : J1939Info or None
        The recording's J1939 layer (None: not a CAN recording).
    source : str
        The channel map's file, for messages.

    Raises
    ------
    ConfigError
        No reference anywhere, or EC1 states several values.
    """
    where = f"channels.{ch.name}.reference_torque"
    refs = info.reference_torques if info is not None else {}
    sa = senders[0] if len(senders) == 1 else None
    mine = refs.get(sa, []) if sa is not None else (
        next(iter(refs.values())) if len(refs) == 1 else [])
    if ch.reference_torque is not None:
        if mine and any(abs(v - ch.reference_torque) > 0.5 for v in mine):
            return ch.reference_torque, (
                f"{ch.name}: the map's reference_torque = {ch.reference_torque:g} N·m is used; "
                f"the recording's EC1 states {', '.join(f'{v:g}' for v in mine)} N·m")
        return ch.reference_torque, None
    who = f" from source address 0x{sa:02X}" if sa is not None else ""
    if not mine:
        others = (f" (EC1 seen from {', '.join(f'0x{a:02X}' for a in sorted(refs))})"
                  if refs else "")
        raise ConfigError(
            f"unit '%' of {ch.source!r} is a share of the engine's reference torque, but the "
            f"recording has no EC1 (PGN 65251, SPN 544){who}{others} and the map gives no "
            "reference_torque = ... (N·m at the engine)", field=where, source=source)
    if len(mine) > 1:
        raise ConfigError(
            f"EC1{who} states {len(mine)} different reference torques "
            f"({', '.join(f'{v:g}' for v in mine)} N·m); give the right one as "
            "reference_torque = ... (N·m)", field=where, source=source)
    return mine[0], None


def j1939_summary(j: dict[str, Any]) -> list[str]:
    """Summary lines of an ingest report's J1939 part."""
    if not j:
        return []
    tp = j.get("transport", {})
    lines = []
    if tp.get("sessions"):
        lines.append(f"  J1939 transport: {tp['sessions']} session(s) ({tp['bam']} BAM, "
                     f"{tp['rts_cts']} RTS/CTS), {tp['delivered']} message(s) reassembled, "
                     f"{tp['problem_count']} problem(s)")
    for f in j.get("dm1", [])[:20]:
        lines.append(f"  DM1 from 0x{f['source_address']:02X}: SPN {f['spn']} FMI {f['fmi']}, "
                     f"OC {f['occurrence_count']}, {f['first_s']:.3f}-{f['last_s']:.3f} s, "
                     f"MIL {f['lamp_mil']}, amber {f['lamp_amber_warning']}, red stop "
                     f"{f['lamp_red_stop']}, protect {f['lamp_protect']}"
                     + (" (still active at the end)" if f["active_at_end"] else ""))
    return lines


def j1939_warnings(j: dict[str, Any]) -> list[str]:
    """Warnings for transport-protocol messages that were lost (one per problem kind)."""
    out = []
    probs = [p for p in j.get("transport", {}).get("problems", []) if not p["delivered"]]
    kinds: dict[str, list[dict[str, Any]]] = {}
    for p in probs:
        kinds.setdefault(p["kind"], []).append(p)
    for kind, ps in kinds.items():
        out.append(f"J1939 transport: {len(ps)} message(s) lost ({kind}); first: {ps[0]['text']}")
    if any(f["conversion_method"] for f in j.get("dm1", [])):
        out.append("DM1: some fault codes carry CM = 1 (SPN in the J1939-73 version 1-3 byte "
                   "order); their SPNs are read in today's order and may be wrong")
    return out


def empty_source_hint(dec: CanDecoder, name: str, frames: FrameTable,
                      info: J1939Info | None) -> str:
    """Why a mapped CAN source got (almost) no samples, as the tail of the ingest error:
    its DBC message and id (for a 29-bit id its PGN and source address), the frames of the
    recording that carry that id or PGN by source address, failed transport sessions of the
    PGN, and the fix."""
    from pipelines.recordings.io.can import j1939

    msg = dec.message_of(name)
    if msg is None:
        return ""
    mname, fid, is_ext, by_pgn = msg
    ids = np.asarray(frames.arbitration_id, np.uint32)
    ext = np.asarray(frames.is_extended, bool)
    if not is_ext:
        n = int(np.count_nonzero((ids == fid) & ~ext))
        return (f"; its DBC message {mname} has the 11-bit id 0x{fid:03X}, which "
                + (f"{n:,} frame(s) carry (too short for the signal, or another multiplexer "
                   "page?)" if n else "no frame of the recording carries"))
    pgn, sa_dbc = j1939.pgn_of_id(fid), fid & 0xFF
    text = (f"; its DBC message {mname} has the 29-bit id 0x{fid:08X} (PGN {pgn} = 0x{pgn:04X}"
            f", source address 0x{sa_dbc:02X}), matched "
            + ("by PGN (J1939)" if by_pgn else "by exact id (the DBC does not mark it J1939)"))
    mask, value = j1939.pgn_match_mask(pgn)
    rows = np.flatnonzero(ext & ((ids & np.uint32(mask)) == np.uint32(value)))
    carriers = ids[rows]
    if info is not None and len(info.tp.messages):  # multi-packet messages of the PGN
        tids = np.asarray(info.tp.messages.arbitration_id, np.uint32)
        carriers = np.concatenate([carriers, tids[(tids & np.uint32(mask)) == np.uint32(value)]])
    if carriers.size:
        sas, counts = np.unique(carriers & np.uint32(0xFF), return_counts=True)
        text += (f"; the recording has {carriers.size:,} "
                 + ("frame(s)" if carriers.size == rows.size else "message(s)")
                 + f" of PGN {pgn}, from source address "
                 + ", ".join(f"0x{int(a):02X} ({int(c):,})"
                             for a, c in zip(sas, counts, strict=True)))
        if not by_pgn and (sas != sa_dbc).any():
            other = int(sas[sas != sa_dbc][np.argmax(counts[sas != sa_dbc])])
            text += (f": mark the DBC J1939 (BA_ \"ProtocolType\" \"J1939\"; or "
                     f"VFrameFormat J1939PG on {mname}) or set j1939 = true in the channel "
                     f"map to match by PGN, or source_address = 0x{other:02X} on this channel")
    else:
        text += f"; no frame of the recording carries PGN {pgn}"
    if info is not None:
        lost = [p for p in info.tp.problems if p.pgn == pgn and not p.delivered]
        if lost:
            text += (f"; {len(lost)} transport-protocol message(s) of PGN {pgn} were lost, "
                     f"first: {lost[0].text}")
    return text
