"""The errors-in-variables correction (:mod:`ident.eiv`) against closed forms."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

from ident.eiv import corrected_step, torque_noise_variance, twist_error_variance


def _line(n: int = 200_000, k: float = 5000.0, sd_y: float = 4e-3, sd_e: float = 1.2e-3,
          sd_n: float = 3.0, seed: int = 1):
    rng = np.random.default_rng(seed)
    y = rng.standard_normal(n) * sd_y
    t = k * y + rng.standard_normal(n) * sd_n
    return t, y + rng.standard_normal(n) * sd_e


def test_corrected_step_is_the_classical_corrected_estimator():
    """For T = k·y the corrected score's root is Σy·T / (Σy² − n·σ_e²) exactly (the law is
    linear, so one Newton step from any k lands on it)."""
    t, y = _line()
    n, se = t.size, 1.2e-3

    def score(d: float, k: float) -> tuple[np.ndarray, np.ndarray]:
        alt = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
        yy = y + d * alt
        r = t - k * yy
        jac = -yy[:, None]
        return jac.T @ r, jac.T @ jac

    k0 = float(y @ t / (y @ y))  # least squares: attenuated
    step = corrected_step(lambda d: score(d, k0), se)
    assert step is not None
    expected = float(y @ t / (y @ y - n * se**2))
    assert k0 + step[0] == pytest.approx(expected, rel=1e-9)
    assert k0 < 0.93 * 5000.0  # the attenuation the correction removes (8 %)
    assert k0 + step[0] == pytest.approx(5000.0, rel=0.01)


def test_twist_error_variance_from_the_least_squares_residual():
    t, y = _line()
    k_ls = float(y @ t / (y @ y))
    r = t - k_ls * y
    # E[r²] = σ_n² + k_ls·k·σ_e² with the true k
    s2e = twist_error_variance(r, np.full(r.size, k_ls), np.full(r.size, 5000.0), 9.0)
    assert np.sqrt(s2e) == pytest.approx(1.2e-3, rel=0.02)
    assert twist_error_variance(r, np.zeros(3), np.zeros(3), 9.0) == 0.0
    assert twist_error_variance(np.ones(4), np.ones(4), np.ones(4), 2.0) == 0.0


@pytest.mark.parametrize("rho", [0.0, 0.6, 0.9])
def test_torque_noise_variance_separates_ar1_noise_from_a_smooth_error(rho: float):
    """AR(1) noise of SD 2 beside a smooth (integrated) error of larger variance."""
    rng = np.random.default_rng(3)
    n = 100_000
    noise = lfilter([1.0], [1.0, -rho], rng.standard_normal(n) * 2.0 * np.sqrt(1 - rho**2))
    smooth = np.cumsum(lfilter([1.0], [1.0, -0.98], rng.standard_normal(n))) * 0.02
    smooth -= np.convolve(smooth, np.ones(2001) / 2001, mode="same")  # a high-passed walk
    seg = np.zeros(n, dtype=np.int64)
    s2 = torque_noise_variance(noise + smooth, seg)
    assert np.var(smooth) > np.var(noise)
    assert np.sqrt(s2) == pytest.approx(2.0, rel=0.1)


def test_torque_noise_variance_keeps_lags_inside_segments():
    rng = np.random.default_rng(4)
    a = rng.standard_normal(5000)
    b = rng.standard_normal(5000) + 100.0  # a level jump between the segments
    seg = np.r_[np.zeros(5000, np.int64), np.ones(5000, np.int64)]
    assert torque_noise_variance(np.r_[a, b], seg) == pytest.approx(1.0, rel=0.1)


def _smooth_model_noise(r: np.ndarray) -> float:
    """The smooth-error model alone (s²·(1 − ρ^L) + a·L², lags 1-40), re-derived here."""
    lags = np.arange(1, 41)
    gam = np.array([0.5 * np.mean((r[k:] - r[:-k]) ** 2) for k in lags])
    best = (np.inf, np.nan)
    for rho in np.linspace(0.0, 0.99, 100):
        a = np.column_stack((1.0 - rho ** lags, lags.astype(float) ** 2))
        c, *_ = np.linalg.lstsq(a, gam, rcond=None)
        if c[0] >= 0 and c[1] >= 0 and np.sum((a @ c - gam) ** 2) < best[0]:
            best = (float(np.sum((a @ c - gam) ** 2)), float(c[0]))
    return best[1]


@pytest.mark.parametrize("rho", [0.0, 0.5])
def test_torque_noise_variance_beside_a_walk_read_as_noise(rho: float):
    """AR(1) noise of SD 1 beside a twist error that is a walk from the first lag (the
    integral of white speed noise, high-passed at 201 samples, as a short drift spline
    would): the smooth-error model reads the walk as noise of ρ → 1 whose variance
    exceeds the residual's mean square, an impossible value (linear-06 of the corpus). The
    walk term then gives a possible one, still above the true noise (a smaller correction
    than the truth asks, never a larger one)."""
    rng = np.random.default_rng(5)
    n = 100_000
    noise = lfilter([1.0], [1.0, -rho], rng.standard_normal(n) * np.sqrt(1 - rho**2))
    walk = np.cumsum(rng.standard_normal(n)) * 1.5
    walk -= np.convolve(walk, np.ones(201) / 201, mode="same")
    r = (noise + walk)[5000:-5000]
    ms = float(np.mean(r * r))
    assert _smooth_model_noise(r) > ms
    s2 = torque_noise_variance(r, np.zeros(r.size, dtype=np.int64))
    assert 1.0 <= s2 < 0.5 * ms


@pytest.mark.parametrize("rho", [0.0, 0.6, 0.9])
def test_torque_noise_variance_is_the_smooth_model_where_possible(rho: float):
    """Where the smooth-error model's noise is below the residual's mean square, it is
    the estimate, unchanged."""
    rng = np.random.default_rng(3)
    n = 50_000
    noise = lfilter([1.0], [1.0, -rho], rng.standard_normal(n) * 2.0 * np.sqrt(1 - rho**2))
    walk = np.cumsum(rng.standard_normal(n)) * 0.6
    walk -= np.convolve(walk, np.ones(2001) / 2001, mode="same")
    r = noise + walk
    ref = _smooth_model_noise(r)
    assert ref < np.mean(r * r)
    assert torque_noise_variance(r, np.zeros(n, dtype=np.int64)) == pytest.approx(ref,
                                                                                 rel=1e-9)
