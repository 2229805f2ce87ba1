"""What a record says about its own noise: the white-noise SD and the quantisation step.

Both are measured from the samples; nothing is assumed about the sensor.
"""

from __future__ import annotations

import numpy as np


def _mad_sd(x: np.ndarray, order: int, var_factor: float) -> float:
    """Robust SD of white noise from the MAD of the ``order``-th differences, whose
    variance is ``var_factor``·σ²; differences across a NaN are left out."""
    if x.size < order + 3:
        return 0.0
    d = np.diff(x, order)
    if not np.isfinite(d).all():
        d = d[np.isfinite(d)]
        if d.size < 3:
            return 0.0
    mad = float(np.median(np.abs(d - np.median(d))))
    return 1.4826 * mad / float(np.sqrt(var_factor))


def noise_scale(x: np.ndarray) -> float:
    """Noise standard deviation of a sampled signal from its second differences (robust MAD).

    White noise of standard deviation σ gives second differences of standard deviation
    σ·√6; a smooth signal sampled fast adds little to them. Units of ``x``; differences
    across a NaN are left out.
    """
    return _mad_sd(x, 2, 6.0)


def noise_scale3(x: np.ndarray) -> float:
    """Noise standard deviation from the third differences (robust MAD): white noise of SD
    σ gives third differences of SD σ·√20. It suppresses a smooth signal more than
    :func:`noise_scale` does, so the two agree on a record whose sample-to-sample changes
    are noise, and this one is lower where the signal reaches them."""
    return _mad_sd(x, 3, 20.0)


def quantisation_step(x: np.ndarray) -> float:
    """The step of the grid the finite values of ``x`` sit on (a DBC signal's scale, an
    ADC's LSB), in the units of ``x``; 0 when they sit on none (e.g. values interpolated
    onto a time grid) or there are fewer than three distinct values.

    The step is the smallest difference of the sorted distinct values, accepted when every
    difference is a whole multiple of it (to 0.1 % of the step).
    """
    v = np.asarray(x, dtype=float)
    u = np.unique(v[np.isfinite(v)])
    if u.size < 3:
        return 0.0
    d = np.diff(u)
    q = float(d.min())
    if not q > 0.0:
        return 0.0
    r = d / q
    return q if bool(np.all(np.abs(r - np.round(r)) < 1e-3)) else 0.0


def correlation_time(r: np.ndarray, max_lag: int = 200, cut: float = 0.05) -> float:
    """Integrated autocorrelation time of a residual, samples (1 for white noise).

    ``τ = 1 + 2·Σ ρ_k`` over the lags before the sample autocorrelation ``ρ_k`` first falls
    below ``cut`` (at most ``max_lag``; the first 100 000 samples serve). ``n/τ`` is the
    number of independent samples of a correlated series; unlike the AR(1) form
    ``(1 + ρ1)/(1 − ρ1)`` it counts the slow part of the correlation (a twist error that
    wanders over tenths of a second), not only the first lag's.

    Parameters
    ----------
    r : ndarray
        Residual (any unit), finite.
    max_lag : int
        Largest lag summed, samples.
    cut : float
        The sum stops at the first lag whose autocorrelation is below this.

    Returns
    -------
    float
        τ ≥ 1, samples.
    """
    r = np.asarray(r, dtype=float)[:100_000]
    n = r.size
    rr = r - r.mean()
    den = float(rr @ rr)
    if den <= 0 or n <= 50:
        return 1.0
    lags = min(max_lag, n // 10)
    acf = np.array([float(rr[:-k] @ rr[k:]) / den for k in range(1, lags + 1)])
    below = np.flatnonzero(acf < cut)
    m = int(below[0]) if below.size else lags
    return max(1.0 + 2.0 * float(np.sum(acf[:m])), 1.0)
