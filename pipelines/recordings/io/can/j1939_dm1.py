"""DM1, the active diagnostic trouble codes of J1939-73 (PGN 65226, 0xFECA).

Layout (bytes 0-based): byte 0 the lamp status, two bits each from the top: malfunction
indicator (MIL) bits 8-7, red stop 6-5, amber warning 4-3, protect 2-1 (0 off, 1 on,
2 reserved, 3 not available); byte 1 their flash states; then 4 bytes per DTC:
``SPN = b2 | b3 << 8 | (b4 & 0xE0) << 11`` (19 bits), ``FMI = b4 & 0x1F``, ``CM = b5 >> 7``
(the SPN conversion method), ``OC = b5 & 0x7F`` (occurrence count). One DTC fits a single
frame (bytes 6-7 0xFF); more travel by BAM (:mod:`~pipelines.recordings.io.can.j1939_tp`).

A DTC slot of SPN 0 / FMI 0 ("no active fault") or all 0xFF (padding) is not a fault. CM = 1
marks an SPN written in the byte order of J1939-73 versions 1-3; ptoid reads every SPN in
today's order (version 4, CM = 0) and says so next to such a fault instead of guessing the
old layout.

The messages of all senders are parsed at once (NumPy over the DTC slots, no Python per
message) and summarised per (bus, source address, SPN, FMI): first and last time seen,
number of DM1 messages carrying it, occurrence count (last and highest), the CM bit, the
lamps of the last message carrying it, and whether the sender's last DM1 still carries it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from pipelines.recordings.io.frames import FrameTable

DM1_PGN = 0xFECA
#: lamp names in byte order (from the top bits down)
LAMPS = ("mil", "red_stop", "amber_warning", "protect")
LAMP_STATE = ("off", "on", "reserved", "not available")


@dataclass(frozen=True)
class ActiveFault:
    """One DTC reported active by DM1 (times in ns on the recording's clock).

    Attributes
    ----------
    bus : str
    source_address : int
    spn : int
        Suspect parameter number (19 bits).
    fmi : int
        Failure mode identifier (0-31).
    occurrence_count : int
        In the last DM1 carrying it (0-126; 127 not available).
    max_occurrence_count : int
    conversion_method : int
        The CM bit: 1 means the SPN may be in the J1939-73 version 1-3 byte order.
    first_ns, last_ns : int
        First and last DM1 carrying it.
    messages : int
        DM1 messages carrying it.
    lamps : dict of str to str
        MIL, red stop, amber warning, protect of the last DM1 carrying it.
    active_at_end : bool
        Whether the sender's last DM1 of the recording still carries it.
    """

    bus: str
    source_address: int
    spn: int
    fmi: int
    occurrence_count: int
    max_occurrence_count: int
    conversion_method: int
    first_ns: int
    last_ns: int
    messages: int
    lamps: dict[str, str]
    active_at_end: bool

    def to_dict(self, t0_ns: int = 0) -> dict[str, Any]:
        """JSON-ready form; times in s from ``t0_ns``."""
        return {"bus": self.bus, "source_address": self.source_address, "spn": self.spn,
                "fmi": self.fmi, "occurrence_count": self.occurrence_count,
                "max_occurrence_count": self.max_occurrence_count,
                "conversion_method": self.conversion_method,
                "first_s": (self.first_ns - t0_ns) / 1e9, "last_s": (self.last_ns - t0_ns) / 1e9,
                "messages": self.messages, **{f"lamp_{k}": v for k, v in self.lamps.items()},
                "active_at_end": self.active_at_end}


def _of_pgn(frames: FrameTable, pgn: int) -> np.ndarray:
    ids = np.asarray(frames.arbitration_id, np.uint32)
    ok = (np.asarray(frames.is_extended, bool) & ~np.asarray(frames.is_remote, bool)
          & ~np.asarray(frames.is_error, bool))
    return np.flatnonzero(ok & (((ids >> np.uint32(8)) & np.uint32(0x3FFFF)) == pgn))


def dm1_messages(parts: list[FrameTable]) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                   np.ndarray, np.ndarray, list[str]]:
    """The DM1 messages of several frame tables (single frames, reassembled ones):
    time (ns), bus name index, source address, dlc, payload (padded to the widest), names."""
    names: list[str] = []
    ts, bus, sa, dlc, data = [], [], [], [], []
    width = 8
    for f in parts:
        rows = _of_pgn(f, DM1_PGN)
        if rows.size == 0:
            continue
        chans = list(f.channels) + [str(i) for i in range(len(f.channels),
                                                          int(f.channel.max()) + 1)]
        for c in chans:
            if c not in names:
                names.append(c)
        code = np.array([names.index(c) for c in chans], np.int64)
        ts.append(f.timestamp[rows].astype(np.int64))
        bus.append(code[f.channel[rows]])
        sa.append((f.arbitration_id[rows] & 0xFF).astype(np.int64))
        dlc.append(f.dlc[rows].astype(np.int64))
        data.append(f.data[rows])
        width = max(width, f.data.shape[1])
    if not ts:
        z = np.zeros(0, np.int64)
        return z, z, z, z, np.zeros((0, 8), np.uint8), names
    data = [np.pad(d, ((0, 0), (0, width - d.shape[1]))) for d in data]
    t = np.concatenate(ts)
    order = np.argsort(t, kind="stable")
    return (t[order], np.concatenate(bus)[order], np.concatenate(sa)[order],
            np.concatenate(dlc)[order], np.concatenate(data)[order], names)


def lamp_states(byte0: np.ndarray) -> np.ndarray:
    """(n, 4) lamp codes (MIL, red stop, amber warning, protect) of lamp-status bytes."""
    b = np.asarray(byte0, np.int64)[:, None]
    return (b >> np.array([6, 4, 2, 0])) & 3


def active_faults(parts: list[FrameTable]) -> list[ActiveFault]:
    """The DTCs that DM1 reports active, one per (bus, source address, SPN, FMI).

    Parameters
    ----------
    parts : list of FrameTable
        The recording's frames and the reassembled transport-protocol messages.

    Returns
    -------
    list of ActiveFault
        In order of first appearance.
    """
    t, bus, sa, dlc, data, names = dm1_messages(parts)
    if t.size == 0:
        return []
    n_slots = np.maximum((dlc - 2) // 4, 0)
    width = data.shape[1]
    slots = max(0, (width - 2) // 4)
    if slots == 0:
        return []
    d = data[:, 2:2 + 4 * slots].astype(np.int64).reshape(t.size, slots, 4)
    spn = d[..., 0] | (d[..., 1] << 8) | ((d[..., 2] & 0xE0) << 11)
    fmi = d[..., 2] & 0x1F
    cm = d[..., 3] >> 7
    oc = d[..., 3] & 0x7F
    present = np.arange(slots)[None, :] < n_slots[:, None]
    empty = ((spn == 0) & (fmi == 0)) | (d == 0xFF).all(axis=2)
    m_idx, s_idx = np.nonzero(present & ~empty)
    if m_idx.size == 0:
        return []
    key_bus, key_sa = bus[m_idx], sa[m_idx]
    k_spn, k_fmi = spn[m_idx, s_idx], fmi[m_idx, s_idx]
    order = np.lexsort((t[m_idx], k_fmi, k_spn, key_sa, key_bus))
    m_idx, s_idx = m_idx[order], s_idx[order]
    key_bus, key_sa, k_spn, k_fmi = key_bus[order], key_sa[order], k_spn[order], k_fmi[order]
    new = np.ones(m_idx.size, bool)
    new[1:] = ((key_bus[1:] != key_bus[:-1]) | (key_sa[1:] != key_sa[:-1])
               | (k_spn[1:] != k_spn[:-1]) | (k_fmi[1:] != k_fmi[:-1]))
    starts = np.flatnonzero(new)
    ends = np.append(starts[1:], m_idx.size) - 1
    occ = oc[m_idx, s_idx]
    max_oc = np.maximum.reduceat(occ, starts)
    count = np.diff(np.append(starts, m_idx.size))
    lamps = lamp_states(data[:, 0])
    # each sender's last DM1
    senders, which = np.unique((bus << 8) | sa, return_inverse=True)
    last_of = np.full(senders.size, np.iinfo(np.int64).min)
    np.maximum.at(last_of, which, t)
    out = []
    for a, e, c, mo in zip(starts.tolist(), ends.tolist(), count.tolist(), max_oc.tolist(),
                           strict=True):
        mi, si = int(m_idx[e]), int(s_idx[e])
        key = (int(key_bus[a]), int(key_sa[a]))
        out.append(ActiveFault(
            names[key[0]], key[1], int(k_spn[a]), int(k_fmi[a]), int(oc[mi, si]), int(mo),
            int(cm[mi, si]), int(t[m_idx[a]]), int(t[mi]), int(c),
            {k: LAMP_STATE[int(v)] for k, v in zip(LAMPS, lamps[mi], strict=True)},
            bool(t[mi] == last_of[which[mi]])))
    out.sort(key=lambda f: (f.first_ns, f.source_address, f.spn, f.fmi))
    return out
