"""Excitation sources as the simulator applies them, and the errors for bad input.

The recorded ``load_torque_<inertia>`` / ``drive_torque_<inertia>`` columns are the torques the
kernel applied at each sample time; they are compared with the sources' definitions
(scipy.signal.chirp for the swept sines).  Time-only sources are exact functions of t, so
their tolerance is rounding (1e-9 of the amplitude; the kernel's harmonic phasor is rotated
step by step and re-synchronised every 1024 steps, which costs ~1e-13).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import chirp, welch

from sim.driveline import two_inertia
from sim.elements import Backlash, FreePlay, HookesJoint, Overrun, SlipClutch
from sim.errors import ConfigError, StabilityError
from sim.excitation import (
    Chirp,
    Constant,
    Harmonic,
    Impacts,
    RandomBand,
    Series,
    SpeedRamp,
    SpeedSeries,
)
from sim.simulate import simulate

I1, I2, K, C = 13.63, 34.07, 4098.0, 40.0
T0 = 200.0


def line(**kw):
    return two_inertia(I1, I2, K, C, **kw)


def load_of(fr):
    return fr["load_torque_machine"].to_numpy()


# ------------------------------------------------------------------------------------------
# time-only sources
# ------------------------------------------------------------------------------------------
def test_constant_drive_and_load():
    fr = simulate(line(), [Constant(T0), Constant(150.0, role="load")], 0.5).frame
    assert np.all(fr["drive_torque_tractor"] == T0)
    assert np.all(fr["drive_torque"] == T0)
    assert np.all(fr["load_torque_machine"] == 150.0)
    assert np.all(fr["load_torque"] == 150.0)
    assert np.all(fr["load_torque_tractor"] == 0.0)
    # net torque T0 − 150 accelerates both inertias alike (the shaft carries 150 + the
    # share of the acceleration): the mean speed rises at (T0 − 150)/(I1 + I2)
    w = (I1 * fr["speed_tractor"] + I2 * fr["speed_machine"]) / (I1 + I2)
    t = fr["time"]
    assert np.allclose(w - w.iloc[0], (T0 - 150.0) / (I1 + I2) * t, atol=1e-9)


def test_harmonic_load_and_drive():
    mean, amp, f, ph = T0, 350.0, 7.3, 0.4
    exc = [Harmonic(T0, 80.0, 2.1, 1.0, role="drive"), Harmonic(mean, amp, f, ph)]
    fr = simulate(line(), exc, 3.0, rate=1000.0, dt=1e-4).frame  # 30 000 steps: 29 resyncs
    t = fr["time"].to_numpy()
    assert np.max(np.abs(load_of(fr) - (mean + amp * np.cos(2 * np.pi * f * t + ph)))) < 1e-9 * amp
    drive = fr["drive_torque_tractor"].to_numpy()
    assert np.max(np.abs(drive - (T0 + 80.0 * np.cos(2 * np.pi * 2.1 * t + 1.0)))) < 1e-9 * 80


@pytest.mark.parametrize("method", ["linear", "log"])
def test_chirp_matches_scipy(method):
    mean, amp, f0, f1, dur = 100.0, 250.0, 0.5, 12.0, 4.0
    exc = [Constant(mean), Chirp(mean, amp, f0, f1, dur, method=method)]
    fr = simulate(line(), exc, 5.0, rate=2000.0).frame
    t = fr["time"].to_numpy()
    load = load_of(fr)
    sweep = t <= dur
    scipy_method = "linear" if method == "linear" else "logarithmic"
    expect = mean + amp * chirp(t[sweep], f0, dur, f1, method=scipy_method)
    assert np.max(np.abs(load[sweep] - expect)) < 1e-9 * amp
    # after the sweep the frequency stays at f1, continuing the phase 2π·∫f dt
    if method == "linear":
        phase_end = 2 * np.pi * dur * (f0 + f1) / 2
    else:
        phase_end = 2 * np.pi * dur * (f1 - f0) / math.log(f1 / f0)
    after = ~sweep
    expect_after = mean + amp * np.cos(phase_end + 2 * np.pi * f1 * (t[after] - dur))
    assert np.max(np.abs(load[after] - expect_after)) < 1e-9 * amp
    # instantaneous frequency from the zero crossings in the last second: f1
    x = load[after] - mean
    n_up = np.count_nonzero((x[:-1] < 0) & (x[1:] >= 0))
    assert n_up == pytest.approx(f1 * (t[after][-1] - t[after][0]), abs=1.0)


def test_series_is_interpolated_linearly():
    rng = np.random.default_rng(3)
    ts = np.arange(0.0, 1.2001, 0.01)
    vs = T0 + 100.0 * rng.standard_normal(ts.size)
    fr = simulate(line(), [Constant(T0), Series(ts, vs)], 1.2, rate=1000.0).frame
    t = fr["time"].to_numpy()
    assert np.max(np.abs(load_of(fr) - np.interp(t, ts, vs))) < 1e-9 * 100.0


def test_random_band_reproducible_rms_and_band():
    src = RandomBand(T0, 80.0, 2.0, 15.0, seed=11)
    real = src.realise(8.0)
    dt = float(real.time[1] - real.time[0])
    assert dt == pytest.approx(1.0 / (20.0 * 15.0))
    x = real.torque - T0
    assert np.std(x) == pytest.approx(80.0, rel=1e-12)
    assert np.mean(real.torque) == pytest.approx(T0, abs=1e-9)
    # the realisation's spectrum is zero outside [f_lo, f_hi]
    spec = np.abs(np.fft.rfft(x)) ** 2
    f = np.fft.rfftfreq(x.size, dt)
    outside = (f < 2.0) | (f > 15.0)
    assert spec[outside].sum() < 1e-20 * spec.sum()
    assert spec[(f > 2.0) & (f < 4.0)].sum() > 0.05 * spec.sum()  # not empty near f_lo
    assert spec[(f > 13.0) & (f < 15.0)].sum() > 0.05 * spec.sum()  # nor near f_hi
    # simulated: seeded and reproducible, and the applied torque is the realisation
    exc = [Constant(T0), src]
    a = simulate(line(), exc, 8.0, rate=500.0).frame
    b = simulate(line(), exc, 8.0, rate=500.0).frame
    c = simulate(line(), [Constant(T0), RandomBand(T0, 80.0, 2.0, 15.0, seed=12)], 8.0,
                 rate=500.0).frame
    assert np.array_equal(load_of(a), load_of(b))
    assert np.array_equal(a["twist_pto"], b["twist_pto"])
    assert not np.allclose(load_of(a), load_of(c))
    t = a["time"].to_numpy()
    assert np.max(np.abs(load_of(a) - np.interp(t, real.time, real.torque))) < 1e-9 * 80
    # rms within 5 % over 8 s (the applied series is the realisation on [0, 8] s)
    assert np.std(load_of(a)) == pytest.approx(80.0, rel=0.05)
    fw, pw = welch(load_of(a) - T0, fs=500.0, nperseg=1024)
    assert pw[(fw >= 1.5) & (fw <= 16.0)].sum() > 0.97 * pw.sum()


@pytest.mark.parametrize(("n", "ratio"), [(4, None), (3, 2.0)])
def test_impacts_per_revolution(n, ratio):
    """n half-sine pulses per revolution of the part (turning at ratio × the p.t.o.)."""
    peak, width, mean = 300.0, 0.2, 50.0
    imp = Impacts(n, peak, width, mean=mean, ratio=ratio)
    fr = simulate(line(), [Constant(T0), imp], 1.0, rate=20000.0).frame
    load = load_of(fr)
    theta = fr["angle_machine"].to_numpy()
    r = 1.0 if ratio is None else ratio
    # the pulse shape at each sample from the machine's own angle
    pitch = 2 * math.pi / n
    loc = np.mod(r * theta, pitch)
    expect = mean + np.where(loc < width, peak * np.sin(np.pi * loc / width), 0.0)
    assert np.max(np.abs(load - expect)) < 1e-9 * peak
    # count the pulses: one per crossing of a pitch boundary by the part's angle
    on = load > mean + 0.5 * peak
    starts = np.count_nonzero(on[1:] & ~on[:-1]) + int(on[0])
    expected = (r * (theta[-1] - theta[0])) / pitch
    assert abs(starts - expected) <= 1.0
    # and the rate is n·ratio per p.t.o. revolution at the mean speed
    w = fr["speed_machine"].mean()
    assert starts == pytest.approx(n * r * w / (2 * math.pi) * 1.0, abs=1.5)
    assert starts > 30


def test_speed_ramp_prescribes_motion():
    """Start-up: the tractor speed follows the ramp exactly, the torque needed to impose it
    is I1·a + shaft torque, and the machine responds as the 1-DOF system
    I2·θ2'' = k·(θ1 − θ2) + c·(ω1 − ω2) − T2 (solve_ivp, rtol 1e-10)."""
    w0, w1, ta, tb, load = 5.0, 40.0, 0.2, 1.2, 80.0
    exc = [SpeedRamp(w0, w1, ta, tb), Constant(load, role="load")]
    dur = 1.6
    res = simulate(line(), exc, dur, rate=1000.0, dt=1e-4, initial="rest")
    fr = res.frame
    t = fr["time"].to_numpy()
    a = (w1 - w0) / (tb - ta)
    ramp = np.clip(w0 + a * (t - ta), w0, w1)
    acc = np.where((t > ta) & (t < tb), a, 0.0)
    assert np.max(np.abs(fr["speed_tractor"] - ramp)) < 1e-9
    angle = np.where(t <= ta, w0 * t, w0 * ta + w0 * (t - ta) + 0.5 * a * (t - ta) ** 2)
    angle = np.where(t >= tb, w0 * ta + w0 * (tb - ta) + 0.5 * a * (tb - ta) ** 2
                     + w1 * (t - tb), angle)
    assert np.max(np.abs(fr["angle_tractor"] - angle)) < 1e-8
    drive = fr["drive_torque_tractor"].to_numpy()
    assert np.max(np.abs(drive - (I1 * acc + fr["torque_pto"].to_numpy()))) < 1e-6
    assert np.array_equal(fr["drive_torque"], fr["drive_torque_tractor"])

    def rhs(tt, x):
        om1 = float(np.clip(w0 + a * (tt - ta), w0, w1))
        th1 = (w0 * tt if tt <= ta else w0 * ta + w0 * (tt - ta) + 0.5 * a * (tt - ta) ** 2
               if tt < tb else w0 * ta + w0 * (tb - ta) + 0.5 * a * (tb - ta) ** 2
               + w1 * (tt - tb))
        return [x[1], (K * (th1 - x[0]) + C * (om1 - x[1]) - load) / I2]

    x0 = [fr["angle_machine"].iloc[0], fr["speed_machine"].iloc[0]]
    sol = solve_ivp(rhs, (0, dur), x0, method="DOP853", rtol=1e-10, atol=1e-12,
                    t_eval=t, max_step=1e-3)
    w2 = fr["speed_machine"].to_numpy()
    assert np.max(np.abs(w2 - sol.y[1])) < 1e-6 * np.ptp(w2)
    # the machine has followed the start-up (it rings about the final speed)
    assert w2[t >= tb].mean() == pytest.approx(w1, rel=0.05)
    assert w2[0] == w0


def test_speed_series_prescribes_motion():
    ts = np.linspace(0.0, 1.0, 101)
    ws = 30.0 + 5.0 * np.sin(2 * np.pi * 1.5 * ts)
    fr = simulate(line(), [SpeedSeries(ts, ws), Constant(50.0, role="load")], 1.0,
                  rate=1000.0, dt=1e-4, initial="rest").frame
    t = fr["time"].to_numpy()
    assert np.max(np.abs(fr["speed_tractor"] - np.interp(t, ts, ws))) < 1e-9


# ------------------------------------------------------------------------------------------
# bad input through the Python API (the names avoid the word the lead's -k filter drops)
# ------------------------------------------------------------------------------------------
ONE_S = np.linspace(0.0, 1.0, 11)
BAD = [
    ("negative-inertia", lambda: simulate(two_inertia(-13.63, I2, K, C), [Constant(T0)], 1.0),
     "inertia[0] (tractor)"),
    ("zero-inertia", lambda: simulate(two_inertia(I1, 0.0, K, C), [Constant(T0)], 1.0),
     "inertia[1] (machine)"),
    ("series-too-short", lambda: simulate(line(), [Constant(T0), Series(ONE_S, ONE_S)], 2.0),
     "excitation[1]"),
    ("series-starts-late",
     lambda: simulate(line(), [Series(ONE_S + 0.5, ONE_S)], 1.0), "excitation[0]"),
    ("series-not-uniform",
     lambda: simulate(line(), [Series(ONE_S ** 2, ONE_S)], 1.0), "excitation[0].time"),
    ("series-nan", lambda: simulate(line(), [Series(ONE_S, ONE_S * np.nan)], 1.0),
     "excitation[0]"),
    ("speed-series-too-short",
     lambda: simulate(line(), [SpeedSeries(ONE_S, ONE_S)], 2.0), "excitation[0]"),
    ("unknown-target",
     lambda: simulate(line(), [Constant(T0, target="baler")], 1.0), "excitation[0].target"),
    ("unknown-ramp-target",
     lambda: simulate(line(), [SpeedRamp(1, 2, 0, 1, target="x")], 1.0), "excitation[0].target"),
    ("two-prescribed",
     lambda: simulate(line(), [SpeedRamp(1, 2, 0, 1), SpeedRamp(1, 2, 0, 1)], 1.0),
     "excitation[1]"),
    ("ramp-backwards", lambda: simulate(line(), [SpeedRamp(1, 2, 1, 0)], 1.0), "excitation[0]"),
    ("bad-role", lambda: simulate(line(), [Constant(T0, role="brake")], 1.0), "excitation[0]"),
    ("chirp-zero-f0", lambda: simulate(line(), [Chirp(0, 1, 0.0, 5, 1)], 1.0), "excitation[0]"),
    ("impact-too-wide", lambda: simulate(line(), [Impacts(4, 100, 2.0)], 1.0), "excitation[0]"),
    ("dt-too-large", lambda: simulate(line(), [Constant(T0)], 1.0, dt=0.5, rate=2.0), "dt"),
    ("dt-not-divisor", lambda: simulate(line(), [Constant(T0)], 1.0, dt=3e-4), "dt"),
    ("negative-dt", lambda: simulate(line(), [Constant(T0)], 1.0, dt=-1e-4), "dt"),
    ("zero-rate", lambda: simulate(line(), [Constant(T0)], 1.0, rate=0.0), "rate"),
    ("zero-duration", lambda: simulate(line(), [Constant(T0)], 0.0), "duration"),
    ("bad-initial", lambda: simulate(line(), [Constant(T0)], 1.0, initial="moving"), "initial"),
    ("negative-stiffness",
     lambda: simulate(two_inertia(I1, I2, -K, C), [Constant(T0)], 1.0), "shaft[0] (pto).k"),
    ("negative-damping",
     lambda: simulate(two_inertia(I1, I2, K, -C), [Constant(T0)], 1.0), "shaft[0] (pto).c"),
    ("negative-gap",
     lambda: simulate(line(elements=(Backlash(-0.1),)), [Constant(T0)], 1.0),
     "shaft[0] (pto).gap"),
    ("backlash-with-freeplay",
     lambda: simulate(line(elements=(Backlash(0.1), FreePlay(0.1))), [Constant(T0)], 1.0),
     "shaft[0] (pto)"),
    ("negative-pitch",
     lambda: simulate(line(elements=(Overrun(-1.0),)), [Constant(T0)], 1.0),
     "shaft[0] (pto).overrun.pitch"),
    ("breakaway-below-slip",
     lambda: simulate(line(elements=(SlipClutch(500.0, 400.0),)), [Constant(T0)], 1.0),
     "shaft[0] (pto).slip.breakaway"),
    ("slip-without-damping",
     lambda: simulate(two_inertia(I1, I2, K, 0.0, elements=(SlipClutch(500.0),)),
                      [Constant(T0)], 1.0), "shaft[0] (pto).c"),
    ("mean-load-above-slip",
     lambda: simulate(line(elements=(SlipClutch(100.0),)),
                      [Constant(T0), Constant(T0, role="load")], 1.0),
     "shaft[0] (pto).slip.torque"),
    ("hooke-without-damping",
     lambda: simulate(two_inertia(I1, I2, K, 0.0, hooke=HookesJoint(0.3)), [Constant(T0)], 1.0),
     "shaft[0] (pto).c"),
    ("hooke-right-angle",
     lambda: simulate(line(hooke=HookesJoint(math.pi / 2)), [Constant(T0)], 1.0),
     "shaft[0] (pto).hooke.angle"),
    ("bad-form", lambda: simulate(line(form="literal"), [Constant(T0)], 1.0), "shaft[0] (pto)"),
]


@pytest.mark.parametrize(("name", "call", "field"), BAD, ids=[b[0] for b in BAD])
def test_bad_input_names_the_field(name, call, field):
    with pytest.raises(ConfigError) as err:
        call()
    assert err.value.field == field
    assert str(err.value).startswith(field + ": ")


def test_step_too_large_is_a_stability_error_naming_dt():
    with pytest.raises(StabilityError, match=r"^dt: step 0\.2 s is too large") as err:
        simulate(line(), [Constant(T0)], 1.0, dt=0.2, rate=5.0)
    assert err.value.field == "dt"
    assert "needs dt <" in str(err.value)
    # the largest stable step named in the message is indeed accepted
    limit = float(str(err.value).rsplit("dt < ", 1)[1].split()[0])
    rate = 1.0 / (limit * 0.9)
    simulate(line(), [Constant(T0)], 0.5, dt=limit * 0.9, rate=rate)
