"""Unit conversion at the edges: recorded units → SI (rad, rad/s, N·m).

Only the channel map and the CLIs convert; everything inside works in SI.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from sim.errors import ConfigError

if TYPE_CHECKING:
    import numpy as np

#: unit spellings → (quantity, factor to SI)
_UNITS: dict[str, tuple[str, float]] = {}


def _add(quantity: str, factor: float, *names: str) -> None:
    for n in names:
        _UNITS[n.lower()] = (quantity, factor)


_add("torque", 1.0, "N·m", "N.m", "Nm", "N m", "N*m", "newton metre", "newton meter")
_add("torque", 1000.0, "kN·m", "kN.m", "kNm", "kN m", "kN*m")
_add("torque", 1e-3, "mN·m", "mNm")
_add("speed", math.pi / 30.0, "rpm", "rev/min", "r/min", "1/min", "min-1", "min^-1")
_add("speed", 1.0, "rad/s", "rad s-1", "rad/sec")
_add("speed", math.pi / 180.0, "deg/s", "°/s")
_add("speed", 2.0 * math.pi, "rev/s", "rps", "Hz")
_add("angle", 1.0, "rad", "radian", "radians")
_add("angle", math.pi / 180.0, "deg", "°", "degree", "degrees")
_add("angle", 2.0 * math.pi, "rev", "revolution", "revolutions", "turn", "turns")

#: the quantity of each canonical channel
CHANNEL_QUANTITY = {
    "torque": "torque", "load_torque": "torque", "drive_torque": "torque",
    "speed_in": "speed", "speed_out": "speed",
    "angle_in": "angle", "angle_out": "angle",
}
SI_UNIT = {"torque": "N·m", "speed": "rad/s", "angle": "rad"}


def known_units(quantity: str) -> list[str]:
    """Accepted spellings of units of a quantity ("torque", "speed" or "angle")."""
    return [n for n, (q, _f) in _UNITS.items() if q == quantity]


def si_factor(unit: str, quantity: str, where: str = "unit") -> float:
    """Factor that converts a value in ``unit`` to the SI unit of ``quantity``.

    Raises
    ------
    ConfigError
        When the unit is unknown or measures another quantity (naming ``where``).
    """
    key = unit.strip().lower()
    if key not in _UNITS:
        raise ConfigError(
            f"unit {unit!r} is not known; for {quantity} use one of "
            f"{', '.join(sorted(set(known_units(quantity))))}", field=where)
    q, f = _UNITS[key]
    if q != quantity:
        raise ConfigError(
            f"unit {unit!r} measures {q}, but this channel is a {quantity} (expected one of "
            f"{', '.join(sorted(set(known_units(quantity))))})", field=where)
    return f


#: plausible 99th percentiles of |value| of a driveline channel in SI, referred to the
#: p.t.o. shaft: (below: too small, above: too big). A p.t.o. turns at 540-1000 rpm (57-105
#: rad/s) and an engine at up to 2 500 rpm (262 rad/s); a p.t.o. shaft carries up to a few
#: kN·m (100 kW at 540 rpm: 1.8 kN·m)
PLAUSIBLE = {"speed": (0.0, 400.0), "torque": (2.0, 50_000.0)}


def plausibility(channel: str, si_values: np.ndarray, unit: str) -> str | None:
    """A warning when a channel's values do not fit its declared ``unit`` (the values in SI,
    referred): p.t.o. speeds above 400 rad/s (3 800 rpm) or torques whose 99th percentile
    of |T| lies below 2 N·m or above 50 kN·m; None when they fit (or say nothing)."""
    import numpy as np

    q = CHANNEL_QUANTITY.get(channel)
    if q not in PLAUSIBLE:
        return None
    v = np.asarray(si_values, dtype=float)
    if v.size > 50_000:  # a percentile needs no million samples: every k-th of them
        v = v[:: v.size // 50_000]
    v = np.abs(v)
    v = v[np.isfinite(v)]
    if v.size < 10 or not np.any(v > 0):
        return None
    p = float(np.percentile(v, 99))
    lo, hi = PLAUSIBLE[q]
    if q == "speed" and p > hi:
        return (f"{channel}: values up to {p:.4g} rad/s ({p * 30 / math.pi:.4g} rpm) when read "
                f"as {unit!r}: no p.t.o. or engine turns that fast; are they rpm declared as "
                "rad/s (or the ratio missing)?")
    if q == "torque" and p > hi:
        return (f"{channel}: |T| up to {p / 1000:.4g} kN·m when read as {unit!r}: more than a "
                "p.t.o. shaft carries; are they N·m declared as kN·m?")
    if q == "torque" and p < lo:
        return (f"{channel}: |T| only up to {p:.3g} N·m when read as {unit!r}: far below a "
                "p.t.o. shaft's load; are they kN·m declared as N·m?")
    return None
