"""Overrun boundary (formula and simulation), Campbell crossings and the Hooke's-joint
resonance speeds of Fig. 11 (predicted, and confirmed by simulation)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.boundary import confirm_boundary, critical_torque_ratio, overrun_boundary
from sim.driveline import Driveline, Inertia, Segment, Shaft, series, two_inertia
from sim.elements import HookesJoint
from sim.errors import ConfigError
from sim.excitation import SpeedRamp
from sim.fleet import (
    blade_order,
    campbell,
    firing_order,
    fleet_band,
    hooke_order,
    resonance_speeds,
)
from sim.modal import equivalent_two_inertia, modal_analysis
from sim.simulate import simulate

RPM = 30.0 / math.pi  # rad/s -> rev/min
I1_540, I2_540 = 1.1 * 3.52**2, 11.0 * 1.76**2
I1_1000, I2_1000 = 1.1 * 1.9**2, 11.0 * 0.95**2
K = series([8000.0, 8400.0])
C = series([80.0, 80.0])


def table1(i1: float = I1_540, i2: float = I2_540) -> Driveline:
    return two_inertia(i1, i2, K, C)


# -- the overrun boundary -------------------------------------------------------------------
def test_boundary_formula_limits():
    nu, ratio = 0.1, I1_540 / (I1_540 + I2_540)
    # static limit: the whole alternating load must not exceed the mean times I2/I
    assert critical_torque_ratio(0.0, nu, ratio) == pytest.approx(ratio, rel=1e-12)
    # resonance: amplification 1/(2ν)
    assert critical_torque_ratio(1.0, nu, ratio) == pytest.approx(ratio / (2 * nu), rel=1e-12)
    q = np.linspace(0.05, 3, 60)
    tw, tq = critical_torque_ratio(q, nu, ratio), critical_torque_ratio(q, nu, ratio, "torque")
    assert np.all(tq >= tw)  # the never-pulling clutch opens first
    np.testing.assert_allclose(tq / tw, np.sqrt(1 + (2 * nu * q) ** 2), rtol=1e-12)
    b = overrun_boundary(table1(), [0.0, 3.2652])
    assert b.inertia_ratio == pytest.approx(ratio, rel=1e-12)
    assert b.damping_ratio == pytest.approx(0.1001, abs=5e-5)
    assert b.torque_ratio[1] == pytest.approx(ratio / (2 * b.damping_ratio), rel=1e-4)
    assert set(b.to_frame().columns) == {"frequency_hz", "q", "torque_ratio"}
    with pytest.raises(ConfigError, match="criterion"):
        critical_torque_ratio(1.0, nu, ratio, "bogus")  # type: ignore[arg-type]


@pytest.mark.parametrize("frequency", [1.6, 3.27, 5.0])  # q ≈ 0.5, 1.0, 1.5
def test_boundary_confirmed_by_simulation(frequency):
    """±5 % either side of the boundary: engaged inside, disengaged outside.

    Inside, the steady twist dips to β·margin exactly (the linear response is exact while
    engaged); after 8 time constants the transient is e⁻⁸ ≈ 3e-4 of its start, and 400
    samples per period find the minimum to 3e-5, so 1 % of β is ample.
    """
    t0, margin = 100.0, 0.05
    beta = t0 / K
    (chk,) = confirm_boundary(table1(), [frequency], t0, margin=margin, form="paper")
    assert chk.confirmed, chk.to_dict()
    assert chk.inside_min_twist == pytest.approx(margin * beta, abs=0.01 * beta)
    assert chk.outside_min_twist < 0


def test_boundary_of_the_physical_clutch_is_the_torque_criterion():
    (chk,) = confirm_boundary(table1(), [3.27], 100.0, margin=0.05, form="physical")
    assert chk.confirmed, chk.to_dict()
    # the twist criterion would allow 2 % more amplitude at resonance (ν = 0.1)
    twist = overrun_boundary(table1(), 3.27, "twist").critical_amplitude(100.0)[0]
    assert chk.critical_amplitude < twist * 0.99


# -- Campbell crossings ------------------------------------------------------------------------
def mower(engine_inertia: float = 1.1) -> Driveline:
    return Driveline(
        inertias=(Inertia("tractor", engine_inertia, 3.52), Inertia("mower", 34.0, 1.0)),
        shafts=(Shaft("pto", (Segment(4100.0, 40.0),)),), name="mower",
    )


def test_campbell_crossings_at_predicted_speeds():
    band = fleet_band(mower(), engine_inertia=(0.5, 2.0))
    orders = [hooke_order(), blade_order(3, 1.76), firing_order(4, 3.52)]
    op = (486 / RPM, 594 / RPM)
    res = campbell(band, orders, op, margin=0.1)
    assert len(res.crossings) == 3
    f_lo, f_hi = band.low[0], band.high[0]
    f_n = band.nominal.natural_frequencies[0]
    for c, order in zip(res.crossings, (2.0, 5.28, 7.04), strict=True):
        assert c.order_value == pytest.approx(order, rel=1e-12)
        # the order line f = order·n/60 meets f_n at n = 60·f_n/order
        assert c.speed * RPM == pytest.approx(60 * f_n / order, rel=1e-12)
        assert c.speed_low * RPM == pytest.approx(60 * 0.9 * f_lo / order, rel=1e-12)
        assert c.speed_high * RPM == pytest.approx(60 * 1.1 * f_hi / order, rel=1e-12)
        assert c.below_operating_range and not c.in_operating_range
    # the Hooke line crosses the 2.7-4.5 Hz band at 81-135 rev/min (margin 0)
    h = campbell(band, [hooke_order()], op, margin=0.0).crossings[0]
    assert (h.speed_low * RPM, h.speed_high * RPM) == pytest.approx((81.0, 135.0), abs=1.5)
    assert res.flagged == ()
    # an operating range over the crossing is flagged
    slow = campbell(band, [hooke_order()], (100 / RPM, 120 / RPM))
    assert len(slow.flagged) == 1 and slow.flagged[0].mode == 1
    assert slow.to_dict()["flagged"][0]["order"] == "Hooke's joint 2×"
    with pytest.raises(ConfigError, match="orders"):
        campbell(band, [], op)


def test_campbell_three_inertias_flags_both_modes():
    fr = Driveline(
        inertias=(Inertia("front", 6.0, 1.76), Inertia("engine", 1.1, 3.52),
                  Inertia("rear", 11.0, 1.76)),
        shafts=(Shaft("front", (Segment(33000.0, 650.0, 3.52), Segment(8000.0, 80.0),
                                Segment(8400.0, 80.0))),
                Shaft("rear", (Segment(8000.0, 80.0), Segment(8400.0, 80.0)))),
        drive=1, measured_shaft=1,
    )
    band = fleet_band(fr)
    assert band.n_modes == 2
    res = campbell(band, [hooke_order()], (50 / RPM, 150 / RPM), margin=0.05)
    speeds = sorted(c.speed * RPM for c in res.flagged)
    np.testing.assert_allclose(speeds, 30 * band.nominal.natural_frequencies, rtol=1e-12)


# -- Hooke's joint resonance speeds (Fig. 11) --------------------------------------------------
def test_hooke_resonance_speeds_predicted():
    """Resonance at a p.t.o. speed of ω_n/2: ≈ 98 rev/min at 540, ≈ 181 at 1000 set-up.

    The paper quotes whole rev/min computed from f_n = 3.27 and 6.05 Hz (98.1 and 181.5);
    ±1 rev/min covers that rounding.
    """
    n540 = resonance_speeds(modal_analysis(table1()), hooke_order())[0] * RPM
    n1000 = resonance_speeds(modal_analysis(table1(I1_1000, I2_1000)), hooke_order())[0] * RPM
    assert n540 == pytest.approx(98.0, abs=1.0)
    assert n1000 == pytest.approx(181.0, abs=1.0)
    assert n540 == pytest.approx(60 * 3.2652 / 2, abs=0.01)


def _two_per_rev_amplitude(frame, settle: float) -> float:
    """Amplitude of the machine-speed component at twice the joint input angle (lock-in)."""
    late = frame[frame["time"] >= settle]
    s = late["speed_machine"].to_numpy()
    th = late["angle_tractor"].to_numpy()
    return float(2 * abs(np.mean((s - s.mean()) * np.exp(-2j * th))))


def _peak(speeds: np.ndarray, amps: np.ndarray) -> float:
    i = int(np.argmax(amps))
    assert 0 < i < len(amps) - 1, "the peak must lie inside the scanned speeds"
    p = np.polyfit(speeds[i - 1:i + 2], amps[i - 1:i + 2], 2)
    return float(-p[1] / (2 * p[0]))


def _kinematic_peak(m: np.ndarray, c: np.ndarray, k: np.ndarray, ks: float, cs: float,
                    speeds: np.ndarray) -> float:
    """Speed of the largest linear machine-speed response to the joint's angle error e at
    2× shaft speed: the error sits in the shaft, so it forces (ks + jΩcs)·e."""
    b = np.zeros(m.shape[0])
    b[-1] = 1.0  # the shaft torque drives the machine (last) ...
    if b.size > 1:
        b[-2] = -1.0  # ... and brakes the tractor
    amp = []
    for n in speeds:
        w = 2 * n / RPM
        th = np.linalg.solve(-w * w * m + 1j * w * c + k, b * (ks + 1j * w * cs))
        amp.append(w * abs(th[-1]))
    return float(speeds[int(np.argmax(amp))])


def test_hooke_resonance_confirmed_by_simulation_540():
    """Stepped constant p.t.o. speeds through the Fig. 11 resonance (540 set-up, ν = 0.25).

    The paper holds the engine torque constant (the governor acts below ~1 Hz) and the mean
    speed at ω0. Prescribing the engine's own speed would clamp it and move the resonance to
    √(k/I2)/2 (52 rev/min, the next test), so the mean speed is prescribed on a governor
    node coupled to the engine by a slow spring-damper (0.1 Hz, ζ 0.7): stiff enough to hold
    the speed against the joint's losses, soft enough to move f_n by 0.1 %. The shaft damping
    is set so that the mode's ν is 0.25 as in Fig. 11.

    Expected peak: the model's resonance speed 60·f_n/2 = 98.0 rev/min, shifted up by the
    damping because the joint is a kinematic (angle) source in the shaft: the peak of the
    linear response of this very chain sits at 98.6 rev/min. Tolerances: 0.5 rev/min against
    that linear peak (2.45 rev/min steps refined by a parabola on a peak ~50 rev/min wide
    leave < 0.1; the rest is the joint's parametric, 4×-order and second-order effects at
    25°), and 2 % against 60·f_n/2 of the two-inertia model (damped-peak shift ≤ 1.3 % for
    ν = 0.25, governor 0.1 %, interpolation).
    """
    i_t = I1_540 + I2_540
    wg = 2 * math.pi * 0.1
    kg, cg = i_t * wg**2, 2 * 0.7 * i_t * wg
    nominal = 30 * modal_analysis(table1()).natural_frequencies[0]  # 60·f_n/2 rev/min

    def chain(speed: float, c: float) -> Driveline:
        return Driveline(
            inertias=(Inertia("governor", 1.0), Inertia("tractor", I1_540),
                      Inertia("machine", I2_540)),
            shafts=(Shaft("governor", (Segment(kg, cg),)),
                    Shaft("pto", (Segment(2 * K, 2 * c), Segment(2 * K, 2 * c)),
                          hooke=HookesJoint(math.radians(25.0)))),
            speed=speed, drive=0, measured_shaft=1,
        )

    from scipy.optimize import brentq

    c = brentq(lambda c: modal_analysis(chain(10.0, c), fixed=["governor"]).damping_ratios[-1]
               - 0.25, 1.0, 300.0, xtol=1e-10)
    mr = modal_analysis(chain(10.0, c), fixed=["governor"])
    f_n, nu = mr.natural_frequencies[-1], mr.damping_ratios[-1]
    assert 30 * f_n == pytest.approx(nominal, rel=2e-3)  # the governor barely moves f_n
    m, cm, km = (a[1:, 1:] for a in chain(10.0, c).matrices())
    predicted = _kinematic_peak(m, cm, km, K, c, np.linspace(80, 120, 4001))
    speeds = nominal * np.linspace(0.85, 1.15, 13)
    amps = []
    settle = max(8 / (nu * 2 * math.pi * f_n), 6 / (0.7 * wg))
    for n in speeds:
        w = n / RPM
        dur = settle + 8 * math.pi / w  # + 8 forcing periods
        fr = simulate(chain(w, c), [SpeedRamp(w, w, 0.0, 0.0, target="governor")], dur,
                      rate=500.0).frame
        late = fr[fr["time"] >= settle]
        assert late["speed_tractor"].mean() * RPM == pytest.approx(n, rel=1e-3)  # held
        amps.append(_two_per_rev_amplitude(fr, settle))
    peak = _peak(speeds, np.array(amps))
    assert peak == pytest.approx(predicted, abs=0.5)
    assert peak == pytest.approx(nominal, rel=0.02)
    assert abs(peak - 98.0) < 2.0


def test_prescribed_engine_speed_moves_the_resonance():
    """With the engine's speed prescribed it cannot vibrate: the machine rings on the shaft
    spring alone, √(k/I2)/2 = 52.4 rev/min (modal_analysis(fixed=[engine])), not 98."""
    eq = equivalent_two_inertia(I1_540, I2_540, K)
    c = 0.25 * eq.critical_damping

    def dl(speed: float) -> Driveline:
        return two_inertia(I1_540, I2_540, K, c, hooke=HookesJoint(math.radians(25.0)),
                           speed=speed)

    mr = modal_analysis(dl(10.0), fixed=["tractor"])
    nominal = 30 * mr.natural_frequencies[0]
    assert nominal == pytest.approx(15 * math.sqrt(K / I2_540) / math.pi, rel=1e-12)
    m, cm, km = dl(10.0).matrices()
    predicted = _kinematic_peak(m[1:, 1:], cm[1:, 1:], km[1:, 1:], K, c,
                                np.linspace(40, 65, 2501))
    speeds = nominal * np.linspace(0.85, 1.15, 13)
    settle = 8 / (mr.damping_ratios[0] * mr.omega_n[0])
    amps = []
    for n in speeds:
        w = n / RPM
        fr = simulate(dl(w), [SpeedRamp(w, w, 0.0, 0.0, target="tractor")],
                      settle + 8 * math.pi / w, rate=500.0).frame
        amps.append(_two_per_rev_amplitude(fr, settle))
    peak = _peak(speeds, np.array(amps))
    assert peak == pytest.approx(predicted, abs=0.5)
    assert abs(peak - 98.0) > 40
