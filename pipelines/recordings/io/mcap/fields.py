"""Field paths into decoded messages, and the block convention (see ``docs/mcap.md``).

A decoded message is a ``dict`` (JSON), a protobuf message or a ROS 2 message object; the
helpers here treat the three alike: named children by key or attribute, sequence elements by
index.

Block convention — an array field holds a block of samples; its sample times come from the
object that holds the array (then the message root):

* ``t_ns`` or ``time_offsets_ns``: offsets in ns from the block start, one per sample;
* ``t`` or ``time_offsets``: offsets in s from the block start, one per sample;
* ``rate_hz``: sample ``k`` is at ``k / rate_hz`` s after the block start.

The block start is the message's time on the chosen clock (:func:`header_time_ns` for
``time_source="header"``).
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Iterator
from typing import Any

import numpy as np

Step = str | int

_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[-?\d+\])*)$")
_INDEX = re.compile(r"\[(-?\d+)\]")

#: Offset-array names (scale to ns) and the rate name of the block convention.
OFFSET_FIELDS: tuple[tuple[str, float], ...] = (
    ("t_ns", 1.0), ("time_offsets_ns", 1.0), ("t", 1e9), ("time_offsets", 1e9))
RATE_FIELD = "rate_hz"
#: Fields that give the message time for ``time_source="header"``, in order of precedence.
HEADER_FIELDS: tuple[tuple[str, ...], ...] = (
    ("t0_ns",), ("header", "stamp"), ("timestamp",), ("stamp",))
TIMING_NAMES = frozenset({n for n, _ in OFFSET_FIELDS} | {RATE_FIELD, "t0_ns"})

#: Units of well-known schemas' fields.
KNOWN_UNITS: dict[str, dict[str, str]] = {
    name: {"position": "rad", "velocity": "rad/s", "effort": "N·m"}
    for name in ("sensor_msgs/msg/JointState", "sensor_msgs/JointState", "foxglove.JointState",
                 "ptoid.JointState")
}


class FieldMissing(LookupError):
    """A path step is not in the message; ``at`` is the path up to the failing step."""

    def __init__(self, at: str, available: list[str]):
        super().__init__(at)
        self.at = at
        self.available = available


def parse_path(path: str) -> tuple[Step, ...]:
    """``"a.b[2].c"`` → ``("a", "b", 2, "c")``; raises ValueError on bad syntax."""
    steps: list[Step] = []
    for part in path.split("."):
        m = _PART.match(part)
        if not m:
            raise ValueError(f"bad field path {path!r} (expected name.name[index]...)")
        steps.append(m.group(1))
        steps.extend(int(i) for i in _INDEX.findall(m.group(2)))
    return tuple(steps)


def format_path(steps: tuple[Step, ...] | list[Step]) -> str:
    out = ""
    for s in steps:
        out += f"[{s}]" if isinstance(s, int) else (f".{s}" if out else s)
    return out


def child_names(obj: Any) -> list[str]:
    """Names of the fields of a decoded (sub)message, in schema/insertion order."""
    if isinstance(obj, dict):
        return [str(k) for k in obj]
    desc = getattr(obj, "DESCRIPTOR", None)
    if desc is not None and hasattr(desc, "fields"):
        return [f.name for f in desc.fields]
    slots = getattr(type(obj), "__slots__", None)
    if slots:
        return list(slots)
    return [k for k in getattr(obj, "__dict__", {}) if not k.startswith("_")]


def is_struct(obj: Any) -> bool:
    """A (sub)message: a dict, a protobuf message or a ROS 2 message object."""
    if isinstance(obj, dict) or hasattr(obj, "DESCRIPTOR"):
        return True
    return bool(getattr(type(obj), "__slots__", None)) and hasattr(obj, "_type")


def is_number(v: Any) -> bool:
    return isinstance(v, (int, float, np.number)) and not isinstance(v, np.datetime64)


def is_sequence(v: Any) -> bool:
    return (hasattr(v, "__len__") and hasattr(v, "__getitem__")
            and not isinstance(v, (str, dict)) and not is_struct(v))


def get_child(obj: Any, name: str) -> Any:
    """Named child of a dict / protobuf / ROS 2 object; KeyError when absent."""
    if type(obj) is dict:
        return obj[name]
    if isinstance(obj, dict):
        return obj[name]
    if name.startswith("_") or not is_struct(obj):
        raise KeyError(name)
    try:
        return getattr(obj, name)
    except AttributeError:
        raise KeyError(name) from None


def resolve(obj: Any, steps: tuple[Step, ...]) -> tuple[Any, Any]:
    """Follow ``steps``; returns ``(parent, value)`` where parent holds the last named step."""
    parent = obj
    cur = obj
    for i, s in enumerate(steps):
        try:
            if isinstance(s, int):
                cur = cur[s]
            else:
                parent = cur
                cur = get_child(cur, s)
        except (KeyError, IndexError, TypeError):
            at = format_path(steps[:i + 1])
            if isinstance(s, int):
                n = len(cur) if hasattr(cur, "__len__") else 0
                raise FieldMissing(at, [f"{format_path(steps[:i])}[0..{n - 1}]"]) from None
            raise FieldMissing(at, [format_path([*steps[:i], c])
                                    for c in child_names(cur)]) from None
    return parent, cur


def lookup(obj: Any, names: tuple[str, ...]) -> Any:
    """``obj.names[0].names[1]...`` or None when any step is absent."""
    cur = obj
    for n in names:
        try:
            cur = get_child(cur, n)
        except KeyError:
            return None
    return cur


def stamp_ns(v: Any) -> int | None:
    """A time stamp as int ns: an int (ns), or an object with sec/nanosec (ROS 2),
    sec/nsec (Foxglove JSON) or seconds/nanos (``google.protobuf.Timestamp``)."""
    if v is None:
        return None
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return int(v)
    for s_name, n_name in (("sec", "nanosec"), ("sec", "nsec"), ("seconds", "nanos")):
        s = lookup(v, (s_name,))
        if s is not None:
            n = lookup(v, (n_name,))
            if n is not None:
                return int(s) * 1_000_000_000 + int(n)
    return None


def header_time_ns(parent: Any, root: Any) -> int | None:
    """Message time for ``time_source="header"``: the first of :data:`HEADER_FIELDS` found in
    the object holding the field, then in the message root."""
    for obj in (parent, root) if parent is not root else (root,):
        for names in HEADER_FIELDS:
            t = stamp_ns(lookup(obj, names))
            if t is not None:
                return t
    return None


def block_timing(parent: Any, root: Any) -> tuple[Any, float, float] | None:
    """Sample times of a block: ``(raw, mult, div)`` with offset_ns = raw * mult / div, where
    raw is the offset array or ``range(n)``; None when the convention finds no timing."""
    for obj in (parent, root) if parent is not root else (root,):
        for name, scale in OFFSET_FIELDS:
            v = lookup(obj, (name,))
            if v is not None and is_sequence(v) and len(v):
                return v, scale, 1.0
        r = lookup(obj, (RATE_FIELD,))
        if r is not None and is_number(r) and r > 0:
            return None, 1e9, float(r)
    return None


def flatten(obj: Any, prefix: tuple[Step, ...] = (), depth: int = 0
            ) -> Iterator[tuple[tuple[Step, ...], str, int, Any]]:
    """Numeric leaves of a decoded message: ``(steps, kind, length, parent)`` with kind
    ``"scalar"`` or ``"array"`` (length = elements); arrays of sub-messages are described by
    their first element."""
    if depth > 12:
        return
    for name in child_names(obj):
        try:
            v = get_child(obj, name)
        except KeyError:
            continue
        steps = (*prefix, name)
        if isinstance(v, bool) or is_number(v):
            yield steps, "scalar", 1, obj
        elif is_struct(v):
            yield from flatten(v, steps, depth + 1)
        elif isinstance(v, (bytes, bytearray, memoryview)):
            yield steps, "array", len(v), obj
        elif is_sequence(v):
            if len(v) and is_struct(v[0]):
                yield from flatten(v[0], (*steps, 0), depth + 1)
            elif len(v) == 0 or is_number(v[0]):
                yield steps, "array", len(v), obj


def close_first(name: str, available: list[str]) -> list[str]:
    """``available`` with the close matches of ``name`` first."""
    close = difflib.get_close_matches(name, available, n=5, cutoff=0.4)
    return close + [a for a in available if a not in close]
