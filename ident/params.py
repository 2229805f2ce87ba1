"""Names, units and candidate element sets of the identification (MODEL.md section 3).

Every estimator works with lmfit ``Parameters`` named as below, in SI units, referred to the
reference (p.t.o.) shaft, so that results, reports and the driveline TOML speak one language.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import lmfit
import numpy as np

from sim.errors import PtoidError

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


@dataclass
class EstimatorOutput:
    """What one estimator (characteristic or dynamic fit) returns for one model.

    Attributes
    ----------
    model : str
        A key of :data:`MODELS`.
    estimator : str
        ``"characteristic"`` or ``"dynamic"``.
    params : lmfit.Parameters
        Final parameters (values, bounds, ``vary``, ``stderr`` when available).
    residual : ndarray
        Weighted residual vector at the solution (measurement minus model, stacked over the
        fitted channels, each divided by its noise scale).
    measured, predicted : dict of str → ndarray
        Per fitted channel, the data and the model output (SI units) on the fit samples.
    n_data : int
        Number of residuals.
    n_free : int
        Number of varied parameters.
    success : bool
        Whether the optimiser converged (and the solution passed the sanity checks).
    message : str
        The optimiser's message, or why the model is unidentifiable.
    nfev : int
        Function evaluations.
    covar : ndarray or None
        Covariance of the varied parameters (order of ``var_names``), if estimable.
    var_names : list of str
        Names of the varied parameters.
    extra : dict
        Estimator-specific diagnostics (e.g. segments, smoothing schedule, time per stage).
    """

    model: str
    estimator: str
    params: lmfit.Parameters
    residual: np.ndarray
    measured: dict[str, np.ndarray]
    predicted: dict[str, np.ndarray]
    n_data: int
    n_free: int
    success: bool
    message: str
    nfev: int = 0
    covar: np.ndarray | None = None
    var_names: list[str] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def chisqr(self) -> float:
        """Sum of squared weighted residuals."""
        return float(np.sum(self.residual**2))

    @property
    def bic(self) -> float:
        """Bayesian information criterion n·ln(χ²/n) + ln(n)·k (lmfit's definition)."""
        n = max(self.n_data, 1)
        return float(n * np.log(max(self.chisqr, 1e-300) / n) + np.log(n) * self.n_free)

    @property
    def aic(self) -> float:
        """Akaike information criterion n·ln(χ²/n) + 2·k."""
        n = max(self.n_data, 1)
        return float(n * np.log(max(self.chisqr, 1e-300) / n) + 2 * self.n_free)


class IdentificationError(PtoidError, ValueError):
    """The data cannot support the requested identification (names what is missing or
    unidentifiable); a user error, printed by the CLI without a traceback."""
