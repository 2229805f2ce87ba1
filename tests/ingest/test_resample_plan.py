"""Linear resampling through a shared :class:`LinearPlan` gives the values the former
one-channel code gave, bit for bit (the reference below is that code)."""

from __future__ import annotations

import numpy as np
import pytest

from pipelines.recordings.resample import linear_plan, resample


def reference_linear(t: np.ndarray, v: np.ndarray, g: np.ndarray, max_gap: float
                     ) -> np.ndarray:
    out = np.full(g.size, np.nan)
    j = np.searchsorted(t, g, side="right") - 1
    inside = (j >= 0) & (g <= t[-1])
    jj = np.clip(j, 0, t.size - 2) if t.size > 1 else np.zeros_like(j)
    exact = inside & (t[np.clip(j, 0, t.size - 1)] == g)
    out[exact] = v[np.clip(j, 0, t.size - 1)[exact]]
    if t.size > 1:
        between = inside & ~exact & (j <= t.size - 2)
        t0 = t[jj]
        t1 = t[jj + 1]
        span = (t1 - t0).astype(float)
        ok = between & (span <= max_gap) & (span > 0)
        w = np.where(ok, (g - t0) / np.where(span > 0, span, 1.0), 0.0)
        vi = v[jj] + w * (v[jj + 1] - v[jj])
        out[ok] = vi[ok]
    return out


@pytest.mark.parametrize("seed", range(6))
def test_shared_plan_equals_the_reference(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 3000))
    t = np.cumsum(rng.integers(1, 3_000_000, n)).astype(np.int64) + int(rng.integers(0, 10**6))
    if seed % 2:
        t[n // 3:] += 50_000_000  # a gap
    g = np.arange(int(t[0]) - 5_000_000, int(t[-1]) + 5_000_000, 1_000_000, dtype=np.int64)
    if seed == 3 and n > 10:
        g[5] = t[4]  # grid times on samples
        g.sort()
    gap = float(rng.choice([2e6, 5e6, 1e9]))
    plan = linear_plan(t, g, gap)
    for _ in range(3):  # the channels of one message
        v = rng.normal(size=n)
        v[rng.random(n) < 0.02] = np.nan
        want = reference_linear(t, v, g, gap)
        for p in (plan, None):
            got, valid = resample(t, v, g, max_gap=gap, plan=p)
            assert np.array_equal(got, want, equal_nan=True)
            assert np.array_equal(valid, np.isfinite(want))


@pytest.mark.parametrize("kind", ["ordered", "duplicates", "backwards"])
def test_clean_order_with_the_checks_is_the_same(kind: str) -> None:
    from pipelines.recordings.resample import check_times, clean_order

    rng = np.random.default_rng(1)
    t = np.cumsum(rng.integers(1, 1000, 500)).astype(np.int64)
    if kind == "duplicates":
        t[100] = t[99]
    elif kind == "backwards":
        t[200], t[201] = t[201], t[200]
    v = rng.normal(size=t.size)
    a = clean_order(t, v)
    b = clean_order(t, v, check_times(t))
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert (a[0] is t) == (kind == "ordered")
