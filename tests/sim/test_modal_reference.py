"""Linear modal analysis against the paper's numbers (MODEL.md section 7), opentorsion and a
hand-built eigenproblem.

Tolerances: the paper prints 3-4 significant figures, so a printed value v with last digit
d is matched to ±d/2 (e.g. f_n = 3.27 Hz to ±0.005 Hz); comparisons between two exact
eigen-solutions of the same matrices are held to 1e-9 relative (round-off only).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import linalg

from sim.driveline import Driveline, Inertia, Segment, Shaft, series, two_inertia
from sim.elements import Hardening, Overrun
from sim.errors import ConfigError
from sim.fleet import fleet_band, with_stiffness
from sim.modal import TwoInertia, equivalent_two_inertia, modal_analysis

TABLE1_RATIOS = {540: (3.52, 1.76), 1000: (1.9, 0.95)}


def table1(rpm: int = 540, c_scale: float = 1.0) -> Driveline:
    """Crolla (1978) Table 1: tractor 1.1 kg·m², 8000 N·m/rad, 80 N·m·s/rad; mower 11 kg·m²,
    8400 N·m/rad, 80 N·m·s/rad; stiffness and damping already on the p.t.o. shaft."""
    n_e, n_m = TABLE1_RATIOS[rpm]
    return Driveline(
        inertias=(Inertia("tractor", 1.1, n_e), Inertia("mower", 11.0, n_m)),
        shafts=(Shaft("pto", (Segment(8000.0, 80.0 * c_scale), Segment(8400.0, 80.0 * c_scale))),),
        name=f"table1-{rpm}", speed=rpm * math.pi / 30.0,
    )


def front_rear() -> Driveline:
    """Fig. 12: front machine - engine - rear machine; crankshaft ~100× the driveline."""
    return Driveline(
        inertias=(Inertia("front", 6.0, 1.76), Inertia("engine", 1.1, 3.52),
                  Inertia("rear", 11.0, 1.76)),
        shafts=(
            Shaft("front", (Segment(33000.0, 650.0, 3.52), Segment(8000.0, 80.0),
                            Segment(8400.0, 80.0))),
            Shaft("rear", (Segment(8000.0, 80.0), Segment(8400.0, 80.0))),
        ),
        drive=1, measured_shaft=1, name="front-rear",
    )


def mower(engine_inertia: float = 1.1, k: float = 4100.0) -> Driveline:
    """Section 2's 2.2 m twin-drum mower: I2 = 34 kg·m² referred, n_e = 3.52."""
    return Driveline(
        inertias=(Inertia("tractor", engine_inertia, 3.52), Inertia("mower", 34.0, 1.0)),
        shafts=(Shaft("pto", (Segment(k, 40.0),)),), name="mower",
    )


# -- Table 1 ----------------------------------------------------------------------------------
def test_table1_540_reproduces_the_paper():
    r = modal_analysis(table1(540))
    i1, i2 = r.inertias
    assert i1 == pytest.approx(13.63, abs=0.005)
    assert i2 == pytest.approx(34.07, abs=0.005)
    assert r.stiffness[0] == pytest.approx(4098, abs=0.5)
    assert r.damping[0] == pytest.approx(40.0, abs=1e-12)
    assert r.n_modes == 1  # the rigid-body mode is excluded
    assert r.natural_frequencies[0] == pytest.approx(3.27, abs=0.005)
    assert r.damping_ratios[0] == pytest.approx(0.100, abs=0.0005)
    # ω_n = 20.52 rad/s as checked with opentorsion in MODEL.md
    assert r.omega_n[0] == pytest.approx(20.52, abs=0.005)


