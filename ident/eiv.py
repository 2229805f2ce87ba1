"""Errors in variables: the corrected score of the characteristic fit.

The twist integrated from two speed signals carries the integrated speed noise ``e``
(rad), which the drift spline removes only below its cut-off. Least squares of the torque
on a noisy twist is biased: for ``T = k·y`` the estimate is ``k·var(y)/(var(y) + var(e))``
(attenuation), and a record whose twist varies little against ``e`` (a slip clutch that
slips every second, so that each stuck stretch has its own offset) gives ``k`` several per
cent low.

The corrected score removes the bias to second order in ``e`` for any torque law. With
``F(θ; δ) = J(θ; y + δ·s)ᵀ·r(θ; y + δ·s)`` the least-squares score on a twist perturbed by
``±δ`` (``s`` alternates sign from sample to sample, so that a stuck stretch's offset does
not absorb it and a clutch memory that follows the smoothed twist is held), the expected
score at the true parameters on the observed twist is ``F(θ; 0) + (F(θ; σ_e) + F(θ; −σ_e))/2
− F(θ; 0)`` (a two-point average over ``e``), so the parameters solve

    ψ(θ) = 2·F(θ; 0) − (F(θ; σ_e) + F(θ; −σ_e))/2 = 0,

by Newton steps ``Δθ = −A⁻¹·ψ`` with ``A = 2·JᵀJ(0) − (JᵀJ(σ_e) + JᵀJ(−σ_e))/2``, the
same average of the normal matrix. For ``T = k·y`` one step gives the classical corrected
estimator ``k = Σy·T/(Σy² − n·σ_e²)`` exactly.

The twist error's variance comes from the least-squares residual: to first order
``E[r²] = σ_T² + E[ĝ·g]·σ_e²`` with ``g = ∂T/∂y`` the tangent stiffness (``ĝ`` at the
least-squares values) and ``σ_T²`` the telemetry noise variance, taken from the residual's
variogram at short lags (:func:`torque_noise_variance`: first-order noise beside a twist
error that is smooth at those lags). The caller refuses corrections that are too large to
be twist error (model error also fills the residual). Units: twist rad, torque N·m,
residuals in units of the record's torque noise scale.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

#: lags of the residual's variogram fitted by :func:`torque_noise_variance`, samples
VARIOGRAM_LAGS = 40
#: sample correlations tried for the telemetry noise beside a walk: at most 0.95 per lag, as
#: a noise closer to a walk than that cannot be told from the twist error's walk in 40 lags
WALK_RHO = np.linspace(0.0, 0.95, 96)


def torque_noise_variance(r: np.ndarray, segment: np.ndarray) -> float:
    """Variance of the torque noise in a residual (units of ``r`` squared).

    The residual's variogram ``γ(L) = ½·E[(r_{i+L} − r_i)²]`` at short lags is fitted by
    ``s²·(1 − ρ^L) + a·L²``: first-order (AR(1)) telemetry noise of variance ``s²`` and
    sample correlation ``ρ``, plus the twist error, which is smooth at these lags (its
    increments grow in proportion to the lag). Returns ``s²``. Lags never cross a segment.

    A noise variance at or above the residual's mean square is impossible: the variogram
    then grows linearly from the first lag (the twist error is a walk there, the integral of
    speed noise that is white at the lag), which that model reads as AR(1) noise with ρ → 1
    (linear-06 of the corpus: 293 against a mean square of 146, so no correction was made).
    Only then the variogram is fitted by ``s²·(1 − ρ^L) + b·L + a·L²`` (non-negative
    coefficients, ρ ≤ 0.95: :data:`WALK_RHO`). Not always, because beside a twist error in
    transition from smooth to walk (an integrated AR(1) of correlation time near the lags)
    the walk term takes part of an AR(1) noise of ρ = 0.9 and its variance comes out 40 %
    low (tests/ident/test_eiv.py), which would over-correct.
    """
    lags = np.arange(1, min(VARIOGRAM_LAGS, max(r.size // 50, 2)) + 1)
    gam = np.empty(lags.size)
    for i, lag in enumerate(lags):
        same = segment[lag:] == segment[:-lag]
        d = (r[lag:] - r[:-lag])[same]
        gam[i] = 0.5 * float(np.mean(d * d)) if d.size else np.nan
    ok = np.isfinite(gam)
    lf, gam = lags[ok].astype(float), gam[ok]
    if lf.size < 3:
        return float(np.var(r))
    best = (np.inf, float(np.var(r)))
    for rho in np.linspace(0.0, 0.99, 100):
        a = np.column_stack((1.0 - rho ** lf, lf * lf))
        coef, *_ = np.linalg.lstsq(a, gam, rcond=None)
        if coef[0] < 0 or coef[1] < 0:
            continue
        err = float(np.sum((a @ coef - gam) ** 2))
        if err < best[0]:
            best = (err, float(coef[0]))
    if best[1] < float(np.mean(r * r)):
        return best[1]
    from scipy.optimize import nnls

    best = (np.inf, best[1])
    for rho in WALK_RHO:
        a = np.column_stack((1.0 - rho ** lf, lf, lf * lf))
        coef, res = nnls(a, gam)
        err = float(res) ** 2
        if err < best[0]:
            best = (err, float(coef[0]))
    return best[1]


def twist_error_variance(r: np.ndarray, gain_ls: np.ndarray, gain: np.ndarray,
                         noise: float) -> float:
    """``σ_e²`` (rad²) from the least-squares residual ``r`` and the torque noise variance
    ``noise`` (both in the same units): ``(mean r² − noise)/mean(ĝ·g)``, with ``ĝ`` the
    least-squares tangent stiffness and ``g`` the current one (per radian, in the units of
    ``r``): at the least-squares solution ``E[r²] = σ_T² + E[ĝ·g]·σ_e²`` (the attenuated
    fit absorbs part of the error). 0 when the residual is at the noise level."""
    g2 = float(np.mean(gain_ls * gain))
    if not g2 > 0:
        return 0.0
    return max(float(np.mean(r * r)) - noise, 0.0) / g2


def corrected_step(score: Callable[[float], tuple[np.ndarray, np.ndarray]],
                   sigma_e: float) -> np.ndarray | None:
    """One Newton step ``Δθ`` of the corrected score.

    Parameters
    ----------
    score : callable
        ``score(δ) -> (F, JᵀJ)``: the projected least-squares score and normal matrix of the
        varied parameters on the twist perturbed by ``±δ`` (rad, alternating).
    sigma_e : float
        Twist error SD, rad.

    Returns
    -------
    ndarray or None
        The step, or ``None`` when the corrected normal matrix is not positive definite
        (the twist error swamps the twist) or the step is not finite.
    """
    f0, a0 = score(0.0)
    fp, ap = score(sigma_e)
    fm, am = score(-sigma_e)
    psi = 2.0 * f0 - 0.5 * (fp + fm)
    # the corrected score's own derivative: the same two-point average of JᵀJ
    jtj = 2.0 * a0 - 0.5 * (ap + am)
    try:
        np.linalg.cholesky(jtj)  # not positive definite: the error swamps the twist
        step = -np.linalg.solve(jtj, psi)
    except np.linalg.LinAlgError:
        return None
    return step if bool(np.all(np.isfinite(step))) else None
