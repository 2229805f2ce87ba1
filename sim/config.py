"""Driveline configuration: the TOML schema as plain dicts, validated into model objects.

This is the edge where a driveline engineer's description (own inertias, own stiffnesses,
speed ratios, angles in degrees, speeds in rev/min) becomes the SI model of
:mod:`sim.driveline` and :mod:`sim.excitation`. ``sim`` does no file I/O: the dicts come
from :func:`tomllib.loads` (:mod:`sim.presets`) or from :func:`pipelines.config.load_config`.
The schema is documented in ``docs/driveline-toml.md``.

Every problem raises :class:`~sim.errors.ConfigError` with the field path
(``inertia[1].inertia``, ``shaft[0].backlash.gap_deg``), what was expected and what was
found; unknown keys are refused with the list of known ones (typos are caught, not ignored).

Unit rules: values are SI (rad, rad/s, N·m, N·m/rad, N·m·s/rad, kg·m², s, Hz for
frequencies). Angles may instead be given with the suffix ``_deg``, speeds with ``_rpm``
(rev/min) and torques with ``_kNm``; giving both forms of one value is an error.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, cast

from sim.driveline import Driveline, Inertia, Segment, Shaft
from sim.elements import (
    Arrangement,
    Backlash,
    Element,
    Form,
    FreePlay,
    Hardening,
    HookesJoint,
    Overrun,
    SlipClutch,
)
from sim.errors import ConfigError
from sim.excitation import (
    Chirp,
    Constant,
    Excitation,
    Harmonic,
    Impacts,
    RandomBand,
    Role,
    Series,
    SpeedRamp,
    SpeedSeries,
)
from sim.units import RPM_TO_RAD_S

# -- quantities: accepted key suffixes and their factor to SI ---------------------------------
DEG = math.pi / 180.0

ANGLE: dict[str, float] = {"": 1.0, "_deg": DEG}
SPEED: dict[str, float] = {"": 1.0, "_rpm": RPM_TO_RAD_S}
TORQUE: dict[str, float] = {"": 1.0, "_kNm": 1e3}
PLAIN: dict[str, float] = {"": 1.0}
#: unit shown in messages for a value given with a suffix
_SUFFIX_UNIT = {"_deg": "deg", "_rpm": "rev/min", "_kNm": "kN·m"}
_UNIT = {id(ANGLE): "rad", id(SPEED): "rad/s", id(TORQUE): "N·m"}

#: elements a shaft table may hold (sub-tables of ``[[shaft]]``)
ELEMENTS = ("backlash", "freeplay", "overrun", "slip", "hardening", "hooke")
#: excitation types of ``[[excitation]]``
EXCITATION_TYPES = ("constant", "harmonic", "chirp", "random", "impacts", "series",
                    "speed-ramp", "speed-series")

Method = Literal["linear", "log"]

_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.\-]*$")
#: inertia names that would collide with the measured-channel columns
_RESERVED = ("in", "out")


def _typename(v: object) -> str:
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, int):
        return "an integer"
    if isinstance(v, float):
        return "a number"
    if isinstance(v, str):
        return f"the string {v!r}"
    if isinstance(v, list | tuple):
        return "an array"
    if isinstance(v, Mapping):
        return "a table"
    return type(v).__name__


class _Table:
    """One TOML table being read: checks unknown keys, tracks its field path."""

    def __init__(self, data: object, path: str, source: str,
                 keys: Mapping[str, Mapping[str, float]], what: str,
                 elements: Iterable[str] = ()):
        if not isinstance(data, Mapping):
            raise ConfigError(f"expected a table ({what}), found {_typename(data)}",
                              field=path, source=source)
        self.data: Mapping[str, Any] = data
        self.path = path
        self.source = source
        known = [base + suffix for base, kinds in keys.items() for suffix in kinds]
        for key in data:
            if key not in known:
                close = difflib.get_close_matches(str(key), known, n=1, cutoff=0.6)
                maybe = f" (did you mean {close[0]!r}?)" if close else ""
                elems = list(elements)
                plain = [k for k in known if k not in elems]
                listing = (f"known elements: {', '.join(elems)}; other keys: "
                           if elems else "known keys: ") + ", ".join(plain)
                kind = "element or key" if elems else "key"
                raise ConfigError(f"unknown {kind} {key!r} in {what}{maybe}; {listing}",
                                  field=self._at(str(key)), source=source)

    def _at(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def error(self, message: str, key: str) -> ConfigError:
        return ConfigError(message, field=self._at(key), source=self.source)

    def has(self, base: str, kinds: Mapping[str, float] = PLAIN) -> bool:
        return any(base + s in self.data for s in kinds)

    def _pick(self, base: str, kinds: Mapping[str, float]) -> tuple[str, Any, float] | None:
        given = [base + s for s in kinds if base + s in self.data]
        if len(given) > 1:
            raise self.error(f"give one of {' or '.join(given)}, not both", base)
        if not given:
            return None
        key = given[0]
        return key, self.data[key], kinds[key[len(base):]]

    def number(self, base: str, kinds: Mapping[str, float] = PLAIN, *, unit: str = "",
               default: float | None = None, required: bool = False,
               check: str | None = None, allow_inf: bool = False) -> float:
        """A number in SI; ``check`` is ``"positive"``, ``"nonneg"`` or ``None``."""
        unit = unit or _UNIT.get(id(kinds), "")
        picked = self._pick(base, kinds)
        if picked is None:
            if required or default is None:
                alts = " or ".join(base + s for s in kinds)
                raise self.error(f"missing: give {alts}" + (f" ({unit})" if unit else ""),
                                 base)
            return default
        key, value, factor = picked
        unit = _SUFFIX_UNIT.get(key[len(base):], unit)
        return factor * _as_number(value, self, key, unit, check, allow_inf)

    def integer(self, key: str, *, default: int | None = None, minimum: int | None = None
                ) -> int | None:
        if key not in self.data:
            return default
        v = self.data[key]
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(f"expected an integer, found {_typename(v)}", key)
        if minimum is not None and v < minimum:
            raise self.error(f"expected an integer ≥ {minimum}, found {v}", key)
        return v

    def string(self, key: str, *, default: str | None = None,
               choices: Iterable[str] | None = None) -> str:
        if key not in self.data:
            if default is None:
                raise self.error("missing: a string is required", key)
            return default
        v = self.data[key]
        if not isinstance(v, str):
            raise self.error(f"expected a string, found {_typename(v)}", key)
        if choices is not None:
            options = list(choices)
            if v not in options:
                close = difflib.get_close_matches(v, options, n=1, cutoff=0.6)
                maybe = f" (did you mean {close[0]!r}?)" if close else ""
                raise self.error(f"expected one of {', '.join(map(repr, options))}, "
                                 f"found {v!r}{maybe}", key)
        return v

    def array(self, base: str, kinds: Mapping[str, float] = PLAIN, *, unit: str = "",
              check: str | None = None) -> list[float] | None:
        unit = unit or _UNIT.get(id(kinds), "")
        picked = self._pick(base, kinds)
        if picked is None:
            return None
        key, value, factor = picked
        unit = _SUFFIX_UNIT.get(key[len(base):], unit)
        if not isinstance(value, list):
            raise self.error(f"expected an array of numbers, found {_typename(value)}", key)
        return [factor * _as_number(v, self, f"{key}[{i}]", unit, check, False)
                for i, v in enumerate(value)]


def _as_number(value: object, tbl: _Table, key: str, unit: str, check: str | None,
               allow_inf: bool) -> float:
    u = f" ({unit})" if unit else ""
    if isinstance(value, str) and allow_inf and value.strip().lower() in ("inf", "infinity"):
        value = math.inf
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise tbl.error(f"expected a number{u}, found {_typename(value)}", key)
    v = float(value)
    if math.isnan(v):
        raise tbl.error(f"expected a number{u}, found NaN", key)
    if math.isinf(v) and not allow_inf:
        raise tbl.error(f"expected a finite number{u}, found {v}", key)
    if check == "positive" and not v > 0:
        raise tbl.error(f"must be positive{u}, found {v:g}", key)
    if check == "nonneg" and v < 0:
        raise tbl.error(f"must be ≥ 0{u}, found {v:g}", key)
    return v


def _name(tbl: _Table, what: str) -> str:
    name = tbl.string("name", default="")
    if not name:
        raise tbl.error(f"every {what} needs a name (used in result columns and references)",
                        "name")
    if not _NAME.match(name):
        raise tbl.error(f"name {name!r} must be letters, digits, '_', '-' or '.' "
                        "(it becomes part of result column names)", "name")
    return name


def _list_of_tables(data: Mapping[str, Any], key: str, source: str) -> list[Any]:
    v = data.get(key, [])
    if isinstance(v, Mapping):  # a single [inertia] instead of [[inertia]]
        raise ConfigError(f"expected an array of tables ([[{key}]]), found a single table "
                          f"([{key}])", field=key, source=source)
    if not isinstance(v, list):
        raise ConfigError(f"expected an array of tables ([[{key}]]), found {_typename(v)}",
                          field=key, source=source)
    return v


# -- driveline --------------------------------------------------------------------------------
TOP_KEYS: dict[str, Mapping[str, float]] = {
    "name": PLAIN, "description": PLAIN, "reference": PLAIN, "speed": SPEED, "drive": PLAIN,
    "measured_shaft": PLAIN, "inertia": PLAIN, "shaft": PLAIN, "excitation": PLAIN,
    "fleet": PLAIN,
}
INERTIA_KEYS: dict[str, Mapping[str, float]] = {
    "name": PLAIN, "inertia": PLAIN, "ratio": PLAIN, "speed": SPEED, "description": PLAIN,
}
SHAFT_KEYS: dict[str, Mapping[str, float]] = {
    "name": PLAIN, "form": PLAIN, "ratio": PLAIN, "segments": PLAIN, "k": PLAIN, "c": PLAIN,
    "description": PLAIN, **{e: PLAIN for e in ELEMENTS},
}
SEGMENT_KEYS: dict[str, Mapping[str, float]] = {
    "name": PLAIN, "k": PLAIN, "c": PLAIN, "ratio": PLAIN,
}
ELEMENT_KEYS: dict[str, dict[str, Mapping[str, float]]] = {
    "backlash": {"gap": ANGLE, "total_play": ANGLE},
    "freeplay": {"gap": ANGLE},
    "overrun": {"pitch": ANGLE, "teeth": PLAIN},
    "slip": {"torque": TORQUE, "breakaway": TORQUE},
    "hardening": {"k1": PLAIN},
    "hooke": {"angle": ANGLE, "arrangement": PLAIN, "angle2": ANGLE, "phase": ANGLE,
              "split": PLAIN},
}


def _inertia(raw: object, i: int, source: str, speed: float) -> Inertia:
    t = _Table(raw, f"inertia[{i}]", source, INERTIA_KEYS, "an [[inertia]] table")
    name = _name(t, "inertia")
    if name in _RESERVED:
        raise t.error(f"inertia name {name!r} is reserved (it would collide with the "
                      "measured channels speed_in/speed_out)", "name")
    inertia = t.number("inertia", unit="kg·m², own value", required=True, check="positive")
    if t.has("ratio") and t.has("speed", SPEED):
        raise t.error("give the speed ratio or the part's own speed, not both", "ratio")
    if t.has("speed", SPEED):
        ratio = t.number("speed", SPEED, check="positive") / speed
    else:
        ratio = t.number("ratio", unit="own speed / reference speed", default=1.0,
                         check="positive")
    return Inertia(name, inertia, ratio)


def _segment(raw: object, path: str, source: str, ratio: float) -> Segment:
    t = _Table(raw, path, source, SEGMENT_KEYS, "a shaft segment")
    t.string("name", default="")
    return Segment(
        k=t.number("k", unit="N·m/rad, own value", required=True, check="positive"),
        c=t.number("c", unit="N·m·s/rad, own value", default=0.0, check="nonneg"),
        ratio=t.number("ratio", unit="own speed / reference speed", default=ratio,
                       check="positive"),
    )


def _element(kind: str, raw: object, path: str, source: str) -> Element | HookesJoint:
    t = _Table(raw, path, source, ELEMENT_KEYS[kind], f"a {kind} element")
    if kind == "backlash":
        if t.has("gap", ANGLE) and t.has("total_play", ANGLE):
            raise t.error("give the half-width gap or the total_play, not both", "gap")
        if t.has("total_play", ANGLE):
            return Backlash(0.5 * t.number("total_play", ANGLE, check="nonneg"))
        return Backlash(t.number("gap", ANGLE, required=True, check="nonneg"))
    if kind == "freeplay":
        return FreePlay(t.number("gap", ANGLE, required=True, check="nonneg"))
    if kind == "overrun":
        if t.has("pitch", ANGLE) and t.has("teeth"):
            raise t.error("give the ratchet pitch or the number of teeth, not both", "pitch")
        teeth = t.integer("teeth", minimum=1)
        if teeth is not None:
            return Overrun(2.0 * math.pi / teeth)
        return Overrun(t.number("pitch", ANGLE, default=math.inf, check="nonneg",
                                allow_inf=True))
    if kind == "slip":
        ts = t.number("torque", TORQUE, required=True, check="positive")
        tb = t.number("breakaway", TORQUE, default=ts, check="positive")
        if tb < ts:
            raise t.error(f"breakaway torque {tb:g} N·m must be at least the slip torque "
                          f"{ts:g} N·m", "breakaway")
        return SlipClutch(ts, None if not t.has("breakaway", TORQUE) else tb)
    if kind == "hardening":
        return Hardening(t.number("k1", unit="N·m/rad²", required=True, check="nonneg"))
    # hooke
    angle = t.number("angle", ANGLE, required=True)
    if not abs(angle) < math.pi / 2:
        raise t.error("joint angle must lie strictly between -90° and 90°", "angle")
    arrangement = t.string("arrangement", default="single",
                           choices=("single", "in-phase", "out-of-phase"))
    if arrangement == "single" and t.has("angle2", ANGLE):
        raise t.error("angle2 is the second joint of a pair: set arrangement = 'in-phase' "
                      "or 'out-of-phase'", "angle2")
    angle2 = t.number("angle2", ANGLE, default=angle if arrangement != "single" else 0.0)
    if not abs(angle2) < math.pi / 2:
        raise t.error("joint angle must lie strictly between -90° and 90°", "angle2")
    return HookesJoint(angle=angle, arrangement=cast(Arrangement, arrangement),
                       angle2=angle2, phase=t.number("phase", ANGLE, default=0.0),
                       split=t.integer("split", minimum=1))


def _shaft(raw: object, j: int, source: str) -> Shaft:
    path = f"shaft[{j}]"
    t = _Table(raw, path, source, SHAFT_KEYS, "a [[shaft]] table", elements=ELEMENTS)
    name = _name(t, "shaft")
    form = t.string("form", default="physical", choices=("physical", "paper"))
    ratio = t.number("ratio", unit="speed ratio of the element values", default=1.0,
                     check="positive")
    if "segments" in t.data and (t.has("k") or t.has("c")):
        raise t.error("give either k, c (one segment) or a segments array, not both", "k")
    if "segments" in t.data:
        raw_segs = t.data["segments"]
        if not isinstance(raw_segs, list) or not raw_segs:
            raise t.error("expected a non-empty array of segment tables "
                          "[{ k = ..., c = ... }, ...]", "segments")
        segs = [_segment(s, f"{path}.segments[{i}]", source, ratio)
                for i, s in enumerate(raw_segs)]
    elif t.has("k"):
        segs = [_segment({key: t.data[key] for key in ("k", "c") if key in t.data},
                         path, source, ratio)]
    else:
        raise t.error("missing: give the shaft stiffness k (N·m/rad) and damping c, or a "
                      "segments array", "k")
    elements: list[Element] = []
    hooke: HookesJoint | None = None
    for kind in ELEMENTS:
        if kind in t.data:
            e = _element(kind, t.data[kind], f"{path}.{kind}", source)
            if isinstance(e, HookesJoint):
                hooke = e
            else:
                elements.append(e)
    kinds = {type(e) for e in elements}
    if Backlash in kinds and FreePlay in kinds:
        raise t.error("backlash cannot be combined with freeplay in one shaft (a dead band "
                      "and a one-sided gap: give one of them; backlash + overrun is allowed)",
                      "backlash")
    if hooke is not None:
        if elements:
            raise t.error("a shaft with a Hooke's joint carries linear segments only; put "
                          "the non-linear elements in another shaft", "hooke")
        if len(segs) == 1:  # split the one segment in two halves of the same series value
            s = segs[0]
            segs = [Segment(2 * s.k, 2 * s.c, s.ratio), Segment(2 * s.k, 2 * s.c, s.ratio)]
        if hooke.split is not None and not hooke.split < len(segs):
            raise t.error(f"split must leave at least one of the {len(segs)} segments after "
                          f"the joint (1..{len(segs) - 1}), found {hooke.split}",
                          "hooke.split")
        if sum(s.c for s in segs) <= 0:
            raise t.error("a shaft with a Hooke's joint needs damping c > 0 on at least one "
                          "side of the joint", "c")
    shaft = Shaft(name, tuple(segs), tuple(elements), form=cast(Form, form),
                  ratio=ratio, hooke=hooke)
    if shaft.slip is not None and form == "physical" and shaft.c <= 0:
        raise t.error("a slip clutch in series with the shaft spring needs shaft damping "
                      "c > 0 (the slip rate follows from the damper)", "c")
    return shaft


def _index(t: _Table, key: str, names: list[str], what: str, default: int) -> int:
    if key not in t.data:
        return default
    v = t.data[key]
    if isinstance(v, str):
        if v not in names:
            close = difflib.get_close_matches(v, names, n=1, cutoff=0.6)
            maybe = f" (did you mean {close[0]!r}?)" if close else ""
            raise t.error(f"unknown {what} {v!r}{maybe}; the driveline has "
                          f"{', '.join(names)}", key)
        return names.index(v)
    if isinstance(v, int) and not isinstance(v, bool):
        if not 0 <= v < len(names):
            raise t.error(f"{what} index {v} out of range 0..{len(names) - 1}", key)
        return v
    raise t.error(f"expected the name of a {what}, found {_typename(v)}", key)


def driveline_from_dict(data: Mapping[str, Any], source: str = "<dict>") -> Driveline:
    """Build and validate a driveline from the TOML schema (a parsed document).

    Parameters
    ----------
    data : mapping
        The document: top-level ``name``, ``speed``/``speed_rpm`` (reference-shaft speed,
        rad/s or rev/min, default 540 rev/min), ``drive`` (inertia name, default the first),
        ``measured_shaft`` (shaft name, default the last), ``[[inertia]]`` and ``[[shaft]]``
        arrays; ``[[excitation]]`` and ``[fleet]`` are allowed and read elsewhere.
    source : str
        File name or preset the data came from, for error messages.

    Returns
    -------
    Driveline
        Referred to the reference shaft as in :mod:`sim.driveline`.

    Raises
    ------
    ConfigError
        Naming the field path and what was expected.
    """
    top = _Table(data, "", source, TOP_KEYS, "the driveline file")
    name = top.string("name", default="driveline")
    for key in ("description", "reference"):
        top.string(key, default="")
    speed = top.number("speed", SPEED, default=540.0 * RPM_TO_RAD_S, check="positive")
    raw_in = _list_of_tables(data, "inertia", source)
    raw_sh = _list_of_tables(data, "shaft", source)
    if len(raw_in) < 2:
        raise ConfigError(f"a driveline needs at least two [[inertia]] tables, found "
                          f"{len(raw_in)}", field="inertia", source=source)
    inertias = [_inertia(r, i, source, speed) for i, r in enumerate(raw_in)]
    shafts = [_shaft(r, j, source) for j, r in enumerate(raw_sh)]
    if len(shafts) != len(inertias) - 1:
        missing = "missing shaft" if len(shafts) < len(inertias) - 1 else "too many shafts"
        raise ConfigError(
            f"{missing}: a chain of {len(inertias)} inertias needs {len(inertias) - 1} "
            f"[[shaft]] table(s) (shaft j joins inertia j and j+1), found {len(shafts)}",
            field=f"shaft[{len(shafts)}]" if len(shafts) < len(inertias) - 1 else
            f"shaft[{len(inertias) - 1}]", source=source)
    for kind, names in (("inertia", [i.name for i in inertias]),
                        ("shaft", [s.name for s in shafts])):
        for i, nm in enumerate(names):
            if nm in names[:i]:
                raise ConfigError(f"duplicate name {nm!r} (also {kind}[{names.index(nm)}])",
                                  field=f"{kind}[{i}].name", source=source)
    drive = _index(top, "drive", [i.name for i in inertias], "inertia", 0)
    measured = _index(top, "measured_shaft", [s.name for s in shafts], "shaft",
                      len(shafts) - 1)
    d = Driveline(tuple(inertias), tuple(shafts), name=name, speed=speed, drive=drive,
                  measured_shaft=measured)
    from sim.model import compile_model

    try:  # the kernel's own checks, for anything not caught above
        compile_model(d)
    except ConfigError as exc:
        raise ConfigError(str(exc), field=None, source=source) from exc
    return d


# -- excitation -------------------------------------------------------------------------------
_COMMON: dict[str, Mapping[str, float]] = {"type": PLAIN, "role": PLAIN, "target": PLAIN,
                                           "description": PLAIN}
EXCITATION_KEYS: dict[str, dict[str, Mapping[str, float]]] = {
    "constant": {"torque": TORQUE},
    "harmonic": {"mean": TORQUE, "amplitude": TORQUE, "frequency": PLAIN, "phase": ANGLE},
    "chirp": {"mean": TORQUE, "amplitude": TORQUE, "f0": PLAIN, "f1": PLAIN,
              "duration": PLAIN, "method": PLAIN},
    "random": {"mean": TORQUE, "rms": TORQUE, "f_lo": PLAIN, "f_hi": PLAIN, "seed": PLAIN,
               "dt": PLAIN},
    "impacts": {"n": PLAIN, "peak": TORQUE, "width": ANGLE, "mean": TORQUE, "phase": ANGLE,
                "ratio": PLAIN},
    "series": {"time": PLAIN, "dt": PLAIN, "torque": TORQUE},
    "speed-ramp": {"speed0": SPEED, "speed1": SPEED, "t0": PLAIN, "t1": PLAIN},
    "speed-series": {"time": PLAIN, "dt": PLAIN, "speed": SPEED},
}


def _samples(t: _Table, base: str, kinds: Mapping[str, float]) -> tuple[Any, Any]:
    import numpy as np

    values = t.array(base, kinds)
    if values is None:
        raise t.error(f"missing: give {' or '.join(base + s for s in kinds)} (an array)", base)
    if len(values) < 2:
        raise t.error("a series needs at least two samples", base)
    if "time" in t.data and "dt" in t.data:
        raise t.error("give either time (an array, s) or dt (s), not both", "time")
    if "time" in t.data:
        time = t.array("time", unit="s")
        assert time is not None
        if len(time) != len(values):
            raise t.error(f"time has {len(time)} samples, {base} has {len(values)}", "time")
    else:
        dt = t.number("dt", unit="s, sample interval", required=True, check="positive")
        time = [i * dt for i in range(len(values))]
    return np.asarray(time, dtype=float), np.asarray(values, dtype=float)


def _source(raw: object, k: int, d: Driveline, source: str) -> Excitation:
    path = f"excitation[{k}]"
    if not isinstance(raw, Mapping):
        raise ConfigError(f"expected an [[excitation]] table, found {_typename(raw)}",
                          field=path, source=source)
    pre = _Table({"type": raw.get("type")} if "type" in raw else {}, path, source, _COMMON,
                 "an [[excitation]] table")
    kind = pre.string("type", choices=EXCITATION_TYPES) if "type" in raw else ""
    if not kind:
        raise pre.error(f"missing: give type = one of {', '.join(EXCITATION_TYPES)}", "type")
    keys = dict(EXCITATION_KEYS[kind])
    keys.update(_COMMON if not kind.startswith("speed") else
                {"type": PLAIN, "target": PLAIN, "description": PLAIN})
    t = _Table(raw, path, source, keys, f"a {kind!r} excitation")
    t.string("description", default="")
    names = [i.name for i in d.inertias]
    target: str | None = None
    if "target" in t.data:
        target = t.string("target")
        if target not in names:
            close = difflib.get_close_matches(target, names, n=1, cutoff=0.6)
            maybe = f" (did you mean {close[0]!r}?)" if close else ""
            raise t.error(f"unknown inertia {target!r}{maybe}; the driveline has "
                          f"{', '.join(names)}", "target")
    role = t.string("role", default="drive" if kind == "constant" else "load",
                    choices=("drive", "load"))
    r = cast(Role, role)
    hz = "Hz"
    if kind == "constant":
        return Constant(t.number("torque", TORQUE, required=True), r, target)
    if kind == "harmonic":
        return Harmonic(
            mean=t.number("mean", TORQUE, default=0.0),
            amplitude=t.number("amplitude", TORQUE, required=True),
            frequency=t.number("frequency", unit=hz, required=True, check="positive"),
            phase=t.number("phase", ANGLE, default=0.0),
            role=r, target=target)
    if kind == "chirp":
        return Chirp(
            mean=t.number("mean", TORQUE, default=0.0),
            amplitude=t.number("amplitude", TORQUE, required=True),
            f0=t.number("f0", unit=hz, required=True, check="positive"),
            f1=t.number("f1", unit=hz, required=True, check="positive"),
            duration=t.number("duration", unit="s", required=True, check="positive"),
            method=cast(Method, t.string("method", default="linear",
                                         choices=("linear", "log"))),
            role=r, target=target)
    if kind == "random":
        f_lo = t.number("f_lo", unit=hz, required=True, check="nonneg")
        f_hi = t.number("f_hi", unit=hz, required=True, check="positive")
        if f_hi <= f_lo:
            raise t.error(f"f_hi ({f_hi:g} Hz) must exceed f_lo ({f_lo:g} Hz)", "f_hi")
        dt = t.number("dt", unit="s", required=True, check="positive") \
            if "dt" in t.data else None
        return RandomBand(
            mean=t.number("mean", TORQUE, default=0.0),
            rms=t.number("rms", TORQUE, required=True, check="nonneg"),
            f_lo=f_lo, f_hi=f_hi, seed=t.integer("seed", default=0, minimum=0) or 0,
            dt=dt, role=r, target=target)
    if kind == "impacts":
        n = t.integer("n", minimum=1)
        if n is None:
            raise t.error("missing: give n, the number of blades or tines per revolution",
                          "n")
        width = t.number("width", ANGLE, required=True, check="positive")
        if width > 2 * math.pi / n:
            raise t.error(f"the pulse width must not exceed the spacing 2π/n = "
                          f"{360.0 / n:g}°, found {math.degrees(width):g}°", "width")
        return Impacts(
            n=n, peak=t.number("peak", TORQUE, required=True), width=width,
            mean=t.number("mean", TORQUE, default=0.0),
            phase=t.number("phase", ANGLE, default=0.0),
            ratio=t.number("ratio", default=1.0, check="positive") if "ratio" in t.data
            else None,
            role=r, target=target)
    if kind == "series":
        time, torque = _samples(t, "torque", TORQUE)
        return Series(time, torque, r, target)
    if kind == "speed-ramp":
        t0 = t.number("t0", unit="s", default=0.0, check="nonneg")
        t1 = t.number("t1", unit="s", required=True, check="nonneg")
        if t1 < t0:
            raise t.error(f"ramp end t1 = {t1:g} s must not precede t0 = {t0:g} s", "t1")
        return SpeedRamp(speed0=t.number("speed0", SPEED, required=True),
                         speed1=t.number("speed1", SPEED, required=True),
                         t0=t0, t1=t1, target=target)
    time, speed = _samples(t, "speed", SPEED)
    return SpeedSeries(time, speed, target)


def excitation_from_dict(data: Mapping[str, Any] | list[Any], driveline: Driveline,
                         source: str = "<dict>") -> list[Excitation]:
    """Build and validate the excitation of a driveline from ``[[excitation]]`` tables.

    Parameters
    ----------
    data : mapping or list
        The whole document (its ``excitation`` array is read) or the array itself. Each
        table has a ``type`` (``constant``, ``harmonic``, ``chirp``, ``random``,
        ``impacts``, ``series``, ``speed-ramp``, ``speed-series``), an optional ``role``
        (``drive`` / ``load``) and ``target`` (inertia name), and the fields of the
        matching :mod:`sim.excitation` class. Torques N·m on the reference shaft (or
        ``*_kNm``), frequencies Hz, angles rad (or ``*_deg``), speeds rad/s (or ``*_rpm``).
    driveline : Driveline
        The driveline the excitation acts on (for the inertia names).
    source : str
        File name or preset, for error messages.

    Returns
    -------
    list of Excitation
    """
    if isinstance(data, Mapping):
        items = _list_of_tables(data, "excitation", source)
    elif isinstance(data, list):
        items = data
    else:
        raise ConfigError(f"expected an array of [[excitation]] tables, found "
                          f"{_typename(data)}", field="excitation", source=source)
    out = [_source(raw, k, driveline, source) for k, raw in enumerate(items)]
    ramps = [e.target or driveline.inertias[driveline.drive].name for e in out
             if isinstance(e, SpeedRamp | SpeedSeries)]
    for name in set(ramps):
        if ramps.count(name) > 1:
            raise ConfigError(f"two prescribed speeds on inertia {name!r}",
                              field="excitation", source=source)
    return out


# -- fleet ------------------------------------------------------------------------------------
FLEET_KEYS: dict[str, Mapping[str, float]] = {
    "engine": PLAIN, "engine_inertia": PLAIN, "engine_ratio": PLAIN, "shaft": PLAIN,
    "k": PLAIN, "description": PLAIN,
}


def _range(t: _Table, key: str, unit: str) -> tuple[float, float] | None:
    if key not in t.data:
        return None
    v = t.data[key]
    if isinstance(v, int | float) and not isinstance(v, bool):
        x = _as_number(v, t, key, unit, "positive", False)
        return (x, x)
    values = t.array(key, unit=unit, check="positive")
    if values is None or len(values) != 2:
        raise t.error(f"expected a range [low, high] ({unit}) or one number", key)
    lo, hi = values
    if hi < lo:
        raise t.error(f"range [low, high] must not decrease, found [{lo:g}, {hi:g}]", key)
    return (lo, hi)


def fleet_from_dict(data: Mapping[str, Any], driveline: Driveline,
                    source: str = "<dict>") -> dict[str, Any]:
    """Validate the optional ``[fleet]`` table: ranges over a tractor fleet (MODEL.md §2, §7).

    Returns a dict with ``engine`` (inertia name, default the drive inertia),
    ``engine_ratio`` (speed ratio n_e, default that inertia's ratio), ``shaft`` (shaft
    name, default the measured shaft) and, when given, ``engine_inertia`` (own kg·m²) and
    ``k`` (referred N·m/rad) as ``(low, high)`` tuples. Empty when there is no table.
    """
    raw = data.get("fleet")
    if raw is None:
        return {}
    t = _Table(raw, "fleet", source, FLEET_KEYS, "the [fleet] table")
    inames = [i.name for i in driveline.inertias]
    snames = [s.name for s in driveline.shafts]
    e = _index(t, "engine", inames, "inertia", driveline.drive)
    s = _index(t, "shaft", snames, "shaft", driveline.measured_shaft)
    out: dict[str, Any] = {
        "engine": inames[e],
        "engine_ratio": t.number("engine_ratio", unit="engine speed / reference speed",
                                 default=driveline.inertias[e].ratio, check="positive"),
        "shaft": snames[s],
    }
    ei = _range(t, "engine_inertia", "kg·m², own value")
    if ei is not None:
        out["engine_inertia"] = ei
    k = _range(t, "k", "N·m/rad, referred")
    if k is not None:
        out["k"] = k
    if "description" in t.data:
        out["description"] = t.string("description")
    return out


# -- the whole document -----------------------------------------------------------------------
@dataclass(frozen=True)
class DrivelineConfig:
    """A validated driveline file: the model, its default excitation and fleet ranges.

    Attributes
    ----------
    driveline : Driveline
        The referred driveline.
    excitation : tuple of Excitation
        The default excitation (``[[excitation]]``), possibly empty.
    fleet : dict
        The validated ``[fleet]`` table (:func:`fleet_from_dict`), empty when absent.
    source : str
        The file path or ``preset:<name>``.
    description : str
        Free text of the file's ``description``.
    """

    driveline: Driveline
    excitation: tuple[Excitation, ...] = ()
    fleet: dict[str, Any] = field(default_factory=dict)
    source: str = "<dict>"
    description: str = ""

    @property
    def name(self) -> str:
        """The driveline name."""
        return self.driveline.name


def config_from_dict(data: Mapping[str, Any], source: str = "<dict>") -> DrivelineConfig:
    """Validate a whole parsed driveline document (driveline, excitation, fleet).

    Parameters
    ----------
    data : mapping
        The parsed TOML document.
    source : str
        File name or preset, for error messages and :attr:`DrivelineConfig.source`.
    """
    d = driveline_from_dict(data, source)
    desc = data.get("description", "")
    return DrivelineConfig(
        driveline=d,
        excitation=tuple(excitation_from_dict(data, d, source)),
        fleet=fleet_from_dict(data, d, source),
        source=source,
        description=desc if isinstance(desc, str) else "",
    )
