"""Gap-aware resampling: no extrapolation, no bridging, hold for states, anti-alias."""

from __future__ import annotations

import numpy as np
import pytest

from pipelines.recordings.resample import anti_alias, check_times, clean_order, resample

MS = 1_000_000  # ns


def test_linear_interpolation_is_exact_for_a_line() -> None:
    t = np.array([0, 10, 20, 30], dtype=np.int64) * MS
    v = 2.0 * t / MS + 1.0
    g = np.arange(0, 31, 2, dtype=np.int64) * MS
    out, ok = resample(t, v, g, max_gap=15 * MS)
    assert ok.all()
    np.testing.assert_allclose(out, 2.0 * g / MS + 1.0, rtol=0, atol=1e-12)


def test_never_extrapolates_a_late_start_or_early_end() -> None:
    t = np.array([10, 20, 30], dtype=np.int64) * MS
    g = np.arange(0, 41, 5, dtype=np.int64) * MS
    out, ok = resample(t, np.array([1.0, 2.0, 3.0]), g, max_gap=15 * MS)
    assert not ok[:2].any() and np.isnan(out[:2]).all()  # 0 and 5 ms: before the first sample
    assert not ok[-1] and np.isnan(out[-1])  # 40 ms: after the last
    assert out[2] == 1.0 and out[6] == 3.0


def test_gap_is_never_bridged() -> None:
    t = np.array([0, 10, 100, 110], dtype=np.int64) * MS
    g = np.arange(0, 111, 10, dtype=np.int64) * MS
    out, ok = resample(t, np.array([0.0, 1.0, 2.0, 3.0]), g, max_gap=30 * MS)
    # samples at 10 and 100 ms are 90 ms apart: 20..90 ms stay NaN
    assert ok.tolist() == [True, True] + [False] * 8 + [True, True]


def test_nan_sample_is_not_bridged() -> None:
    t = np.arange(5, dtype=np.int64) * 10 * MS
    v = np.array([0.0, 1.0, np.nan, 3.0, 4.0])
    g = np.arange(0, 41, 5, dtype=np.int64) * MS
    out, ok = resample(t, v, g, max_gap=15 * MS)
    assert not ok[3:6].any()  # 15, 20, 25 ms touch the NaN sample


def test_state_is_held_not_interpolated() -> None:
    t = np.array([0, 10, 20], dtype=np.int64) * MS
    g = np.array([0, 5, 10, 15, 20], dtype=np.int64) * MS
    out, _ = resample(t, np.array([0.0, 1.0, 2.0]), g, max_gap=15 * MS, state=True)
    assert out.tolist() == [0.0, 0.0, 1.0, 1.0, 2.0]


def test_time_checks_count_problems() -> None:
    t = np.array([0, 1, 2, 2, 1, 3, 100], dtype=np.int64) * MS
    c = check_times(t)
    assert (c.non_monotonic, c.duplicates, c.clock_jumps) == (1, 1, 1)
    tt, vv = clean_order(t, np.arange(t.size, dtype=float))
    assert np.all(np.diff(tt) > 0) and tt.size == 5
    assert vv[list(tt).index(2 * MS)] == 2.0  # the first of the two samples at 2 ms


def test_anti_alias_before_decimation() -> None:
    # 10 kHz samples of a 1 kHz tone resampled to 500 Hz: without the filter the tone aliases
    # at full amplitude; the 200 Hz-cutoff 4th-order filter attenuates it by > 40 dB
    fs = 10_000.0
    t = (np.arange(20_000) * (1e9 / fs)).astype(np.int64)
    tone = np.sin(2 * np.pi * 1000.0 * t / 1e9) + np.sin(2 * np.pi * 20.0 * t / 1e9)
    g = (np.arange(1000) * 2e6).astype(np.int64)
    filt = anti_alias(t, tone, 500.0, max_gap=1e6)
    out, _ = resample(t, filt, g, max_gap=1e6)
    ref = np.sin(2 * np.pi * 20.0 * g / 1e9)
    inner = slice(50, -50)  # filtfilt edge transients
    assert np.max(np.abs(out[inner] - ref[inner])) < 0.02
    raw, _ = resample(t, tone, g, max_gap=1e6)
    # sampled at 500 Hz the 1 kHz tone falls on its own zero crossings only by luck of phase:
    # with a 0.3 rad phase it aliases to DC at sin(0.3) ≈ 0.3
    tone2 = np.sin(2 * np.pi * 1000.0 * t / 1e9 + 0.3)
    raw, _ = resample(t, tone2, g, max_gap=1e6)
    assert np.min(np.abs(raw[inner])) > 0.25


@pytest.mark.parametrize("rate", [2000.0, 10_000.0])
def test_no_filter_when_not_decimating(rate: float) -> None:
    t = (np.arange(1000) * 1e6).astype(np.int64)  # 1 kHz
    v = np.random.default_rng(0).standard_normal(1000)
    assert np.array_equal(anti_alias(t, v, rate, max_gap=3e6), v)
