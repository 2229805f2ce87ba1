"""Data-based natural frequency and damping (H1 and output-only) against the model."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from ident.errors import IdentificationError
from ident.spectral import h1_modal, output_only
from sim import paper
from sim.excitation import Constant, RandomBand
from sim.modal import modal_analysis
from sim.simulate import simulate


@pytest.fixture(scope="module", params=[1, 2])
def recording(request):  # type: ignore[no-untyped-def]
    d = paper.table1()
    exc = [Constant(500, "drive"), RandomBand(500, 100, 0.2, 20, seed=request.param)]
    df = simulate(d, exc, 300, rate=200).frame
    rng = np.random.default_rng(request.param)
    df["torque"] += rng.normal(0, 2.0, len(df))  # about 2 % of the torque fluctuation
    df["speed_in"] += rng.normal(0, 1e-3, len(df))
    df["speed_out"] += rng.normal(0, 1e-3, len(df))
    m = modal_analysis(d)
    return df, float(m.natural_frequencies[0]), float(m.damping_ratios[0])


def test_h1_matches_the_model(recording) -> None:  # type: ignore[no-untyped-def]
    df, fn, zeta = recording
    e = h1_modal(df)
    # 300 s, ~29 averages: the one-mode fit pins f_n far better than the 0.05 Hz resolution
    assert e.natural_frequency == pytest.approx(fn, rel=0.01)
    assert e.damping_ratio == pytest.approx(zeta, rel=0.15)


def test_output_only_matches_the_model(recording) -> None:  # type: ignore[no-untyped-def]
    df, fn, zeta = recording
    e = output_only(df)
    assert e.natural_frequency == pytest.approx(fn, rel=0.02)
    assert e.damping_ratio == pytest.approx(zeta, rel=0.25)  # PSD scatter: wider band


def test_constant_load_is_refused() -> None:
    t = np.arange(2000) / 200.0
    df = pd.DataFrame({"time": t, "torque": np.sin(t), "load_torque": np.full(t.size, 5.0)})
    with pytest.raises(IdentificationError, match="constant"):
        h1_modal(df)


def test_no_resonance_in_the_record_is_refused() -> None:
    t = np.arange(20000) / 200.0
    rng = np.random.default_rng(0)
    # a random walk has a falling spectrum: its largest line is at the band edge
    df = pd.DataFrame({"time": t, "torque": np.cumsum(rng.standard_normal(t.size))})
    with pytest.raises(IdentificationError, match="no (interior|resonance) peak"):
        output_only(df, channel="torque")
    df["torque"] = rng.standard_normal(t.size)  # white noise: flat, no resonance either
    with pytest.raises(IdentificationError, match="no (interior|resonance) peak"):
        output_only(df, channel="torque")
