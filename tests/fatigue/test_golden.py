"""Golden vectors of /work/shared/reference/FATIGUE.md (ASTM E1049-85, ISO 12110-2, pyLife,
WAFO, OpenFAST, fatpack). Exact comparisons where the reference values are exact binary
numbers; published decimals are compared to the digits they are published with."""

import numpy as np
import pytest

from ident import fatigue as F

S = [-2, 1, -3, 5, -1, 3, -4, 4, -2]


def pairs(c):
    return sorted(zip(c.range.tolist(), c.count.tolist(), strict=True))


def test_astm_rainflow_fig6_half_residue():
    c = F.rainflow(S)  # residue policy "half" (ASTM)
    agg = {}
    for r, n in pairs(c):
        agg[r] = agg.get(r, 0) + n
    assert agg == {3: 0.5, 4: 1.5, 6: 0.5, 8: 1.0, 9: 0.5}
    assert c.total_count == 4.0


def test_astm_rainflow_with_means_and_indices_in_order():
    # iamlikeme/rainflow TEST_CASE_1: (range, mean, count, i_start, i_end), same order
    expected = [(3, -0.5, 0.5, 0, 1), (4, -1, 0.5, 1, 2), (4, 1, 1, 4, 5), (8, 1, 0.5, 2, 3),
                (9, 0.5, 0.5, 3, 6), (8, 0, 0.5, 6, 7), (6, 1, 0.5, 7, 8)]
    c = F.rainflow(S)
    got = list(zip(c.range, c.mean, c.count, c.start_index, c.end_index, strict=True))
    assert got == expected
    assert c.residue.value.tolist() == [-2, 1, -3, 5, -4, 4, -2]


@pytest.mark.parametrize("method", ["astm", "fourpoint"])
def test_astm_repeated_history_fig7(method):
    c = F.rainflow(S, method=method, residue="repeated")
    assert pairs(c) == [(3, 1), (4, 1), (7, 1), (9, 1)]


def test_residue_policies_full_and_discard():
    assert F.rainflow(S, residue="full").total_count == 7.0
    d = F.rainflow(S, residue="discard")
    assert pairs(d) == [(4, 1)]
    assert len(d.residue) == 7  # the residue is returned whatever the policy


def test_range_pair_fig5():
    assert pairs(F.range_pair(S)) == [(3, 1), (4, 1), (6, 1), (8, 1)]


def test_simple_range_fig4():
    agg = {}
    for r, n in pairs(F.simple_range(S)):
        agg[r] = agg.get(r, 0) + n
    assert agg == {3: 0.5, 4: 1, 6: 1, 7: 0.5, 8: 1}


def test_binned_counts_right_edge_labelled():
    c = F.rainflow(S)  # bins (lo, hi], labelled by hi, as rainflow.count_cycles
    assert F.range_histogram(c, nbins=9).as_pairs() == [
        (1, 0), (2, 0), (3, .5), (4, 1.5), (5, 0), (6, .5), (7, 0), (8, 1), (9, .5)]
    assert F.range_histogram(c, binsize=2).as_pairs() == [
        (2, 0), (4, 2.0), (6, .5), (8, 1), (10, .5)]


def test_level_crossing_fig2():
    x = [-0.8, 1.3, 0.7, 3.4, 0.7, 2.5, -1.4, -0.5, -2.3, -2.2, -2.6, -2.4, -3.3, 1.5, 0.6,
         3.4, -0.5]
    lc = F.level_crossings(x, levels=range(-3, 4), reference=0.0)
    assert lc.as_pairs() == [(-3, 1), (-2, 1), (-1, 2), (0, 2), (1, 5), (2, 3), (3, 2)]


def test_peak_counting_fig3():
    x = [0, 1.5, 0.5, 3.5, 0.5, 2.5, -1.5, -0.5, -2.5, -2.0, -2.7, -2.5, -3.5, 1.5, 0.5, 3.5,
         -0.5]
    assert F.peak_counts(x, reference=0.0).as_pairs() == [
        (-3.5, 1), (-2.7, 1), (-2.5, 1), (-1.5, 1), (1.5, 2), (2.5, 1), (3.5, 2)]


