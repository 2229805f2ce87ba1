"""Characteristic fit (equation error) on simulated recordings of every candidate model.

Tolerances (issue 4): k within 2 %, c within 10 %, backlash and free play within 10 % (or
0.002 rad), slip torque within 3 %. Their reasons: the torque noise (0.5 % of range) is white
and averages over 30 000 samples, so what remains is the speed-sensor mismatch (a 0.2 % scale
error is modelled as a linear drift, leaving e·θ_fluct in the twist: ≈ 0.3 % on k) and the
speed noise in ẏ (errors in variables, a few % on c at most); the thresholds are located by
thousands of contact transitions, and the slip torque is the mean of a flat plateau.
"""

from __future__ import annotations

import sys
from pathlib import Path

import lmfit
import numpy as np
import pytest

from ident.characteristic import fit_characteristic
from ident.errors import IdentificationError

sys.path.insert(0, str(Path(__file__).resolve().parent))

from char_records import C_TRUE, K_TRUE, TRUTH, record, simulated  # noqa: E402

MODELS = list(TRUTH)


def _check(out, model: str) -> None:  # type: ignore[no-untyped-def]
    v = out.params
    assert out.success, out.message
    assert v["k"].value == pytest.approx(K_TRUE, rel=0.02)
    assert v["c"].value == pytest.approx(C_TRUE, rel=0.10)
    for name, true in TRUTH[model].items():
        if name in ("backlash", "freeplay"):
            assert abs(v[name].value - true) <= max(0.1 * true, 0.002), name
        elif name == "slip_torque":
            assert v[name].value == pytest.approx(true, rel=0.03)
        elif name == "k1":
            # hardening coefficient: not in the list; 10 % (it is estimated from the
            # curvature of the characteristic, weaker than k)
            assert v[name].value == pytest.approx(true, rel=0.10)


def _angles(model: str) -> bool:
    # free play + overrun needs a twist origin (see test_freeplay_needs_twist_origin)
    return model == "freeplay-overrun"


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("spline", [False, True])
def test_recovers_parameters(model: str, spline: bool) -> None:
    tab = record(model, angles=_angles(model))
    out = fit_characteristic(tab, model, drift_tau=4.0 if spline else None)
    _check(out, model)
    assert out.estimator == "characteristic" and out.model == model
    assert out.params["overrun"].value == (1.0 if "overrun" in model else 0.0)
    for name in out.var_names:
        if spline and not _angles(model) and name.startswith("twist_"):
            # the spline's constant and slope are the offsets' and the drift's: their
            # values only place it, and carry no interval
            assert out.params[name].stderr is None
            continue
        assert out.params[name].stderr is not None and out.params[name].stderr > 0
    if spline and not _angles(model):
        assert out.extra["drift_spline"]["coefficients"] > 0
    if not _angles(model) and not spline:
        # 0.2 % speed_in scale error at ~56.5 rad/s: drift −0.113 rad/s (twist = in − out,
        # the true twist is the measured one minus the error); 5 % (it absorbs e·ω fluct.)
        drift = -2e-3 * tab["speed_in"].mean() / (1 + 2e-3)
        assert out.params["twist_drift"].value == pytest.approx(drift, rel=0.05)


@pytest.mark.parametrize("model", ["backlash", "freeplay-overrun", "slip", "hardening",
                                   "overrun"])
@pytest.mark.parametrize("factor", [0.5, 1.5])
def test_converges_from_50_percent_off(model: str, factor: float) -> None:
    tab = record(model, angles=_angles(model))
    p = lmfit.Parameters()
    p.add("k", value=K_TRUE * factor, min=0.0)
    p.add("c", value=C_TRUE / factor, min=0.0)
    for name, true in TRUTH[model].items():
        p.add(name, value=true * (2.0 - factor), min=0.0)
    _check(fit_characteristic(tab, model, params=p), model)


@pytest.mark.parametrize("factor", [0.5, 1.5])
def test_annealing_alone_converges_on_backlash(factor: float) -> None:
    # without the global grid: the smoothed laws alone must carry the dead band home
    tab = record("backlash")
    p = lmfit.Parameters()
    p.add("k", value=K_TRUE * factor, min=0.0)
    p.add("c", value=C_TRUE / factor, min=0.0)
    p.add("backlash", value=0.03 * (2.0 - factor), min=0.0)
    _check(fit_characteristic(tab, "backlash", params=p, global_stage=False), "backlash")


def test_fixed_parameter_is_kept() -> None:
    tab = record("backlash")
    p = lmfit.Parameters()
    p.add("c", value=35.0, vary=False)
    out = fit_characteristic(tab, "backlash", params=p)
    assert out.params["c"].value == 35.0 and "c" not in out.var_names


def test_method_is_a_switch() -> None:
    out = fit_characteristic(record("linear"), "linear", method="leastsq")
    _check(out, "linear")


def test_intervals_cover_truth_without_sensor_mismatch() -> None:
    # with white noise only, the 95 % intervals (lmfit covariance at the hard-law solution)
    # should cover k and c
    tab = record("linear", mismatch=0.0, speed_noise=0.0)
    out = fit_characteristic(tab, "linear")
    for name, true in (("k", K_TRUE), ("c", C_TRUE)):
        q = out.params[name]
        assert abs(q.value - true) <= 1.96 * q.stderr * 1.5, name  # 1.5: σ_T estimate


def test_backlash_unidentifiable_without_reversal() -> None:
    tab = record("overrun")  # the torque never goes negative
    out = fit_characteristic(tab, "backlash")
    assert not out.success
    assert "unidentifiable: the torque never reverses, so the dead band is never crossed" \
        in out.message
    assert np.isnan(out.params["backlash"].value)


