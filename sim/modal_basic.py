"""Minimal linear eigen-analysis used inside ``sim`` (the full modal analysis is
:mod:`sim.modal`)."""

from __future__ import annotations

import numpy as np

from sim.driveline import Driveline


def linear_natural(driveline: Driveline) -> tuple[np.ndarray, np.ndarray]:
    """Natural frequencies (Hz) and damping ratios of the elastic modes, ascending.

    The rigid-body (zero) modes are excluded; non-linear elements are linearised in contact.
    """
    m, c, k = driveline.matrices()
    n = driveline.n
    minv = np.diag(1.0 / np.diag(m))
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -minv @ k
    a[n:, n:] = -minv @ c
    lam = np.linalg.eigvals(a)
    scale = max(1.0, float(np.max(np.abs(lam))))
    # elastic, oscillatory modes: drop the rigid-body pair (|λ| ≈ 0) and keep one of each pair
    lam = lam[(np.abs(lam) > 1e-6 * scale) & (np.imag(lam) > 0)]
    wn = np.abs(lam)
    zeta = -np.real(lam) / wn
    order = np.argsort(wn)
    return wn[order] / (2 * np.pi), zeta[order]
