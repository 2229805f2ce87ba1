"""``ident.fit``: the data-based and model natural frequencies agree; bad input is refused."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from ident.errors import IdentificationError
from ident.fit import fit
from sim import paper
from sim.excitation import Constant, RandomBand
from sim.simulate import simulate


@pytest.fixture(scope="module")
def linear_record() -> pd.DataFrame:
    d = paper.table1()
    exc = [Constant(500, "drive"), RandomBand(500, 100, 0.2, 20, seed=3)]
    df = simulate(d, exc, 60, rate=500).frame
    rng = np.random.default_rng(3)
    df["torque"] += rng.normal(0, 2.0, len(df))
    # encoder-grade speed noise: the twist is integrated from the speed difference, so white
    # speed noise becomes a random walk (σ·√(2N)/rate): 0.002 rad/s keeps it near 1 mrad
    for ch in ("speed_in", "speed_out"):
        df[ch] += rng.normal(0, 0.002, len(df))
    cols = ["time", "torque", "speed_in", "speed_out", "load_torque"]
    return df[cols].copy()


def test_data_and_model_natural_frequency_agree_on_the_linear_case(linear_record) -> None:  # type: ignore[no-untyped-def]
    res = fit(linear_record, "auto", driveline=paper.table1(), operating_point=False)
    assert res.model == "linear" and res.success
    f_model = res.natural_frequencies[0]
    f_data = res.data_estimate["natural_frequency_hz"]
    assert res.data_estimate["method"] == "H1"
    assert f_data == pytest.approx(f_model, rel=0.02)
    assert f_model == pytest.approx(3.2652, rel=0.01)  # Table 1


def test_report_and_json_carry_the_numbers(linear_record) -> None:  # type: ignore[no-untyped-def]
    res = fit(linear_record, "linear", driveline=paper.table1(), operating_point=False)
    text = res.report()
    assert "[[Parameters]]" in text and "k " in text and "95%" in text
    d = res.to_dict()
    assert d["parameters"]["k"]["unit"] == "N·m/rad"
    assert d["parameters"]["k"]["ci95"][0] < d["parameters"]["k"]["value"] < \
        d["parameters"]["k"]["ci95"][1]
    assert 90 < d["fit_percent"][next(iter(d["fit_percent"]))] <= 100


def test_no_speed_channels(linear_record) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(IdentificationError, match="no speed"):
        fit(linear_record[["time", "torque"]], "linear")


def test_constant_signals_have_nothing_to_identify() -> None:
    t = np.arange(5000) / 500.0
    df = pd.DataFrame({"time": t, "torque": np.full(t.size, 300.0),
                       "speed_in": np.full(t.size, 56.5), "speed_out": np.full(t.size, 56.5)})
    with pytest.raises(IdentificationError):
        fit(df, "linear")


def test_interior_nan_run_is_not_bridged(linear_record) -> None:  # type: ignore[no-untyped-def]
    df = linear_record.copy()
    df.loc[10_000:10_100, "speed_out"] = np.nan
    t = df["time"].to_numpy()
    # on request a gap is an error naming its span
    with pytest.raises(IdentificationError, match=f"NaN run in speed_out from {t[10_000]:.6g}"):
        fit(df, "linear", operating_point=False, nan_policy="raise")
    # by default the record is split there: two segments, each with its own twist offset,
    # the span reported, and the parameters as without the gap
    res = fit(df, "linear", operating_point=False)
    ref = fit(linear_record, "linear", operating_point=False)
    assert res.dropped_spans == [(pytest.approx(t[10_000]), pytest.approx(t[10_100]))]
    assert "twist_offset_1" in res.parameters and "twist_offset_1" not in ref.parameters
    assert res.value("k") == pytest.approx(ref.value("k"), rel=2e-3)
    assert any("gap" in n for n in res.notes)


def test_backlash_on_a_record_that_never_reverses_is_unidentifiable(linear_record) -> None:  # type: ignore[no-untyped-def]
    # mean 500 N·m, fluctuation ~100 N·m: the torque never reverses, the dead band is never
    # crossed; the fit must say so rather than report a confident gap
    res = fit(linear_record, "backlash", driveline=paper.table1(), operating_point=False)
    assert not res.success
    assert "reverse" in res.message or "unidentifiable" in res.message
