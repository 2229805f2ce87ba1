"""One BLAS thread inside the fitters.

The fitters' linear algebra is many small products (Gram matrices of a few columns, dot
products of 10⁵ samples). A threaded BLAS gains nothing on them and, on a busy 2-core
machine, loses up to 100× to thread contention; the fitters therefore run with one BLAS
thread (threadpoolctl), whatever the caller's setting.
"""

from __future__ import annotations

from threadpoolctl import threadpool_limits as _limits


def threadpool_limits(n: int = 1) -> _limits:
    """Context manager limiting BLAS/OpenMP pools to ``n`` threads."""
    return _limits(limits=n)
