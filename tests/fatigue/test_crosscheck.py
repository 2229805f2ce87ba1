"""Cross-checks against the `rainflow` and `fatpack` packages on seeded random series.

Conventions: `rainflow.extract_cycles` is ASTM three-point with half-cycle residue and the
same endpoint/plateau rules, so it must agree exactly (values, means, counts, indices, order).
fatpack quantises reversals into k classes and joins the residue; we therefore feed it our
exact turning points (`find_rainflow_cycles` on reversals, no quantisation) and compare its
closed cycles and residue with our four-point result, and its residue pass
(`concatenate_reversals`) with our residue="repeated" policy.
"""

import fatpack
import numpy as np
import pytest
import rainflow as rf

from ident import fatigue as F


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("integer", [False, True])  # integer steps create plateaus and ties
def test_equals_rainflow_package(seed, integer):
    rng = np.random.default_rng(seed)
    steps = rng.integers(-3, 4, 3000) if integer else rng.standard_normal(3000)
    x = np.cumsum(steps).astype(float)
    ref = list(rf.extract_cycles(x))
    c = F.rainflow(x)
    got = list(zip(c.range, c.mean, c.count, c.start_index, c.end_index, strict=True))
    assert got == [tuple(r) for r in ref]


@pytest.mark.parametrize("seed", range(5))
def test_fourpoint_equals_fatpack_on_exact_reversals(seed):
    x = np.cumsum(np.random.default_rng(seed).standard_normal(5000))
    tp = F.turning_points(x)
    cyc, res = fatpack.find_rainflow_cycles(tp.value)
    c = F.rainflow(x, method="fourpoint", residue="discard")
    np.testing.assert_array_equal(np.c_[c.from_value, c.to_value], cyc)  # same arithmetic
    np.testing.assert_array_equal(c.residue.value, res)
    # The join of residue + residue is re-examined for turning points by our turning-point
    # rules; fatpack's concatenate_reversals (0.7.8) keeps the wrong point in two of its four
    # join cases (it drops the extreme instead of the intermediate point), so the reference
    # second pass is fatpack's cycle finder on the correctly joined reversals.
    joined = F.turning_points(np.concatenate((res, res))).value
    rep_ref, _ = fatpack.find_rainflow_cycles(joined)
    rep = F.rainflow(x, method="fourpoint", residue="repeated")
    extra = rep.kind == 2
    np.testing.assert_array_equal(
        np.sort(np.abs(np.diff(rep_ref, axis=1)).ravel()), np.sort(rep.range[extra]))


@pytest.mark.parametrize("k", [16, 64])
def test_fourpoint_equals_fatpack_on_its_quantised_reversals(k):
    # fatpack's default path quantises into k classes (many exact ties); on its own
    # reversals our four-point closed cycles and residue must match it exactly.
    x = np.cumsum(np.random.default_rng(7).standard_normal(20000))
    rev, _ = fatpack.find_reversals(x, k=k)
    cyc, res = fatpack.find_rainflow_cycles(rev)
    c = F.rainflow(rev, method="fourpoint", residue="discard")
    np.testing.assert_array_equal(np.c_[c.from_value, c.to_value], cyc)
    np.testing.assert_array_equal(c.residue.value, res)
