"""Names, units and candidate element sets of the identification (MODEL.md section 3).

Every estimator works with lmfit ``Parameters`` named as below, in SI units, referred to the
reference (p.t.o.) shaft, so that results, reports and the driveline TOML speak one language.
No imports: the CLI builds its choices from it at once.
"""

from __future__ import annotations

#: parameter name → (unit, description)
PARAMETERS: dict[str, tuple[str, str]] = {
    "k": ("N·m/rad", "shaft stiffness"),
    "c": ("N·m·s/rad", "shaft damping"),
    "backlash": ("rad", "backlash γ0, half-width of the dead band (total play 2·γ0)"),
    "freeplay": ("rad", "free play before the spring engages"),
    "overrun": ("", "overrun clutch present (1) or not (0)"),
    "slip_torque": ("N·m", "slip torque of the overload clutch"),
    "breakaway_torque": ("N·m", "breakaway torque of the overload clutch"),
    "k1": ("N·m/rad²", "hardening coefficient (tangent stiffness k + k1·|y|)"),
    "torque_offset": ("N·m", "zero offset of the torque transducer (seen where the shaft "
                      "carries no torque: an open backlash, an overrunning clutch)"),
    "I1": ("kg·m²", "referred drive-side (tractor) inertia"),
    "I2": ("kg·m²", "referred machine-side inertia"),
    "twist_offset": ("rad", "static deflection: twist at t = 0 not seen by speed integration"),
    "twist_drift": ("rad/s", "drift of the integrated twist (speed-sensor mismatch)"),
    "twist_scale": ("", "relative scale error of the drive-side speed sensor"),
    "pitch": ("rad", "ratchet tooth pitch of the overrun clutch (0 sprag, inf memory)"),
}

#: the candidate models (element sets) and the element parameters each one adds
MODELS: dict[str, tuple[str, ...]] = {
    "linear": (),
    "backlash": ("backlash",),
    "overrun": (),
    "freeplay-overrun": ("freeplay",),
    "slip": ("slip_torque",),
    "hardening": ("k1",),
}


def unit_of(name: str) -> str:
    """Unit of a parameter (empty for dimensionless or unknown names)."""
    return PARAMETERS.get(name, ("", ""))[0]
