"""Streaming counter: chunk invariance on long seeded series, result() mid-stream, merge."""

import numpy as np
import pytest

from ident import fatigue as F


@pytest.mark.parametrize("chunk", [1, 7, 1000, 65536])
def test_chunks_equal_batch_long_series(chunk):
    x = np.cumsum(np.random.default_rng(3).standard_normal(200_000))
    whole = F.rainflow(x)
    c = F.RainflowCounter()
    for k in range(0, x.size, chunk):
        c.process(x[k:k + chunk])
    part = c.result()
    np.testing.assert_array_equal(part.start_index, whole.start_index)  # exact, not approx
    np.testing.assert_array_equal(part.from_value, whole.from_value)
    np.testing.assert_array_equal(part.count, whole.count)


def test_result_mid_stream_does_not_disturb_state():
    x = np.cumsum(np.random.default_rng(4).standard_normal(5000))
    c = F.RainflowCounter()
    c.process(x[:2500])
    early = c.result()
    c.process(x[2500:])
    late = c.result()
    np.testing.assert_array_equal(late.start_index, F.rainflow(x).start_index)
    np.testing.assert_array_equal(early.start_index, F.rainflow(x[:2500]).start_index)


def test_merge_counts_independent_files():
    rng = np.random.default_rng(5)
    a, b = np.cumsum(rng.standard_normal(3000)), np.cumsum(rng.standard_normal(2000))
    ca, cb = F.RainflowCounter().process(a), F.RainflowCounter().process(b)
    m = ca.merge(cb).result()
    assert m.total_count == F.rainflow(a).total_count + F.rainflow(b).total_count
    assert set(m.segment.tolist()) == {0, 1}
    assert m.n_samples == 5000
    with pytest.raises(ValueError, match="different settings"):
        ca.merge(F.RainflowCounter(method="fourpoint"))


def test_turning_point_detector_chunks():
    x = np.round(np.cumsum(np.random.default_rng(6).standard_normal(3000)))
    d = F.TurningPointDetector()
    for k in range(0, 3000, 333):
        d.process(x[k:k + 333])
    np.testing.assert_array_equal(d.result().index, F.turning_points(x).index)


def test_time_is_carried():
    x = np.array([0.0, 2, 1, 3, 0])
    t = 10 + np.arange(5) * 0.5
    c = F.rainflow(x, t)
    np.testing.assert_array_equal(c.start_time, t[c.start_index])
    assert c.residue.time is not None
