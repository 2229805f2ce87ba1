"""The hardening spring's stiffness at the record's operating point.

k of the hardening law T = k·z + ½·k1·z·|z| is its stiffness at zero twist. On a torque that
never reverses, the record cannot separate k from the torque transducer's zero offset b
(``docs/identification-decisions.md``, "Hardening k and the transducer zero"): a zero
offset moves the fitted k to √(k² − 2·s·k1·b), s the torque's sign. What the record does
determine is the tangent stiffness along the measured twist, and in particular at the
static twist z̄ that carries the record's mean measured torque T̄:

    k_op = k + k1·|z̄| = √(k² + 2·k1·|T̄|)

The zero offset moves T̄ by b and k² by −2·s·k1·b, so k_op does not move at all. It is the
small-signal stiffness of the linearised model at the operating point, the one the model
natural frequency is computed with.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ident.result import Z95


def operating_stiffness(k: float, k1: float, mean_torque: float,
                        cov: np.ndarray | None = None, calibration: float = 0.0
                        ) -> dict[str, Any]:
    """Tangent stiffness of the hardening law at the static twist of the mean torque.

    Parameters
    ----------
    k : float
        Stiffness at zero twist, N·m/rad.
    k1 : float
        Hardening coefficient, N·m/rad² (tangent stiffness k + k1·|z|).
    mean_torque : float
        The record's mean measured torque T̄, N·m (transducer zero included: k_op does not
        depend on it, see the module's text).
    cov : ndarray, optional
        2 × 2 covariance of (k, k1), (N·m/rad)², N·m/rad·N·m/rad², (N·m/rad²)².
    calibration : float
        Relative standard uncertainty of the torque calibration (k_op scales with the
        gain), added in quadrature.

    Returns
    -------
    dict
        ``value`` (N·m/rad), ``stderr`` and ``ci95`` (N·m/rad; ``None`` without a
        covariance), ``twist_rad`` (the static twist z̄ in the law's coordinates, rad,
        of the torque's sign) and ``mean_torque_Nm``.

    Raises
    ------
    ValueError
        A non-finite input, k ≤ 0 or k1 < 0.
    """
    if not all(math.isfinite(x) for x in (k, k1, mean_torque)):
        raise ValueError(f"operating stiffness: k = {k}, k1 = {k1}, mean torque = "
                         f"{mean_torque} N·m must be finite")
    if k <= 0 or k1 < 0:
        raise ValueError(f"operating stiffness: expected k > 0 and k1 ≥ 0, found k = {k:g} "
                         f"N·m/rad, k1 = {k1:g} N·m/rad²")
    ta = abs(mean_torque)
    kop = math.sqrt(k * k + 2.0 * k1 * ta)
    # |z̄| = 2·|T̄| / (k + k_op): the root of ½·k1·z² + k·z = |T̄| without cancellation
    z = math.copysign(2.0 * ta / (k + kop), mean_torque)
    out: dict[str, Any] = {"value": kop, "stderr": None, "ci95": None, "twist_rad": z,
                           "mean_torque_Nm": float(mean_torque)}
    if cov is None:
        return out
    c = np.asarray(cov, dtype=float)
    if c.shape != (2, 2) or not np.all(np.isfinite(c)):
        raise ValueError(f"operating stiffness: expected a finite 2 × 2 covariance of "
                         f"(k, k1), found shape {c.shape}")
    g = np.array([k / kop, ta / kop])  # ∂k_op/∂k, ∂k_op/∂k1 (T̄ is measured, not fitted)
    var = float(g @ c @ g) + (calibration * kop) ** 2
    if var < 0:
        return out
    se = math.sqrt(var)
    out.update(stderr=se, ci95=(kop - Z95 * se, kop + Z95 * se))
    return out
