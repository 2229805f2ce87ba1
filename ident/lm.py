"""Bounded Levenberg-Marquardt on the normal equations, for tall residual vectors.

The dynamic fit has ~10⁵ residuals and ~10-30 parameters; a trust-region step by SVD of the
Jacobian (``scipy.optimize.least_squares`` with ``tr_solver="exact"``) costs about 20× more
than forming JᵀJ, so this solver works on JᵀJ (p×p) and Jᵀr only. Bounds are handled by an
active set: a variable at a bound whose gradient points outwards is frozen for that step,
and every trial point is clipped into the box. Marquardt's diagonal scaling makes the step
invariant to the parameters' units.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass
class LMResult:
    """Outcome of :func:`levenberg_marquardt` (fields as in ``scipy.optimize.OptimizeResult``).

    ``status``: 1 relative cost change below ``ftol``, 2 step below ``xtol``, 3 scaled
    gradient below ``gtol``, 0 evaluation budget exhausted, −1 no descent possible (damping
    diverged).
    """

    x: np.ndarray
    fun: np.ndarray
    jac: np.ndarray
    cost: float
    nfev: int
    njev: int
    status: int
    message: str

    @property
    def success(self) -> bool:
        """True when a convergence criterion was met."""
        return self.status > 0


def levenberg_marquardt(fun: Callable[[np.ndarray], np.ndarray],
                        jac: Callable[[np.ndarray], np.ndarray], x0: np.ndarray,
                        lb: np.ndarray, ub: np.ndarray, *, typical: np.ndarray | None = None,
                        max_nfev: int = 100, ftol: float = 1e-9, xtol: float = 1e-8,
                        gtol: float = 1e-10) -> LMResult:
    """Minimise ½‖fun(x)‖² subject to lb ≤ x ≤ ub.

    Parameters
    ----------
    fun, jac : callable
        Residual vector and its Jacobian (``jac`` is always called right after ``fun`` at the
        same point, so it may reuse a cached residual).
    x0, lb, ub : ndarray
        Start and bounds (may be infinite).
    typical : ndarray, optional
        Typical magnitude of each variable, for the step criterion
        ``|Δx_i| ≤ xtol·(|x_i| + typical_i)``.
    max_nfev : int
        Budget of residual evaluations (Jacobians not counted).
    """
    lb = np.asarray(lb, dtype=float)
    ub = np.asarray(ub, dtype=float)
    x = np.clip(np.asarray(x0, dtype=float), lb, ub)
    typ = np.ones_like(x) if typical is None else np.asarray(typical, dtype=float)
    r = fun(x)
    cost = float(r @ r)
    nfev, njev = 1, 1
    j = jac(x)
    j_current = True
    lam = 1e-3
    status, message = 0, "evaluation budget exhausted"
    while nfev < max_nfev:
        a = j.T @ j
        gr = j.T @ r
        d = np.diag(a).copy()
        d[d <= 0] = 1.0
        free = ~(((x <= lb) & (gr > 0)) | ((x >= ub) & (gr < 0)))
        if not np.any(free) or float(np.max(np.abs(gr[free]) / np.sqrt(d[free]))) <= (
                gtol * np.sqrt(max(cost, 1e-300))):
            status, message = 3, "scaled gradient below gtol"
            break
        af = a[np.ix_(free, free)]
        accepted = False
        while nfev < max_nfev:
            step = np.zeros_like(x)
            try:
                step[free] = -np.linalg.solve(af + lam * np.diag(d[free]), gr[free])
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            xn = np.clip(x + step, lb, ub)
            dxs = xn - x
            pred = -float(2.0 * dxs @ gr + dxs @ (a @ dxs))  # predicted decrease of ‖r‖²
            rn = fun(xn)
            nfev += 1
            cn = float(rn @ rn)
            if np.isfinite(cn) and cn < cost:
                accepted = True
                rel = (cost - cn) / cost
                dx = xn - x
                x, r, cost = xn, rn, cn
                j_current = False
                lam = max(lam / 3.0, 1e-12)
                if rel < ftol and pred <= ftol * cn:
                    status, message = 1, "relative cost change below ftol"
                elif np.all(np.abs(dx) <= xtol * (np.abs(x) + typ)):
                    status, message = 2, "step below xtol"
                break
            lam *= 4.0
            if lam > 1e16:
                status, message = -1, "no descent direction (damping diverged)"
                break
        if not accepted or status != 0:
            if status == 0 and not accepted and nfev >= max_nfev:
                message = "evaluation budget exhausted"
            break
        j = jac(x)
        j_current = True
        njev += 1
    if not j_current:
        # the Jacobian at the returned point (the last one was taken before the last step)
        fun(x)
        j = jac(x)
        njev += 1
    return LMResult(x=x, fun=r, jac=j, cost=0.5 * cost, nfev=nfev, njev=njev, status=status,
                    message=message)
