"""Vectorised DBC decoding of a :class:`~pipelines.recordings.io.frames.FrameTable` into signals.

cantools parses the DBC file(s); this module turns its model (start bit, length, byte order,
signedness, float type, scale, offset, multiplexer ids, value tables, J1939 frame format) into
a decoding plan per message and decodes all frames of a message at once with NumPy
(:mod:`pipelines.recordings.io.can.bits`). No Python runs per frame.

Matching frames to messages
    Ordinary messages match by exact identifier and frame format (11/29-bit). J1939 / ISOBUS
    messages (``VFrameFormat`` ``J1939PG``, which cantools reports as ``protocol == "j1939"``,
    or any extended message of a DBC whose ``ProtocolType`` is ``"J1939"``) match extended
    frames by PGN with the PDU1/PDU2 rule, whatever the priority, source address and PDU1
    destination; the source address is kept per sample. When one scope defines a PGN in
    several messages (different source addresses), each of those matches its own source
    address only. Exact matches win over PGN matches.
Several DBCs and buses
    ``CanDecoder([a, b])`` decodes all buses with the union of the DBCs (the first DBC that
    defines an identifier wins). ``CanDecoder({"can0": [a], "can1": [b], "*": [c]})`` decodes
    each bus with its own DBC(s); ``"*"`` is the default for the buses not listed (without it,
    frames on other buses are ignored and reported by :meth:`CanDecoder.unknown_ids`).
Names
    Signals are named ``"Message.Signal"``. A message name defined for several buses is
    qualified with the bus key: ``"can1:EEC1.EngineSpeed"`` (qualified names are always
    accepted).
The plan cache
    cantools, with python-can and asammdf that it imports, takes 0.4-0.7 s to import, more
    than reading a million frames. The messages' plans of a DBC file are therefore kept in a
    small JSON file under :func:`plan_cache_dir`, named by the SHA-256 of the file's bytes
    (with the cantools version, the ``strict`` flag, the format and :data:`PLAN_FORMAT`), and
    a DBC seen before is decoded without importing cantools. A miss parses with cantools as
    always and writes the entry (a temporary file, then ``os.replace``: concurrent writers
    leave one whole entry); an unreadable or unexpected entry counts as a miss; errors are
    never cached, so a bad DBC gets cantools' message every time. ``PTOID_CACHE_DIR`` moves
    the cache (``off`` turns it off). ``tests/io_can/test_plan_cache.py`` decodes with cached
    plans against cantools.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import os
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeAlias

import numpy as np

from pipelines.recordings.io.can import j1939
from pipelines.recordings.io.can.bits import BitField, PayloadWords, raw_to_number
from pipelines.recordings.io.frames import FrameTable, SignalSeries
from sim.errors import PtoidError

if TYPE_CHECKING:  # the reports are DataFrames; decoding needs no pandas; nor cantools
    import pandas as pd  # when the plans of the DBC are cached
    from cantools.database.can import Database, Message

#: Bus key of the default DBC(s) in a per-bus specification.
DEFAULT_BUS = "*"
#: Above this many messages to decode, distinct ids are listed first and absent messages skipped.
_PREFILTER_MESSAGES = 8

#: Version of the cached plan layout (part of the cache key).
PLAN_FORMAT = 1

DbcSource: TypeAlias = "str | os.PathLike[str] | Database"
DbcSpec: TypeAlias = ("DbcSource | Sequence[DbcSource]"
                      " | Mapping[object, DbcSource | Sequence[DbcSource]]")


class DbcError(PtoidError):
    """A DBC file is missing, unreadable or inconsistent."""


class UnknownSignalError(PtoidError, LookupError):
    """A requested ``"Message.Signal"`` is not defined by the DBC(s)."""


# --------------------------------------------------------------------------- loading


def load_database(source: DbcSource, strict: bool = True) -> tuple[Database, str]:
    """Parse one DBC (or any format cantools reads) and return it with a label for messages.

    Parameters
    ----------
    source : str, path or cantools Database
        The file (``.dbc``; ``.kcd``, ``.sym``, ``.arxml`` by cantools' detection) or an
        already loaded database.
    strict : bool
        cantools' ``strict`` (overlapping signals, signals beyond the message length are errors).

    Raises
    ------
    DbcError
        The file is missing or cantools cannot parse it (the message names the file and
        repeats what cantools said).
    """
    import cantools
    from cantools.database.can import Database

    if isinstance(source, Database):
        return source, "<cantools Database>"
    path = _checked_path(source)
    fmt = _format_of(path)
    try:
        db = cantools.database.load_file(path, database_format=fmt, strict=strict)
    except Exception as exc:  # cantools raises many types for a bad file; all mean "bad DBC"
        what = str(exc).strip() or type(exc).__name__
        raise DbcError(f"{path}: cantools cannot parse this DBC: {what}") from exc
    if not isinstance(db, Database):
        raise DbcError(f"{path}: not a CAN database (cantools read a diagnostics database)")
    return db, str(path)


def _checked_path(source: str | os.PathLike[str]) -> Path:
    path = Path(source)
    if not path.exists():
        folder = path.parent if str(path.parent) else Path(".")
        try:
            there = sorted(p.name for p in folder.iterdir()
                           if p.suffix.lower() in (".dbc", ".arxml", ".kcd", ".sym"))
        except OSError:
            there = []
        found = (f"{len(there)} database file(s) there: {', '.join(there[:10])}"
                 if there else "no .dbc file there")
        raise DbcError(f"DBC file not found: {path} (looked in {folder.resolve()}: {found}; "
                       "the dbc paths of a channel map are relative to the map's folder)")
    if not path.is_file():
        raise DbcError(f"DBC path is not a file: {path}")
    return path


def _format_of(path: Path) -> str | None:
    return "dbc" if path.suffix.lower() == ".dbc" else None


def _is_j1939(message: Message, db: Database) -> bool:
    if message.protocol == "j1939":
        return True
    if not message.is_extended_frame or db.dbc is None:
        return False
    attr = db.dbc.attributes.get("ProtocolType")
    return attr is not None and str(attr.value).upper() == "J1939"


# --------------------------------------------------------------------------- plans


@dataclass(frozen=True)
class _SignalPlan:
    name: str
    field: BitField
    scale: float
    offset: float
    unit: str
    choices: dict[int, str]
    mux_signal: str | None
    mux_ids: tuple[int, ...]
    range_rule: bool


@dataclass
class _MessagePlan:
    name: str
    frame_id: int
    is_extended: bool
    is_j1939: bool
    pgn: int
    scope: str | None
    dbc: str
    signals: dict[str, _SignalPlan]
    source_address: int | None = None
    exclude_ids: tuple[int, ...] = ()
    prefix: str = ""

    def key(self, signal: str) -> str:
        return f"{self.prefix}{self.name}.{signal}"


@dataclass
class _Scope:
    name: str | None          # bus key, None for "all buses"
    buses: frozenset[str] | None  # None: every bus (list spec) or the buses nobody else has
    plans: list[_MessagePlan] = field(default_factory=list)


def _signal_plans(message: Message, j1939_msg: bool) -> dict[str, _SignalPlan]:
    out: dict[str, _SignalPlan] = {}
    for s in message.signals:
        bf = BitField(int(s.start), int(s.length), s.byte_order == "big_endian",
                      bool(s.is_signed), bool(s.is_float))
        choices = {int(k): str(v) for k, v in (s.choices or {}).items()}
        out[s.name] = _SignalPlan(
            s.name, bf, float(s.scale), float(s.offset), s.unit or "", choices,
            s.multiplexer_signal, tuple(int(i) for i in (s.multiplexer_ids or ())),
            j1939_msg and not bf.signed and not bf.is_float and j1939.has_range_rule(bf.length))
    return out


@dataclass(frozen=True)
class _MessageDef:
    """What the plans need of one (non-container) message of a DBC, cantools-free."""

    name: str
    frame_id: int
    is_extended: bool
    is_j1939: bool
    signals: dict[str, _SignalPlan]


def _defs_of_database(db: Database) -> list[_MessageDef]:
    out = []
    for m in db.messages:
        if m.is_container:
            continue
        ext = bool(m.is_extended_frame)
        is_j = _is_j1939(m, db) and ext
        out.append(_MessageDef(m.name, int(m.frame_id), ext, is_j, _signal_plans(m, is_j)))
    return out


def plan_cache_dir() -> Path | None:
    """Where the DBC plans are cached: ``$PTOID_CACHE_DIR/dbc`` when set (``off``: no
    cache), else ``$XDG_CACHE_HOME/ptoid/dbc`` or ``~/.cache/ptoid/dbc``."""
    env = os.environ.get("PTOID_CACHE_DIR")
    if env is not None:
        if env.strip().lower() in ("", "off", "0", "none"):
            return None
        return Path(env).expanduser() / "dbc"
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "ptoid" / "dbc"


def _cantools_version() -> str:
    from pipelines.recordings._versions import installed_version

    return installed_version("cantools")  # a dependency: always installed


def _plan_key(raw: bytes, fmt: str | None, strict: bool) -> str:
    h = hashlib.sha256(f"ptoid-dbc-plan {PLAN_FORMAT} cantools {_cantools_version()} "
                       f"format {fmt} strict {strict}\n".encode())
    h.update(raw)
    return h.hexdigest()


def _plan_to_json(d: _MessageDef) -> dict[str, Any]:
    return {"name": d.name, "frame_id": d.frame_id, "is_extended": d.is_extended,
            "is_j1939": d.is_j1939,
            "signals": [{"name": sp.name, "start": sp.field.start, "length": sp.field.length,
                         "big_endian": sp.field.big_endian, "signed": sp.field.signed,
                         "is_float": sp.field.is_float, "scale": sp.scale,
                         "offset": sp.offset, "unit": sp.unit,
                         "choices": [[k, v] for k, v in sp.choices.items()],
                         "mux_signal": sp.mux_signal, "mux_ids": list(sp.mux_ids),
                         "range_rule": sp.range_rule} for sp in d.signals.values()]}


def _plan_from_json(m: Any) -> _MessageDef:
    sigs: dict[str, _SignalPlan] = {}
    for s in m["signals"]:
        bf = BitField(int(s["start"]), int(s["length"]), bool(s["big_endian"]),
                      bool(s["signed"]), bool(s["is_float"]))
        mux = s["mux_signal"]
        sigs[str(s["name"])] = _SignalPlan(
            str(s["name"]), bf, float(s["scale"]), float(s["offset"]), str(s["unit"]),
            {int(k): str(v) for k, v in s["choices"]}, None if mux is None else str(mux),
            tuple(int(i) for i in s["mux_ids"]), bool(s["range_rule"]))
    return _MessageDef(str(m["name"]), int(m["frame_id"]), bool(m["is_extended"]),
                       bool(m["is_j1939"]), sigs)


def _read_cached(path: Path) -> list[_MessageDef] | None:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        if doc.get("format") != PLAN_FORMAT:
            return None
        return [_plan_from_json(m) for m in doc["messages"]]
    except (OSError, ValueError, TypeError, KeyError, AttributeError):
        return None  # missing, half-written by an old version, or not ours: a miss


def _write_cached(path: Path, defs: list[_MessageDef], source: Path) -> None:
    """Write one cache entry atomically; a cache that cannot be written is no error."""
    import tempfile

    doc = {"format": PLAN_FORMAT, "source": str(source),
           "messages": [_plan_to_json(d) for d in defs]}
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=path.name, suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                json.dump(doc, fh)
            os.replace(tmp, path)
        except BaseException:
            os.unlink(tmp)
            raise
    except (OSError, TypeError, ValueError):
        pass


def load_message_defs(source: DbcSource, strict: bool = True
                      ) -> tuple[list[_MessageDef], str]:
    """The messages of one DBC (from the plan cache when the file was seen) and its label.

    Raises
    ------
    DbcError
        As :func:`load_database` (errors come from cantools, never from the cache).
    """
    if not isinstance(source, (str, os.PathLike)):
        db, label = load_database(source, strict)
        return _defs_of_database(db), label
    path = _checked_path(source)
    cache = plan_cache_dir()
    if cache is None:
        db, label = load_database(path, strict)
        return _defs_of_database(db), label
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise DbcError(f"{path}: cannot read the DBC: {exc}") from exc
    entry = cache / f"{_plan_key(raw, _format_of(path), strict)}.json"
    defs = _read_cached(entry)
    if defs is None:
        db, label = load_database(path, strict)
        defs = _defs_of_database(db)
        _write_cached(entry, defs, path)
    return defs, str(path)


def _build_scope(scope: _Scope, sources: Sequence[DbcSource], strict: bool,
                 force_j1939: bool | frozenset[str] = False) -> None:
    by_id: dict[tuple[int, bool], str] = {}
    by_name: dict[str, _MessagePlan] = {}
    for src in sources:
        defs, label = load_message_defs(src, strict)
        for m in defs:
            fid = m.frame_id
            ext = m.is_extended
            if (fid, ext) in by_id:
                continue  # first DBC that defines the identifier wins
            if m.name in by_name:
                other = by_name[m.name]
                raise DbcError(
                    f"message {m.name!r} is defined twice with different ids: "
                    f"0x{other.frame_id:X} in {other.dbc} and 0x{fid:X} in {label}"
                    + (f" (bus {scope.name!r})" if scope.name else "")
                    + "; rename one or give each bus its own DBC")
            is_j = m.is_j1939
            signals = m.signals
            if ext and not is_j and (force_j1939 is True or (
                    isinstance(force_j1939, frozenset) and m.name in force_j1939)):
                is_j = True  # the map says J1939: match by PGN, J1939 ranges apply
                signals = {k: dataclasses.replace(sp, range_rule=not sp.field.signed
                                                  and not sp.field.is_float
                                                  and j1939.has_range_rule(sp.field.length))
                           for k, sp in signals.items()}
            plan = _MessagePlan(m.name, fid, ext, is_j, j1939.pgn_of_id(fid) if ext else -1,
                                scope.name, label, signals)
            by_id[(fid, ext)] = m.name
            by_name[m.name] = plan
            scope.plans.append(plan)
    # PGNs defined more than once: each of those messages matches its own source address.
    per_pgn: dict[int, list[_MessagePlan]] = {}
    for p in scope.plans:
        if p.is_j1939:
            per_pgn.setdefault(p.pgn, []).append(p)
    for group in per_pgn.values():
        if len(group) > 1:
            for p in group:
                p.source_address = j1939.source_address_of_id(p.frame_id)
    # Ordinary extended messages whose id carries a J1939 PGN take their frames first.
    for p in scope.plans:
        if p.is_j1939:
            p.exclude_ids = tuple(q.frame_id for q in scope.plans
                                  if q.is_extended and not q.is_j1939 and q.pgn == p.pgn)


# --------------------------------------------------------------------------- frame context


class _Frames:
    """Per-call views of a FrameTable shared by all messages (computed lazily)."""

    def __init__(self, frames: FrameTable):
        self.t = frames
        self.ids = np.asarray(frames.arbitration_id, dtype=np.uint32)
        self.data_ok = ~(np.asarray(frames.is_remote, bool) | np.asarray(frames.is_error, bool))
        self._pgn: np.ndarray | None = None
        self._present: tuple[frozenset[int], frozenset[int]] | None = None
        #: Check the distinct ids before scanning for a message (pays off for many messages).
        self.prefilter = False
        self._scope_ok: dict[str | None, np.ndarray | None] = {}
        n_codes = max(len(frames.channels), int(frames.channel.max()) + 1 if len(frames) else 0)
        self.bus_names = [frames.channels[i] if i < len(frames.channels) else str(i)
                          for i in range(n_codes)]

    def may_hold(self, plan: _MessagePlan) -> bool:
        """Cheap pre-check against the distinct identifiers (computed once, on demand)."""
        if self._present is None:
            uniq = np.unique(self.ids)
            self._present = (frozenset(uniq.tolist()),
                             frozenset(j1939.pgns(uniq).tolist()))
        return plan.pgn in self._present[1] if plan.is_j1939 else (
            plan.frame_id in self._present[0])

    @property
    def pgn(self) -> np.ndarray:
        if self._pgn is None:
            self._pgn = j1939.pgns(self.ids)
        return self._pgn

    def scope_ok(self, scope: _Scope, listed: frozenset[str]) -> np.ndarray | None:
        """Boolean per frame (None: every frame) for the buses of ``scope``."""
        if scope.name not in self._scope_ok:
            if scope.buses is None and not listed:
                ok = None
            else:
                if scope.buses is None:  # default: buses not listed by other keys
                    lut = np.array([b not in listed for b in self.bus_names] or [False])
                else:
                    lut = np.array([b in scope.buses for b in self.bus_names] or [False])
                ok = None if lut.all() else lut[self.t.channel]
            self._scope_ok[scope.name] = ok
        return self._scope_ok[scope.name]


# --------------------------------------------------------------------------- decoder


class CanDecoder:
    """Decode CAN frames with one or more DBCs, vectorised per message.

    Parameters
    ----------
    dbc : str, path, cantools Database, list of those, or dict bus → DBC(s)
        The DBC file(s). A dict maps bus names (as in :attr:`FrameTable.channels`: ``"0"``,
        ``"can0"``; integer keys are converted) to the DBC(s) of that bus; the key ``"*"``
        is the default for every other bus.
    j1939_ranges : bool
        Turn J1939 "not available"/"error" raw values of unsigned integer signals of J1939
        messages into NaN with :attr:`SignalSeries.flag` 1/2 (see
        :mod:`pipelines.recordings.io.can.j1939`).
    strict : bool
        cantools' strict DBC checks.
    j1939 : bool or collection of str
        Match 29-bit messages by J1939 PGN although the DBC does not mark them J1939 (no
        ``VFrameFormat``/``ProtocolType``): True for every 29-bit message, or the names of
        the messages (the channel map's ``j1939 = true`` / ``source_address``).

    Attributes
    ----------
    sources_ : list of str
        The DBC files in use.
    """

    def __init__(self, dbc: DbcSpec, *, j1939_ranges: bool = True, strict: bool = True,
                 j1939: bool | Collection[str] = False):
        self.j1939_ranges = j1939_ranges
        force = j1939 if isinstance(j1939, bool) else frozenset(j1939)
        self._scopes: list[_Scope] = []
        if isinstance(dbc, Mapping):
            if not dbc:
                raise DbcError("no DBC given: the bus → DBC mapping is empty")
            for key, value in dbc.items():
                bus = str(key)
                srcs = _as_list(value)
                scope = _Scope(bus, None if bus == DEFAULT_BUS else frozenset([bus]))
                _build_scope(scope, srcs, strict, force)
                self._scopes.append(scope)
        else:
            srcs = _as_list(dbc)
            if not srcs:
                raise DbcError("no DBC given")
            scope = _Scope(None, None)
            _build_scope(scope, srcs, strict, force)
            self._scopes.append(scope)
        self._listed = frozenset(s.name for s in self._scopes
                                 if s.name is not None and s.name != DEFAULT_BUS)
        self.sources_ = sorted({p.dbc for s in self._scopes for p in s.plans})
        # Output names: qualify message names that occur in several scopes.
        count: dict[str, int] = {}
        for s in self._scopes:
            for p in s.plans:
                count[p.name] = count.get(p.name, 0) + 1
        self._index: dict[str, tuple[_MessagePlan, str]] = {}
        self._alias: dict[str, str] = {}
        for s in self._scopes:
            for p in s.plans:
                if count[p.name] > 1:
                    p.prefix = f"{s.name}:"
                for sig in p.signals:
                    key = p.key(sig)
                    self._index[key] = (p, sig)
                    if s.name is not None and not p.prefix:
                        self._alias[f"{s.name}:{p.name}.{sig}"] = key

    # ------------------------------------------------------------------ catalogue

    def signal_names(self) -> list[str]:
        """Every ``"Message.Signal"`` the DBC(s) define."""
        return list(self._index)

    def message_of(self, name: str) -> tuple[str, int, bool, bool] | None:
        """(message name, frame id, 29-bit, matched by J1939 PGN) of the DBC message that
        holds ``"Message.Signal"``, or None when the DBC has no such signal."""
        hit = self._index.get(self._alias.get(name, name))
        if hit is None:
            return None
        p = hit[0]
        return p.prefix + p.name, int(p.frame_id), bool(p.is_extended), bool(p.is_j1939)

    def _resolve(self, names: Sequence[str] | None) -> dict[int, tuple[_MessagePlan, list[str]]]:
        plans: dict[int, tuple[_MessagePlan, list[str]]] = {}
        if names is None:
            for s in self._scopes:
                for p in s.plans:
                    plans[id(p)] = (p, list(p.signals))
            return plans
        unknown = [name for name in names
                   if self._index.get(self._alias.get(name, name)) is None]
        if len(unknown) == 1:
            raise UnknownSignalError(self._unknown_message(unknown[0]))
        if unknown:  # every one at once, each with its suggestion
            raise UnknownSignalError(f"{len(unknown)} sources are not in the DBC "
                                     f"({', '.join(map(repr, unknown))}):\n" + "\n".join(
                f"  - {self._unknown_message(name)}" for name in unknown))
        for name in names:
            hit = self._index.get(self._alias.get(name, name))
            assert hit is not None
            p, sig = hit
            entry = plans.setdefault(id(p), (p, []))
            if sig not in entry[1]:
                entry[1].append(sig)
        return plans

    def _unknown_message(self, name: str) -> str:
        files = ", ".join(self.sources_) or "the DBC"
        msg_name, _, sig = name.rpartition(".")
        sigs = [k for k in self._index if k.rpartition(".")[0] == msg_name]
        if not msg_name:
            text = f"{name!r} is not a \"Message.Signal\" name"
        elif sigs:
            text = (f"signal {sig!r} is not in message {msg_name!r} ({files}); "
                    f"its signals: {', '.join(k.rpartition('.')[2] for k in sigs)}")
            close = difflib.get_close_matches(name, sigs, n=3, cutoff=0.5)
            if close:
                text += f"; did you mean {', '.join(close)}?"
            return text
        else:
            text = f"signal {name!r}: no message {msg_name!r} in {files}"
        close = difflib.get_close_matches(name, list(self._index), n=5, cutoff=0.5)
        if close:
            text += f"; close matches: {', '.join(close)}"
        else:
            msgs = sorted({k.rpartition('.')[0] for k in self._index})
            text += f"; messages: {', '.join(msgs[:40])}" + (" ..." if len(msgs) > 40 else "")
        return text

    # ------------------------------------------------------------------ matching

    def _scope_of(self, plan: _MessagePlan) -> _Scope:
        for s in self._scopes:
            if s.name == plan.scope:
                return s
        raise AssertionError(plan.scope)

    def _rows(self, plan: _MessagePlan, fr: _Frames) -> np.ndarray:
        if fr.prefilter and not fr.may_hold(plan):
            return np.zeros(0, np.intp)
        if plan.is_j1939:
            mask, value = j1939.pgn_match_mask(plan.pgn)
            if plan.source_address is not None:
                mask, value = mask | 0xFF, value | plan.source_address
            rows = np.flatnonzero((fr.ids & np.uint32(mask)) == np.uint32(value))
        else:
            rows = np.flatnonzero(fr.ids == plan.frame_id)
        if rows.size == 0:
            return rows
        keep = fr.data_ok[rows] & (fr.t.is_extended[rows] == plan.is_extended)
        ok = fr.scope_ok(self._scope_of(plan), self._listed)
        if ok is not None:
            keep &= ok[rows]
        if plan.exclude_ids:
            keep &= ~np.isin(fr.ids[rows], np.array(plan.exclude_ids, np.uint32))
        return rows if keep.all() else rows[keep]

    # ------------------------------------------------------------------ decoding

    def decode(self, frames: FrameTable,
               names: Sequence[str] | None = None) -> dict[str, SignalSeries]:
        """Decode signals of the frames.

        Parameters
        ----------
        frames : FrameTable
            The recording's frames (remote and error frames are skipped).
        names : list of str, optional
            ``"Message.Signal"`` names to decode; all signals of the DBC(s) when omitted.

        Returns
        -------
        dict of str to SignalSeries
            In the DBC's units; times in ns as in ``frames``. A signal is present in a frame
            when the frame is long enough to hold it and, for multiplexed signals, when the
            multiplexer(s) select it. Requested signals without frames come back empty.

        Raises
        ------
        UnknownSignalError
            A name is not defined by the DBC(s) (the message lists close matches).
        """
        targets = self._resolve(names)
        fr = _Frames(frames)
        fr.prefilter = len(targets) > _PREFILTER_MESSAGES
        out: dict[str, SignalSeries] = {}
        for plan, sigs in targets.values():
            rows = self._rows(plan, fr)
            out.update(self._decode_message(plan, sigs, frames, rows))
        if names is not None:
            return {n: out[self._alias.get(n, n)] for n in names}
        return out

    def _decode_message(self, plan: _MessagePlan, sigs: list[str], frames: FrameTable,
                        rows: np.ndarray) -> dict[str, SignalSeries]:
        if rows.size == 0:
            return {plan.key(s): self._series(plan, plan.signals[s], np.zeros(0, np.int64),
                                              np.zeros(0), np.zeros(0, np.uint8), None)
                    for s in sigs}
        words = PayloadWords(np.take(frames.data, rows, axis=0))
        dlc = np.take(frames.dlc, rows)
        min_dlc = int(dlc.min())
        # time and source address are shared by the signals of the message: read-only
        ts = np.take(frames.timestamp, rows)
        ts.setflags(write=False)
        sa = (j1939.source_addresses(np.take(frames.arbitration_id, rows)) if plan.is_j1939
              else None)
        if sa is not None:
            sa.setflags(write=False)
        raws: dict[str, np.ndarray] = {}
        masks: dict[str, np.ndarray | None] = {}
        mux_sel: dict[tuple[str, tuple[int, ...]], np.ndarray] = {}

        def raw(name: str) -> np.ndarray:
            r = raws.get(name)
            if r is None:
                r = raws[name] = words.raw(plan.signals[name].field)
            return r

        def mask(name: str) -> np.ndarray | None:
            if name in masks:
                return masks[name]
            sp = plan.signals[name]
            m: np.ndarray | None = None
            if min_dlc < sp.field.bytes_needed:
                m = dlc >= sp.field.bytes_needed
            if sp.mux_signal is not None and sp.mux_signal in plan.signals:
                key = (sp.mux_signal, sp.mux_ids)
                sel = mux_sel.get(key)
                if sel is None:
                    parent = mask(sp.mux_signal)
                    mux = raw(sp.mux_signal)
                    if len(sp.mux_ids) == 1:
                        sel = mux == np.uint64(sp.mux_ids[0])
                    else:
                        sel = np.isin(mux, np.array(sp.mux_ids, np.uint64))
                    if parent is not None:
                        sel &= parent
                    mux_sel[key] = sel
                m = sel if m is None else m & sel
            masks[name] = m
            return m

        out: dict[str, SignalSeries] = {}
        for s in sigs:
            sp = plan.signals[s]
            m = mask(s)
            cached = raws.get(s)  # multiplexers: raw bits already extracted
            number = (raw_to_number(cached, sp.field) if cached is not None
                      else words.number(sp.field))
            if m is not None:
                number = number[m]
            with np.errstate(invalid="ignore", over="ignore"):  # NaN/inf payloads of floats
                if sp.scale != 1.0:
                    value = np.multiply(number, sp.scale, dtype=np.float64)
                else:
                    value = number.astype(np.float64)
                if sp.offset != 0.0:
                    value += sp.offset
            flag = None
            if sp.range_rule and self.j1939_ranges:
                flag = j1939.range_flags(number, sp.field.length)  # unsigned: raw == number
                if flag is not None:
                    value[flag != 0] = np.nan
            if flag is None:
                flag = np.zeros(value.size, np.uint8)
            t = ts if m is None else ts[m]
            src = None if sa is None else (sa if m is None else sa[m])
            out[plan.key(s)] = self._series(plan, sp, t, value, flag, src)
        return out

    @staticmethod
    def _series(plan: _MessagePlan, sp: _SignalPlan, t: np.ndarray, value: np.ndarray,
                flag: np.ndarray, sa: np.ndarray | None) -> SignalSeries:
        if sa is None and plan.is_j1939:
            sa = np.zeros(t.size, np.uint8)
        return SignalSeries(plan.key(sp.name), t, value, sp.unit, flag, sa,
                            bool(sp.choices), dict(sp.choices))

    # ------------------------------------------------------------------ reports

    def _claimed(self, fr: _Frames) -> np.ndarray:
        n = len(fr.t)
        claimed = np.zeros(n, bool)
        ext = np.asarray(fr.t.is_extended, bool)
        for s in self._scopes:
            std_ids = [p.frame_id for p in s.plans if not p.is_extended]
            ext_ids = [p.frame_id for p in s.plans if p.is_extended and not p.is_j1939]
            any_pgn = [p.pgn for p in s.plans if p.is_j1939 and p.source_address is None]
            sa_pgn = [(p.pgn << 8) | p.source_address for p in s.plans
                      if p.is_j1939 and p.source_address is not None]
            hit = np.zeros(n, bool)
            if std_ids:
                hit |= ~ext & np.isin(fr.ids, np.array(std_ids, np.uint32))
            if ext_ids:
                hit |= ext & np.isin(fr.ids, np.array(ext_ids, np.uint32))
            if any_pgn:
                hit |= ext & np.isin(fr.pgn, np.array(any_pgn, np.uint32))
            if sa_pgn:
                key = (fr.pgn.astype(np.int64) << 8) | (fr.ids & np.uint32(0xFF))
                hit |= ext & np.isin(key, np.array(sa_pgn, np.int64))
            ok = fr.scope_ok(s, self._listed)
            claimed |= hit if ok is None else hit & ok
        return claimed

    def unknown_counts(self, frames: FrameTable) -> dict[str, Any]:
        """:meth:`unknown_ids` as plain columns (no pandas): ``bus`` (list of str),
        ``arbitration_id`` (uint32), ``is_extended`` (bool), ``count``, ``first_ns``,
        ``last_ns`` (int64); one entry per (bus, id, format), most frequent first (ties in
        the order of bus code, id, format)."""
        fr = _Frames(frames)
        unk = fr.data_ok & ~self._claimed(fr)
        if not unk.any():
            return {"bus": [], "arbitration_id": np.zeros(0, np.uint32),
                    "is_extended": np.zeros(0, bool), "count": np.zeros(0, np.int64),
                    "first_ns": np.zeros(0, np.int64), "last_ns": np.zeros(0, np.int64)}
        code = np.asarray(frames.channel)[unk]
        ids = fr.ids[unk]
        ext = np.asarray(frames.is_extended, bool)[unk]
        t = np.asarray(frames.timestamp, np.int64)[unk]
        order = np.lexsort((ext, ids, code))
        code, ids, ext, t = code[order], ids[order], ext[order], t[order]
        new = np.ones(code.size, bool)
        new[1:] = (code[1:] != code[:-1]) | (ids[1:] != ids[:-1]) | (ext[1:] != ext[:-1])
        starts = np.flatnonzero(new)
        count = np.diff(np.append(starts, code.size)).astype(np.int64)
        first = np.minimum.reduceat(t, starts)
        last = np.maximum.reduceat(t, starts)
        rank = np.argsort(-count, kind="stable")
        return {"bus": [fr.bus_names[c] for c in code[starts][rank].tolist()],
                "arbitration_id": ids[starts][rank], "is_extended": ext[starts][rank],
                "count": count[rank], "first_ns": first[rank], "last_ns": last[rank]}

    def unknown_ids(self, frames: FrameTable) -> pd.DataFrame:
        """Identifiers of data frames that no DBC message matches (on their bus).

        Returns
        -------
        pandas.DataFrame
            Columns ``bus``, ``arbitration_id``, ``is_extended``, ``count``, ``first_ns``,
            ``last_ns``; one row per (bus, id, format), most frequent first.
        """
        import pandas as pd

        unk = self.unknown_counts(frames)
        if not unk["bus"]:
            return pd.DataFrame({c: [] for c in unk})
        return pd.DataFrame(unk)

    def contents(self, frames: FrameTable, include_empty: bool = False) -> pd.DataFrame:
        """What the recording holds: decoded signals with counts and rates, then unknown ids.

        Parameters
        ----------
        frames : FrameTable
            The recording's frames.
        include_empty : bool
            Also list DBC signals without samples.

        Returns
        -------
        pandas.DataFrame
            Columns ``message``, ``signal``, ``name`` (``"Message.Signal"``), ``bus`` (buses
            seen), ``arbitration_id``, ``unit``, ``count``, ``rate_hz`` (mean sample rate, Hz),
            ``first_ns``, ``last_ns``, ``source_addresses`` (J1939, e.g. ``"0x00 0x80"``),
            ``is_state`` and ``known`` (False for the unknown-id rows, which have empty
            message and signal).
        """
        import pandas as pd

        fr = _Frames(frames)
        fr.prefilter = True
        rows: list[dict[str, object]] = []
        for s in self._scopes:
            for p in s.plans:
                idx = self._rows(p, fr)
                if idx.size == 0 and not include_empty:
                    continue
                series = self._decode_message(p, list(p.signals), frames, idx)
                buses = " ".join(fr.bus_names[c] for c in np.unique(frames.channel[idx]))
                for sig, ss in zip(p.signals, series.values(), strict=True):
                    if len(ss) == 0 and not include_empty:
                        continue
                    sas = ""
                    if ss.source_address is not None and len(ss):
                        sas = " ".join(f"0x{a:02X}" for a in np.unique(ss.source_address))
                    rows.append({"message": p.prefix + p.name, "signal": sig,
                                 "name": p.key(sig), "bus": buses,
                                 "arbitration_id": p.frame_id, "unit": ss.unit,
                                 **_timing(ss.time), "source_addresses": sas,
                                 "is_state": ss.is_state, "known": True})
        unk = self.unknown_ids(frames)
        for bus, aid, count, first, last in zip(
                unk["bus"].tolist(), unk["arbitration_id"].tolist(), unk["count"].tolist(),
                unk["first_ns"].tolist(), unk["last_ns"].tolist(), strict=True):
            span = (int(last) - int(first)) / 1e9
            rate = (int(count) - 1) / span if span > 0 else float("nan")
            rows.append({"message": "", "signal": "", "name": "", "bus": bus,
                         "arbitration_id": int(aid), "unit": "", "count": int(count),
                         "rate_hz": rate, "first_ns": int(first), "last_ns": int(last),
                         "source_addresses": "", "is_state": False, "known": False})
        cols = ["message", "signal", "name", "bus", "arbitration_id", "unit", "count",
                "rate_hz", "first_ns", "last_ns", "source_addresses", "is_state", "known"]
        return pd.DataFrame(rows, columns=cols)


def _timing(t: np.ndarray) -> dict[str, object]:
    if t.size == 0:
        return {"count": 0, "rate_hz": float("nan"), "first_ns": None, "last_ns": None}
    first, last = int(t.min()), int(t.max())
    span = (last - first) / 1e9
    rate = (t.size - 1) / span if span > 0 else float("nan")
    return {"count": int(t.size), "rate_hz": rate, "first_ns": first, "last_ns": last}


def _as_list(value: object) -> list[DbcSource]:
    if isinstance(value, (str, os.PathLike)):
        return [value]
    if isinstance(value, Sequence):
        return list(value)
    from cantools.database.can import Database

    if isinstance(value, Database):
        return [value]
    raise DbcError(f"expected a DBC path, a list of paths or a dict bus → paths, got {value!r}")