def test_table1_1000_almost_doubles_the_frequency():
    r540, r1000 = modal_analysis(table1(540)), modal_analysis(table1(1000))
    assert r1000.natural_frequencies[0] == pytest.approx(6.05, abs=0.005)
    assert r1000.damping_ratios[0] == pytest.approx(0.186, abs=0.0005)
    assert r1000.damping[0] == r540.damping[0]  # "with c unchanged"
    ratio = r1000.natural_frequencies[0] / r540.natural_frequencies[0]
    assert 1.8 < ratio < 2.0  # "almost double" (1.853)


def test_table1_against_opentorsion():
    """Independent check with opentorsion's Assembly (test-only dependency)."""
    ot = pytest.importorskip("opentorsion")
    d = table1(540)
    m, c, k = d.matrices()
    asm = ot.Assembly(
        shaft_elements=[ot.Shaft(0, 1, k=float(k[0, 0]), c=float(c[0, 0]))],
        disk_elements=[ot.Disk(0, I=float(m[0, 0])), ot.Disk(1, I=float(m[1, 1]))],
    )
    wn, _wd, zeta = asm.modal_analysis()
    # opentorsion lists |λ| ascending: the two rigid-body zeros, then the conjugate pair
    w_ot, z_ot = float(wn[-1]), float(zeta[-1])
    assert w_ot == pytest.approx(20.52, abs=0.005)
    assert z_ot == pytest.approx(0.1001, abs=0.00005)
    r = modal_analysis(d)
    # |λ| of the damped eigenvalue: ω_d / √(1 − ν²); same matrices, so round-off only
    w_ours = 2 * math.pi * r.damped_natural_frequencies[0] / math.sqrt(1 - r.damping_ratios[0]**2)
    assert w_ours == pytest.approx(w_ot, rel=1e-9)
    assert r.damping_ratios[0] == pytest.approx(z_ot, rel=1e-9)


def test_equivalent_two_inertia_equals_the_chain_solution():
    d = table1(540)
    eq = TwoInertia.from_driveline(d)
    r = modal_analysis(d)
    assert eq.natural_frequency == pytest.approx(r.natural_frequencies[0], rel=1e-12)
    assert eq.damping_ratio == pytest.approx(r.damping_ratios[0], rel=1e-9)
    assert eq.damped_frequency == pytest.approx(r.damped_natural_frequencies[0], rel=1e-9)
    assert eq.inertia == pytest.approx(13.62944 * 34.0736 / (13.62944 + 34.0736), rel=1e-12)
    with pytest.raises(ConfigError, match="i2"):
        equivalent_two_inertia(13.6, -1.0, 4098.0)
    with pytest.raises(ConfigError, match="3"):
        TwoInertia.from_driveline(front_rear())


# -- fleet bands (section 2) --------------------------------------------------------------
def test_mower_band_over_engine_inertia():
    b = fleet_band(mower(), engine_inertia=(0.5, 2.0))
    assert b.low[0] == pytest.approx(2.7, abs=0.05)  # printed to one decimal
    assert b.high[0] == pytest.approx(4.5, abs=0.05)
    assert b.extreme(1, "low")["engine_inertia"] == 2.0  # heavy engine: low frequency
    assert b.extreme(1, "high")["engine_inertia"] == 0.5


def test_mower_band_with_stiffness_varying():
    b = fleet_band(mower(), engine_inertia=(0.5, 2.0), stiffness=(2000.0, 8000.0))
    assert b.low[0] == pytest.approx(1.9, abs=0.05)
    assert b.high[0] == pytest.approx(6.2, abs=0.05)
    assert b.extreme(1, "low") == {"engine_inertia": 2.0, "engine_ratio": 3.52,
                                   "stiffness": 2000.0}
    assert b.extreme(1, "high") == {"engine_inertia": 0.5, "engine_ratio": 3.52,
                                    "stiffness": 8000.0}
    # the corner values are eqs. 15-16 exactly
    lo = equivalent_two_inertia(2.0 * 3.52**2, 34.0, 2000.0).natural_frequency
    assert b.low[0] == pytest.approx(lo, rel=1e-12)
    assert len(b.grid) == 25


