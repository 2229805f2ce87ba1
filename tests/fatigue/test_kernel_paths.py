"""The fast exact kernel (blocked, branch-free staging) equals the general sample-by-sample one."""

import numpy as np
import pytest

from ident.fatigue import _kernel as K
from ident.fatigue._engine import _outputs


def _run(fast: bool, x: np.ndarray, method: int, chunk: int) -> list[np.ndarray]:
    si, sf = K.new_state()
    cap = x.size + 8
    stk = (np.empty(cap), np.empty(cap, np.int64), np.empty(cap))
    out = _outputs(cap)
    scratch = K.scratch()
    for k in range(0, x.size, chunk):
        part = x[k:k + chunk]
        if fast:
            K.scan_exact(part, np.zeros(1), False, k, method, si, sf, *stk, *out, *scratch)
        else:
            K.scan(part, np.zeros(1), False, k, 0.0, method, si, sf, *stk, *out)
    K.finish(method, False, si, sf, *stk, *out)
    nout, top = int(si[K.I_NOUT]), int(si[K.I_TOP])
    return [a[:nout] for a in (out[0], out[1], out[2], out[3], out[6])] + [stk[1][:top]]


@pytest.mark.parametrize("method", [0, 1, 2])
@pytest.mark.parametrize("chunk", [K.BLOCK - 1, K.BLOCK + 3, 10 * K.BLOCK])
@pytest.mark.parametrize("quantum", [0.0, 1.0])  # 1.0: plateaus everywhere, incl. block edges
def test_fast_equals_general(method, chunk, quantum):
    x = np.cumsum(np.random.default_rng(11).standard_normal(5 * K.BLOCK + 17))
    if quantum:
        x = np.round(x / quantum) * quantum
    x[K.BLOCK - 2:K.BLOCK + 2] = x[K.BLOCK - 2]  # a plateau across the first block edge
    for a, b in zip(_run(True, x, method, chunk), _run(False, x, method, chunk), strict=True):
        np.testing.assert_array_equal(a, b)


def test_all_finite():
    x = np.arange(10.0)
    assert K.all_finite(x)
    for bad in (np.nan, np.inf, -np.inf):
        y = x.copy()
        y[7] = bad
        assert not K.all_finite(y)
    assert K.all_finite(np.array([np.finfo(float).max, -np.finfo(float).max, 5e-324]))
