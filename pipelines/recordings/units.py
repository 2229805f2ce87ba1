"""Unit conversion at the edges: recorded units → SI (rad, rad/s, N·m).

Only the channel map and the CLIs convert; everything inside works in SI.
"""

from __future__ import annotations

import math

from sim.errors import ConfigError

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