def test_three_inertia_band_extremes_at_corners():
    """Rayleigh monotonicity: random interior tractors stay inside the corner band."""
    rng = np.random.default_rng(7)
    b = fleet_band(front_rear(), engine_inertia=(0.5, 2.0), stiffness=(2000.0, 8000.0),
                   points=2)
    assert b.n_modes == 2 and len(b.grid) == 4
    for ie, k in zip(rng.uniform(0.5, 2.0, 20), rng.uniform(2000.0, 8000.0, 20), strict=True):
        d = front_rear().with_inertia(1, inertia=float(ie))
        f = modal_analysis(with_stiffness(d, 1, float(k))).natural_frequencies
        assert np.all(f >= b.low * (1 - 1e-12)) and np.all(f <= b.high * (1 + 1e-12))


# -- three inertias and mode shapes -----------------------------------------------------------
def test_front_rear_against_hand_built_eig():
    d = front_rear()
    r = modal_analysis(d)
    assert r.n_modes == 2  # "two natural frequencies to be avoided"
    i0, i1, i2 = 6.0 * 1.76**2, 1.1 * 3.52**2, 11.0 * 1.76**2
    k01 = series([33000.0 * 3.52**2, 8000.0, 8400.0])
    c01 = series([650.0 * 3.52**2, 80.0, 80.0])
    k12, c12 = series([8000.0, 8400.0]), series([80.0, 80.0])
    assert 33000.0 * 3.52**2 / k12 == pytest.approx(100, rel=0.01)  # crankshaft ~100×
    m = np.diag([i0, i1, i2])
    k = np.array([[k01, -k01, 0], [-k01, k01 + k12, -k12], [0, -k12, k12]])
    c = np.array([[c01, -c01, 0], [-c01, c01 + c12, -c12], [0, -c12, c12]])
    w2 = np.sort(linalg.eig(k, m, right=False).real)
    assert w2[0] == pytest.approx(0.0, abs=1e-9 * w2[-1])  # rigid body
    f_undamped = np.sqrt(w2[1:]) / (2 * np.pi)
    a = np.block([[np.zeros((3, 3)), np.eye(3)], [-np.linalg.solve(m, k), -np.linalg.solve(m, c)]])
    lam = linalg.eig(a, right=False)
    lam = lam[lam.imag > 1e-6]
    lam = lam[np.argsort(np.abs(lam))]
    np.testing.assert_allclose(r.natural_frequencies, f_undamped, rtol=1e-9)
    np.testing.assert_allclose(r.damped_natural_frequencies, lam.imag / (2 * np.pi), rtol=1e-9)
    np.testing.assert_allclose(r.damping_ratios, -lam.real / np.abs(lam), rtol=1e-9)
    # the preset's comment quotes 2.05 and 4.42 Hz
    np.testing.assert_allclose(r.natural_frequencies, [2.05, 4.42], atol=0.005)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_mode_shapes_orthogonal_and_momentum_free(seed):
    rng = np.random.default_rng(seed)
    n = 5
    d = Driveline(
        inertias=tuple(Inertia(f"i{j}", float(v), float(rr)) for j, (v, rr) in
                       enumerate(zip(rng.uniform(0.5, 20, n), rng.uniform(0.5, 3, n),
                                     strict=True))),
        shafts=tuple(Shaft(f"s{j}", (Segment(float(rng.uniform(1e3, 1e5)),
                                             float(rng.uniform(5, 100))),))
                     for j in range(n - 1)),
    )
    r = modal_analysis(d)
    m, _c, k = d.matrices()
    phi = r.mode_shapes
    assert phi.shape == (n, n - 1)
    gm = phi.T @ m @ phi
    gk = phi.T @ k @ phi
    off = ~np.eye(n - 1, dtype=bool)
    scale = np.sqrt(np.outer(np.diag(gm), np.diag(gm)))
    assert np.max(np.abs(gm[off]) / scale[off]) < 1e-10  # M-orthogonal
    assert np.max(np.abs(gk[off]) / np.sqrt(np.outer(np.diag(gk), np.diag(gk)))[off]) < 1e-10
    np.testing.assert_allclose(np.diag(gm), r.modal_masses, rtol=1e-10)
    # K·φ = ω²·M·φ and no rigid-body content (Σ I_i φ_i = 0)
    np.testing.assert_allclose(k @ phi, m @ phi * r.omega_n**2, atol=1e-8 * np.abs(k).max())
    np.testing.assert_allclose(np.diag(m) @ phi, 0.0, atol=1e-10 * np.diag(m).sum())
    assert np.allclose(np.max(np.abs(phi), axis=0), 1.0)
    assert np.all(np.diff(r.natural_frequencies) > 0)


