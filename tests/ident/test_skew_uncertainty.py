"""The speed channels' alignment uncertainty in the law parameters' covariance
(:func:`ident.characteristic._add_skew_uncertainty`), against refits of shifted records."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from ident.characteristic import fit_characteristic
from ident.inertia import align_speeds

sys.path.insert(0, str(Path(__file__).resolve().parent))

from char_records import record  # noqa: E402

H = 0.5e-3  # skew step of the finite difference, s


@pytest.fixture(scope="module")
def tab():
    return record("linear", duration=30.0, seed=3)


def _fit(table, skew_se=None):
    return fit_characteristic(table, "linear", nan_policy="omit", drift_tau=4.0,
                              skew_se=skew_se)


@pytest.mark.parametrize("channel", ["speed_in", "speed_out"])
def test_propagated_skew_error_matches_refits_of_shifted_speeds(tab, channel):
    # the linearised contribution of a skew error se to c (and k) equals se times the
    # central difference of refits with that speed shifted by ±H
    se = 2e-4
    ses = (se, 0.0) if channel == "speed_in" else (0.0, se)
    base = _fit(tab)
    out = _fit(tab, ses)
    plus = _fit(align_speeds(tab, {channel: H}))
    minus = _fit(align_speeds(tab, {channel: -H}))
    for name in ("c", "k"):
        slope = (plus.params[name].value - minus.params[name].value) / (2 * H)
        got = out.extra["skew_uncertainty"][name]
        assert got > 0 and got == pytest.approx(abs(slope) * se, rel=0.05), (name, got, slope * se)
        # and the stderr grew by it in quadrature
        assert out.params[name].stderr == pytest.approx(
            np.hypot(base.params[name].stderr, got), rel=1e-6)
    # a delay of the twist against the torque reads as damping: c moves by ~k·d
    assert abs(out.extra["skew_uncertainty"]["c"]) > 0.5 * base.params["k"].value * se * 0.5


def test_no_skew_error_changes_nothing(tab):
    a, b = _fit(tab), _fit(tab, (float("nan"), float("nan")))
    assert "skew_uncertainty" not in b.extra
    assert a.params["c"].stderr == b.params["c"].stderr