def test_iso12110_fourpoint_closed_cycles_and_residue():
    rev = [4, 7, 2, 10, 5, 9, 3, 4, 2, 12, 5, 11, 1, 4, 3, 10, 6, 12, 4, 8, 1, 9, 4, 6]
    c = F.rainflow(rev, method="fourpoint", residue="discard")
    got = list(zip(c.from_value.tolist(), c.to_value.tolist(), strict=True))
    assert got == [(5, 9), (3, 4), (10, 2), (5, 11), (4, 3), (10, 6), (4, 8), (1, 12)]
    assert c.residue.value.tolist() == [4, 7, 2, 12, 1, 9, 4, 6]


def test_pylife_haibach_fourpoint_with_indices():
    x = [2, 5, 3, 6, 2, 3, 1, 6, 1, 4, 2, 3, 1, 4, 2, 5, 3, 4, 2]
    c = F.rainflow(x, method="fourpoint", residue="discard")
    assert c.from_value.tolist() == [5, 2, 1, 2, 1, 4, 3]
    assert c.to_value.tolist() == [3, 3, 6, 3, 4, 2, 4]
    assert c.start_index.tolist() == [1, 4, 6, 10, 8, 13, 16]
    assert c.end_index.tolist() == [2, 5, 7, 11, 9, 14, 17]
    assert c.residue.value.tolist() == [2, 6, 1, 5, 2]
    assert c.residue.index.tolist() == [0, 3, 12, 15, 18]


def test_wafo_min_max():
    mm = F.min_max(S)
    assert mm.min_to_max.from_value.tolist() == [-2, -3, -1, -4]
    assert mm.min_to_max.to_value.tolist() == [1, 5, 3, 4]
    assert mm.min_to_max.range.tolist() == [3, 8, 4, 8]
    assert mm.max_to_min.range.tolist() == [4, 6, 7, 6]


OPENFAST = np.array([-2.0, 0, 1, 0, -3, 0, 5, 0, -1, 0, 3, 0, -4, 0, 4, 0, -2])


@pytest.mark.parametrize(("neq", "expected"), [
    (1, [10.3040, 9.5874, 9.0726]), (17, [4.0073, 4.7216, 5.6579])])
def test_del_unbinned_exact_cycles(neq, expected):
    c = F.rainflow(OPENFAST)
    got = F.damage_equivalent_load(c, [3, 4, 6], neq)
    np.testing.assert_allclose(got, expected, atol=5e-5)  # published to 4 decimals


@pytest.mark.parametrize(("neq", "expected"), [
    (1, [10.3111, 9.5943, 9.0789]), (17, [4.0101, 4.7250, 5.6619])])
def test_del_binned_openfast(neq, expected):
    # OpenFAST/wetb eq_load(no_bins=50, rainflow_windap): the signal is first quantised to
    # 255 levels (WINDAP); cycles are then binned in 50 bins from 0 and each bin takes its
    # count-weighted mean range. Quantisation is theirs, the counting and DEL are ours.
    off = OPENFAST.min()
    gain = (OPENFAST - off).max() / 255.0
    q = np.round((OPENFAST - off) / gain)
    c = F.rainflow(q)
    got = F.damage_equivalent_load(c.range * gain, [3, 4, 6], neq, counts=c.count, bins=50)
    np.testing.assert_allclose(got, expected, atol=5e-5)  # published to 4 decimals


SR = np.array([10.0, 30, 24, 90])
SM = np.array([20.0, 40, 32, 0])


@pytest.mark.parametrize(("method", "su", "expected"), [
    ("goodman", 510, [10.408163, 32.553191, 25.606695, 90]),
    ("goodman", 720, [10.285714, 31.764706, 25.116279, 90]),
    ("swt", None, [22.360680, 57.445626, 45.956501, 90]),
])
def test_mean_stress_fatpack_values(method, su, expected):
    got = F.mean_stress_correction(SR, SM, method, su)
    np.testing.assert_allclose(got, expected, atol=5e-7)  # published to 6 decimals


def test_gerber_closed_form():
    # fatpack has no Gerber; closed form S / (1 - (Sm/Su)^2) at su = 510
    got = F.mean_stress_correction(SR, SM, "gerber", 510)
    np.testing.assert_allclose(got, SR / (1 - (SM / 510) ** 2), rtol=1e-15)
    assert got[0] == pytest.approx(10.0154024, abs=1e-7)  # 10 / (1 - (20/510)**2) by hand