def test_fixed_inertia_grounds_it():
    """A prescribed engine speed leaves the machine on the shaft spring: √(k/I2)."""
    d = table1(540)
    r = modal_analysis(d, fixed=["tractor"])
    i2, k = 11.0 * 1.76**2, series([8000.0, 8400.0])
    assert r.n_modes == 1 and r.fixed == ("tractor",)
    assert r.natural_frequencies[0] == pytest.approx(math.sqrt(k / i2) / (2 * math.pi), rel=1e-12)
    assert r.damping_ratios[0] == pytest.approx(40.0 / (2 * math.sqrt(k * i2)), rel=1e-9)
    assert r.mode_shapes[0, 0] == 0.0
    with pytest.raises(ConfigError, match="unknown inertia"):
        modal_analysis(d, fixed=["nope"])


def test_overdamped_mode():
    eq = equivalent_two_inertia(13.6, 34.0, 4100.0, 0.0)
    c = 3.0 * eq.critical_damping  # ν = 3
    r = modal_analysis(two_inertia(13.6, 34.0, 4100.0, c))
    assert r.damping_ratios[0] == pytest.approx(3.0, rel=1e-9)
    assert r.damped_natural_frequencies[0] == 0.0
    assert r.natural_frequencies[0] == pytest.approx(eq.natural_frequency, rel=1e-12)


def test_nonlinear_elements_linearised_in_contact():
    base = two_inertia(13.63, 34.07, 4098.0, 40.0)
    with_overrun = two_inertia(13.63, 34.07, 4098.0, 40.0, elements=(Overrun(),))
    f0 = modal_analysis(base).natural_frequencies[0]
    assert modal_analysis(with_overrun).natural_frequencies[0] == pytest.approx(f0, rel=1e-14)
    hard = two_inertia(13.63, 34.07, 4098.0, 40.0, elements=(Hardening(2.0e5),))
    y0 = 0.05  # tangent stiffness k + k1·|y| = 4098 + 10000
    f = modal_analysis(hard, operating_twist=np.array([y0])).natural_frequencies[0]
    assert f == pytest.approx(f0 * math.sqrt((4098.0 + 2.0e5 * y0) / 4098.0), rel=1e-12)


def test_result_tables():
    r = modal_analysis(front_rear())
    fr = r.to_frame()
    assert list(fr.columns) == ["mode", "natural_frequency_hz", "damped_frequency_hz",
                                "damping_ratio", "modal_mass", "shape_front", "shape_engine",
                                "shape_rear"]
    d = r.to_dict()
    assert d["natural_frequencies_hz"] == pytest.approx(list(r.natural_frequencies))
    assert set(d["inertias"]) == {"front", "engine", "rear"}
    assert d["stiffness"]["rear"] == pytest.approx(4097.56, abs=0.01)


def test_bad_driveline_names_the_field():
    d = table1(540).with_inertia(1, inertia=-11.0)
    with pytest.raises(ConfigError, match=r"inertia\[1\] \(mower\)"):
        modal_analysis(d)