def test_slip_unidentifiable_when_clutch_never_slips() -> None:
    out = fit_characteristic(record("linear"), "slip")
    assert not out.success
    assert "never slips" in out.message
    assert np.isnan(out.params["slip_torque"].value)
    assert out.extra["slip_events"] == 0


def test_freeplay_needs_twist_origin() -> None:
    out = fit_characteristic(record("freeplay-overrun"), "freeplay-overrun")
    assert not out.success and "twist_offset − freeplay" in out.message
    assert np.isnan(out.params["freeplay"].value)
    # the engagement twist of the integrated twist is still right: γ0 minus the static
    # deflection at t = 0 (0.0744 rad)
    y0 = simulated("freeplay-overrun")["twist_pto"].iloc[0]
    assert out.extra["engagement_twist"] == pytest.approx(0.05 - y0, abs=0.002)
    # with the static deflection known (fixed twist_offset) the free play is identified
    p = lmfit.Parameters()
    p.add("twist_offset", value=float(y0), vary=False)
    out2 = fit_characteristic(record("freeplay-overrun"), "freeplay-overrun", params=p)
    _check(out2, "freeplay-overrun")


def test_slip_statistics() -> None:
    out = fit_characteristic(record("slip"), "slip")
    f = simulated("slip")
    state = (f["slip_state_pto"] != 0).to_numpy().astype(int)
    starts = np.flatnonzero(np.diff(state) == 1) + 1
    stops = np.flatnonzero(np.diff(state) == -1) + 1
    slip = f["slip_pto"].to_numpy()
    amounts = np.array([slip[b] - slip[a - 1] for a, b in zip(starts, stops, strict=False)])
    # an event is confirmed by its twist-offset jump (> 5 σ_T/k ≈ 0.003 rad here): every
    # event that slips more than 0.005 rad must be found, none may be invented
    assert np.count_nonzero(np.abs(amounts) > 0.005) <= out.extra["slip_events"]
    assert out.extra["slip_events"] <= amounts.size
    assert len(out.extra["segment_offsets"]) >= out.extra["slip_events"]
    assert 0.0 < out.extra["slip_share"] < 0.1


def test_constant_signals_nothing_to_identify() -> None:
    tab = record("linear", noise=0.0, speed_noise=0.0)
    tab["torque"] = 100.0
    with pytest.raises(IdentificationError, match="nothing to identify"):
        fit_characteristic(tab, "linear")


def test_missing_speeds() -> None:
    tab = record("linear").drop(columns=["speed_in"])
    with pytest.raises(IdentificationError, match="speed_in"):
        fit_characteristic(tab, "linear")


def test_nan_run_raise_and_omit() -> None:
    tab = record("backlash")
    tab.loc[10_000:10_199, "torque"] = np.nan
    with pytest.raises(IdentificationError, match=r"torque from 10 s to 10.199 s"):
        fit_characteristic(tab, "backlash")
    out = fit_characteristic(tab, "backlash", nan_policy="omit")
    _check(out, "backlash")
    assert "twist_offset_1" in out.params and out.extra["dropped"] == [(10.0, 10.199)]


def test_unknown_model() -> None:
    with pytest.raises(IdentificationError, match="unknown model"):
        fit_characteristic(record("linear"), "magic")


def test_hardening_coefficient_is_bounded_at_zero() -> None:
    # softening is not in the model set: on linear data k1 sits at 0 and linear wins by BIC
    tab = record("linear")
    hard = fit_characteristic(tab, "hardening")
    lin = fit_characteristic(tab, "linear")
    assert hard.params["k1"].min == 0.0 and hard.params["k1"].value >= 0.0
    assert lin.bic < hard.bic


def test_intervals_cover_truth_with_sensor_mismatch() -> None:
    # a 0.2 % speed_in scale error: the drift carries its mean-speed part, twist_scale the
    # rest (ε·∫(ω_in − ω̄)dt); the 95 % intervals must cover k and c, and the scale is found
    # (the scale basis is a nuisance of the offset + line drift model; with the default
    # drift spline it is fixed, see test_drift_spline_absorbs_a_random_walk)
    for seed in (1, 2):
        tab = record("linear", seed=seed)
        out = fit_characteristic(tab, "linear", drift_tau=None)
        for name, true in (("k", K_TRUE), ("c", C_TRUE)):
            q = out.params[name]
            assert q.stderr is not None
            assert abs(q.value - true) <= 1.96 * q.stderr, (seed, name, q.value, q.stderr)
        assert out.params["twist_scale"].value == pytest.approx(-2e-3 / 1.002, abs=5e-4)


def test_breakaway_tied_to_slip_torque_without_peak() -> None:
    out = fit_characteristic(record("slip"), "slip")
    q = out.params["breakaway_torque"]
    assert q.expr == "slip_torque" and q.value == out.params["slip_torque"].value


def test_pitch_override_and_identifiability() -> None:
    # char_records' clutches have pitch ∞; with speeds only the free play is then not
    # identifiable whatever the fit picks, and a given pitch is used as is
    tab = record("freeplay-overrun")
    p = lmfit.Parameters()
    p.add("pitch", value=float("inf"), vary=False)
    out = fit_characteristic(tab, "freeplay-overrun", params=p)
    assert out.params["pitch"].value == float("inf") and "pitch_candidates" not in out.extra
    assert not out.success and np.isnan(out.params["freeplay"].value)
    auto = fit_characteristic(tab, "overrun")
    assert [c["pitch"] for c in auto.extra["pitch_candidates"]] == [float("inf"), 0.0]
    assert auto.params["pitch"].value == float("inf")
    # pitch is ignored by models without an overrun clutch (one params for model="auto")
    assert fit_characteristic(record("linear"), "linear", params=p).success
