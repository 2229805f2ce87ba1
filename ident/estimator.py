"""What one estimator returns for one candidate model (:class:`EstimatorOutput`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # lmfit (with scipy.stats) is imported by the estimators, not by a result
    import lmfit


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
