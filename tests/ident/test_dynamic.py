"""Dynamic (output-error) fit on simulated recordings (issue 4).

Recordings: the Table 1 driveline (I1 = 13.63, I2 = 34.07 kg·m², k = 4098 N·m/rad,
c = 40 N·m·s/rad) simulated by ``sim.simulate`` at 1 kHz, driven by a constant engine torque
and a band-limited random load (0.5-10 Hz) that excites the 3.3 Hz mode, with seeded white
noise of 2 N·m on the torques and 0.02 rad/s on the speeds (about 1-2 % of the signals).

Tolerances are the issue's (k 2 %, c 10 %, gaps 10 % or 0.002 rad, slip torque 3 %, I2 3 %);
on these records the errors are ~10× smaller, so a pass is not luck. Records are 10 s (the
60 s one checks that multiple shooting does not diverge) to keep the suite near a minute.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from ident.dynamic import fit_dynamic
from ident.errors import IdentificationError
from sim import paper
from sim.elements import Backlash, FreePlay, Overrun, SlipClutch
from sim.excitation import Constant, Excitation, RandomBand
from sim.simulate import simulate

TRUTH = {"I1": 13.6288, "I2": 34.0736, "k": 4097.56, "c": 40.0}
NOISE_T, NOISE_W = 2.0, 0.02


def record(elements: tuple = (), mean: float = 100.0, rms: float = 100.0,
           duration: float = 10.0, seed: int = 1, drive: bool = False) -> pd.DataFrame:
    d = paper.table1(elements=elements)
    exc: list[Excitation] = [Constant(mean, "drive"), RandomBand(mean, rms, 0.5, 10.0, seed=seed)]
    f = simulate(d, exc, duration, rate=1000.0).frame
    rng = np.random.default_rng(seed + 100)
    cols = ["time", "torque", "speed_in", "speed_out", "load_torque"]
    cols += ["drive_torque"] if drive else []
    tab = f[cols].copy()
    for c in cols[1:]:
        s = NOISE_W if c.startswith("speed") else NOISE_T
        tab[c] = tab[c] + rng.normal(0.0, s, len(tab))
    return tab


def off50(truth: dict[str, float]) -> dict[str, float]:
    """Start values 50 % off, alternately high and low."""
    return {n: v * (1.5 if i % 2 == 0 else 0.5) for i, (n, v) in enumerate(truth.items())}


def rel(out, name: str, truth: dict[str, float]) -> float:  # type: ignore[no-untyped-def]
    return abs(out.params[name].value / truth[name] - 1.0)


def test_linear_from_data_and_from_50_percent_off() -> None:
    tab = record()
    for start in (None, off50({"I2": TRUTH["I2"], "k": TRUTH["k"], "c": TRUTH["c"]})):
        out = fit_dynamic(tab, "linear", start=start)
        assert out.success, out.message
        assert rel(out, "k", TRUTH) < 0.02
        assert rel(out, "c", TRUTH) < 0.10
        assert rel(out, "I2", TRUTH) < 0.03
        assert "I1" not in out.params  # speed_in prescribed: I1 does not enter
        # intervals come from the Jacobian and are finite and positive
        lo, hi = out.extra["ci95"]["k"]
        assert lo < out.params["k"].value < hi
        assert out.covar is not None and out.covar.shape == (3, 3)
        assert out.extra["fit_percent"]["torque"] > 80.0


def test_backlash_50_percent_off() -> None:
    truth = {**TRUTH, "backlash": 0.03}
    tab = record((Backlash(0.03),), mean=30.0, rms=120.0)
    start = off50({n: truth[n] for n in ("I2", "k", "c", "backlash")})
    out = fit_dynamic(tab, "backlash", start=start)
    assert out.success, out.message
    assert rel(out, "k", truth) < 0.02
    assert rel(out, "c", truth) < 0.10
    assert rel(out, "I2", truth) < 0.03
    assert abs(out.params["backlash"].value - 0.03) < max(0.1 * 0.03, 0.002)
    assert out.extra["global_stage"]["parameter"] == "backlash"
    assert out.extra["events"]["share_disengaged"] > 0.05


def test_freeplay_overrun_50_percent_off() -> None:
    truth = {**TRUTH, "freeplay": 0.03}
    tab = record((FreePlay(0.03), Overrun(0.0)), mean=60.0, rms=130.0)
    start = off50({n: truth[n] for n in ("I2", "k", "c", "freeplay")})
    out = fit_dynamic(tab, "freeplay-overrun", start=start)
    assert out.success, out.message
    assert rel(out, "k", truth) < 0.02
    assert rel(out, "c", truth) < 0.10
    assert rel(out, "I2", truth) < 0.03
    assert abs(out.params["freeplay"].value - 0.03) < max(0.1 * 0.03, 0.002)


def test_slip_50_percent_off() -> None:
    truth = {**TRUTH, "slip_torque": 200.0}
    tab = record((SlipClutch(200.0),), mean=100.0, rms=100.0)
    start = off50({n: truth[n] for n in ("I2", "k", "c", "slip_torque")})
    out = fit_dynamic(tab, "slip", start=start)
    assert out.success, out.message
    assert rel(out, "slip_torque", truth) < 0.03
    assert rel(out, "k", truth) < 0.02
    assert rel(out, "c", truth) < 0.10
    assert rel(out, "I2", truth) < 0.03
    assert out.extra["events"]["slip_events"] >= 1


def test_long_record_both_torques_segments_do_not_diverge() -> None:
    """60 s with both torques as inputs: the rigid-body speed is marginally stable and the
    measured torques are noisy, so one trajectory over the record would drift; segments with
    fitted initial speeds keep it on the data and identify both inertias."""
    tab = record(duration=60.0, drive=True, seed=3)
    start = off50({n: TRUTH[n] for n in ("I1", "I2", "k", "c")})
    out = fit_dynamic(tab, "linear", start=start)
    assert out.success, out.message
    assert len(out.extra["segments"]) == 12
    for n in ("I1", "I2"):
        assert rel(out, n, TRUTH) < 0.03
    assert rel(out, "k", TRUTH) < 0.02
    assert rel(out, "c", TRUTH) < 0.10
    assert set(out.measured) == {"torque", "speed_in", "speed_out"}
    for c in out.measured:
        assert out.extra["fit_percent"][c] > 70.0
    assert out.chisqr / out.n_data < 1.5  # residuals at the noise level


def test_missing_input_channels_are_named() -> None:
    tab = record(duration=2.0).drop(columns=["load_torque"])
    with pytest.raises(IdentificationError, match="load_torque.*drive_torque"):
        fit_dynamic(tab, "linear")


def test_missing_prescribed_speed_is_named() -> None:
    tab = record(duration=2.0).drop(columns=["speed_in"])
    with pytest.raises(IdentificationError, match="'speed_in'"):
        fit_dynamic(tab, "linear")


def test_unknown_model_and_nan_input() -> None:
    tab = record(duration=2.0)
    with pytest.raises(IdentificationError, match="unknown model"):
        fit_dynamic(tab, "spline")
    bad = tab.copy()
    bad.loc[500:520, "load_torque"] = math.nan
    with pytest.raises(IdentificationError, match="load_torque.*NaN"):
        fit_dynamic(bad, "linear")


def test_slip_never_slipping_is_reported() -> None:
    """A clutch that never slips: the slip torque is not identifiable, say so."""
    tab = record(duration=5.0, rms=40.0)
    out = fit_dynamic(tab, "slip")
    assert not out.success
    assert "slip" in out.message
