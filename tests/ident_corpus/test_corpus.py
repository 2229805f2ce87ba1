"""Acceptance test of ``ident.fit`` on the independent corpus (issue 9, item 1).

Every recording of :mod:`.cases` (made without ptoid's simulator, writers or sensor models:
see :mod:`.generate`, :mod:`.reference`, :mod:`.sensors`) is ingested with its
``*.signals.toml`` and fitted with ``ident.fit(table)`` — default options: ``model="auto"``,
no driveline, no truth. Only then is the result compared with the truth:

* the selected model equals the true element set in ≥ 95 % of the cases (three inertias
  fitted as two count as ``linear``);
* where the model is right: k within 1 %, c within 5 %, backlash / free play within 5 %,
  slip torque within 3 %, k1 within 10 %;
* in every case: I1 and I2 within 5 %, the model's first natural frequency within 1 % of the
  truth (three inertias: the lower natural frequency of the three-inertia model, with
  I1_eff = I0 + I1 as the I1 truth);
* interval coverage of the 95 % intervals (``parameters[name].ci95``) of the varied physical
  parameters (the true model's k, c, backlash, freeplay, slip_torque, k1 and I1, I2 in every
  case; a parameter not reported or without interval does not cover): share ≥ 90 % AND
  count ≥ the 1 % lower quantile of Binomial(N, 0.95) (``scipy.stats.binom.ppf``);
* ``reliable`` is True for every in-model case (all but the three-inertia ones);
* every fit returns (its time is recorded in the score table, not asserted).

Note on the truth: the torque telemetry has one common gain error of ±0.5-1 % on shaft and
load torque (see :mod:`.sensors`). The truth is the physical value, so every
torque-derived parameter (k, c, T_s, k1, I1, I2) carries that calibration error, which no
fit can remove from the data; f_n and angles do not. The gain of each case is in its
``truth.json`` (``sensors.gain``, ``apparent_with_gain``).

The tolerances are the issue's; do not loosen them here to make the fit pass. The counts the
fit achieves against them today are in ``ACHIEVED`` (and the README). The issue's shares
(95 % right model, 90 % coverage and the binomial bound) are asserted as they stand; the
per-parameter tolerances do not hold in every case yet, and the issue says so.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import binom

from . import score
from .cases import CASES

TOLERANCES = {"k": 0.01, "c": 0.05, "backlash": 0.05, "freeplay": 0.05, "slip_torque": 0.03,
              "k1": 0.10, "I1": 0.05, "I2": 0.05, "fn": 0.01}
MODEL_RIGHT_SHARE = 0.95
COVERAGE_SHARE = 0.90
COVERAGE_NOMINAL = 0.95
COVERAGE_QUANTILE = 0.01

NAMES = [c.name for c in CASES]
IN_MODEL = [c.name for c in CASES if c.in_model]
CHANNELS = ("time", "torque", "speed_in", "speed_out", "load_torque")


@pytest.fixture(scope="module")
def evaluation(fits, truths, corpus_dir: Path) -> dict:
    ev = score.evaluate(fits, truths, TOLERANCES)
    text = score.table(ev, TOLERANCES, MODEL_RIGHT_SHARE)
    (corpus_dir.parent / "last_score.txt").write_text(text + "\n")
    print("\n" + text)
    return ev


def _row(ev: dict, name: str) -> dict:
    return next(r for r in ev["rows"] if r["case"] == name)


# -- the corpus itself (independent of ident) ---------------------------------------------
def test_corpus_size_and_spread():
    assert len(CASES) >= 30
    models = {c.model for c in CASES}
    assert models == {"linear", "backlash", "overrun", "freeplay-overrun", "slip", "hardening"}
    assert {c.fmt for c in CASES} == {"blf", "asc", "log", "mcap"}
    assert any(c.variant == "3as2" for c in CASES)
    assert max(c.duration for c in CASES) >= 600 and min(c.duration for c in CASES) >= 20
    assert sum(20 <= c.duration <= 60 for c in CASES) > len(CASES) / 2


@pytest.mark.parametrize("name", NAMES)
def test_truth_elements_act(truths, name):
    """The element of each case acts in the record (else its label would be wrong)."""
    tr = truths[name]
    p, a = tr["parameters"], tr["activity"]
    assert 2000 <= p["k"] <= 8000 and 20 <= p["c"] <= 80
    assert 5 <= p["I1"] <= 20 and 20 <= p["I2"] <= 50
    assert 1.5 < tr["natural_frequency_hz"] < 8.0
    m = tr["model"]
    if m == "backlash":
        assert math.radians(0.5) <= p["backlash"] <= math.radians(2.0)
        assert a["free_share"] > 0.01 and a["negative_contact_share"] > 0.005
    elif m in ("overrun", "freeplay-overrun"):
        assert a["disengaged_share"] > 0.01 and a["disengagements"] >= 3
    elif m == "slip":
        assert a["slip_events"] >= 2 and p["slip_torque"] > tr["load"]["mean_Nm"]
    elif m == "hardening":
        assert a["stiffness_rise"] >= 0.2


@pytest.mark.parametrize("name", NAMES)
def test_recording_ingests(corpus_dir, truths, name):
    """``pipelines.recordings.ingest`` reads every recording into SI, p.t.o.-referred channels."""
    from pipelines.recordings.ingest import ingest

    tr = truths[name]
    tab = ingest(corpus_dir / tr["file"], corpus_dir / tr["signals"]).table
    for ch in CHANNELS:
        assert ch in tab.columns, f"{ch} missing; columns {list(tab.columns)}"
    assert abs(float(tab["time"].iloc[-1]) - tr["duration_s"]) < 0.1
    om = tr["drive"]["mean_speed_rad_s"]
    for ch in ("speed_in", "speed_out"):
        v = tab[ch].to_numpy(dtype=float)
        assert np.mean(np.isfinite(v)) > 0.95
        assert abs(np.nanmean(v) / om - 1.0) < 0.02, ch
    # the load transducer: gain·T_L + offset (sensors.py), in N·m
    sen = tr["sensors"]
    expect = sen["gain"] * tr["load"]["mean_Nm"] + sen["torque_offsets_Nm"]["load"]
    got = float(np.nanmean(tab["load_torque"].to_numpy(dtype=float)))
    assert abs(got - expect) < 0.05 * tr["load"]["sd_Nm"] + 2.0


# -- the identification ---------------------------------------------------------------------
# The shares (MODEL_RIGHT_SHARE, COVERAGE_SHARE) are met and asserted as such; its
# per-parameter tolerances (TOLERANCES) are not met in every case yet. What the fit achieves
# today on this corpus is stated in the README and asserted here (each count may fall by at
# most one case: a borderline case can flip with the CPU's floating point). The issue stays
# open until the tolerances hold; raise these as it improves.
ACHIEVED = {
    "model_right": 36,            # of 36
    "k": 33, "c": 36,             # within 1 % / 5 %, of the 36 right-model cases
    "backlash": 5, "freeplay": 4, "slip_torque": 4, "k1": 4,   # of 5, 4, 4, 5
    "I1": 36, "I2": 36,           # within 5 %, of 36
    "fn": 36,                     # within 1 %, of 36
    "pitch": 10,                  # sprag or memory right, of the 10 right-model overrun cases
    "coverage": 155,              # of 162 nominal 95 % intervals (the issue: ≥ 147)
    "reliable": 32,               # of the 32 in-model cases
    "k_op": 5,                    # hardening k at the operating twist within 1 %, of 5
    "k_op_covered": 4,            # ... and its 95 % interval covering the truth, of 5
}
SLACK = 1


def _index(name: str) -> int:
    """Position of the corpus case ``name`` in :data:`CASES`."""
    return [c.name for c in CASES].index(name)


def _corpus_table(corpus_dir, name: str):
    """The signal table of committed case ``name``, ingested with its channel map."""
    from pipelines.recordings.ingest import ingest

    case = next(c for c in CASES if c.name == name)
    f = Path(corpus_dir) / f"{name}.{case.fmt}"
    return ingest(f, Path(f"{f}.signals.toml")).table


def _auto_draw(name: str, seed: int, model: str) -> dict:
    """Draw ``seed`` of case ``name``'s sensor chain (:func:`.redraw.run_seed`), fitted with
    auto selection: asserts that ``model`` is selected with k within 1 % and c within 5 %
    of the truth times the draw's gain, and returns the row for further checks."""
    from .redraw import run_seed

    row = run_seed(_index(name), seed, speed_noise=True, auto=True)
    assert row["model"] == model, row
    assert abs(row["k"]) < 0.01 and abs(row["c"]) < 0.05, row
    return row


def test_every_fit_returns(evaluation):
    errors = evaluation["summary"]["errors"]
    assert not errors, "\n".join(f"{k}: {v}" for k, v in errors.items())


def test_model_selection(evaluation):
    s = evaluation["summary"]
    wrong = [f"{r['case']}: {r['true_model']} → {r['fitted_model']}"
             for r in evaluation["rows"] if not r["model_ok"]]
    msg = f"model right in {s['model_right']}/{s['cases']}; wrong: " + "; ".join(wrong)
    assert s["model_right"] >= ACHIEVED["model_right"] - SLACK, msg
    assert s["model_right"] >= MODEL_RIGHT_SHARE * s["cases"], msg   # the share


def test_one_sided_slip_says_the_zero_is_not_separable(fits, truths):
    # every corpus slip clutch slips in the load's direction only (the torque never
    # reverses): the slip torque then carries the transducer's zero offset, and says so
    cases = [n for n, t in truths.items() if t["model"] == "slip" and fits[n].get("model")
             == "slip"]
    assert cases
    for n in cases:
        assert any("one direction only" in x for x in fits[n]["notes"]), (n, fits[n]["notes"])
    for n in truths:
        if fits[n].get("model") != "slip":
            assert not any("one direction only" in x for x in fits[n].get("notes", [])), n


def test_slip_detection_note_where_the_twist_error_hides_the_slips(fits, truths):
    """The fit says when the twist's error exceeds the offset jump that confirms a slip
    (slip-02: 100 Hz ISOBUS speeds, 23 slips in 45 s), and not where the slips stand out
    (slip-01, slip-03: toothed wheel) or where the blended machine speed (ident.fusion)
    keeps the twist's error below the jump (slip-04: 50 Hz ISOBUS speed, blended above
    2.4 Hz; it had the note before the blending). c is within 5 % in all four."""
    noted = {n for n, f in fits.items()
             if any(x.startswith("slip detection:") for x in f.get("notes", []))}
    assert noted == {"slip-02"}, noted
    for n in ("slip-01", "slip-02", "slip-03", "slip-04"):
        err = abs(fits[n]["parameters"]["c"]["value"] / truths[n]["parameters"]["c"] - 1)
        assert err < 0.05, (n, err)


ZERO_NOTE = re.compile(r"k moves by ([-+0-9.e]+) N·m/rad, [-+0-9.e]+ %, per N·m of b")


def test_hardening_k_carries_the_transducer_zero(fits, truths):
    """Every corpus hardening record's torque keeps one sign, so k (the stiffness at zero
    twist) is extrapolated through the transducer's zero: the fit says so with the
    sensitivity dk/db = −k1/k (for T = k·z + ½·k1·z², z > 0, the constant term of the
    quadratic in the measured twist carries the zero), and that sensitivity times the
    generator's true zero offset explains the k errors: k corrected by it lies within 2.5
    standard errors of the truth times the gain error in four of the five (hardening-02,
    the 20 s record whose k scatters by several times its interval over redraws: 3.0)."""
    cases = [n for n, t in truths.items() if t["model"] == "hardening"
             and fits[n].get("model") == "hardening"]
    assert len(cases) >= ACHIEVED["k1"] - SLACK
    within = 0
    for n in cases:
        f, tr = fits[n], truths[n]
        notes = [m for x in f["notes"] if (m := ZERO_NOTE.search(x))]
        assert len(notes) == 1, (n, f["notes"])
        sens = float(notes[0].group(1))
        k, k1 = f["parameters"]["k"], f["parameters"]["k1"]
        assert sens == pytest.approx(-k1["value"] / k["value"], rel=1e-3), n
        b = tr["sensors"]["torque_offsets_Nm"]["shaft"]
        se = (k["ci95"][1] - k["ci95"][0]) / (2 * 1.959964)
        k_true = tr["apparent_with_gain"]["k"]
        within += abs(k["value"] - sens * b - k_true) <= 2.5 * se
    assert within >= len(cases) - 1, within
    for n in truths:
        if fits[n].get("model") != "hardening":
            assert not any(ZERO_NOTE.search(x) for x in fits[n].get("notes", [])), n


def test_hardening_operating_stiffness(evaluation):
    """What the hardening records do determine: the tangent stiffness at the static twist
    of the mean torque (ident.operating), within 1 % of the truth's k + k1·|y0| in every
    right-model case, and its interval covers it in all but hardening-02 (0.72 %, 1.96
    standard errors)."""
    rows = [r for r in evaluation["rows"] if "k_op" in r["ok"]]
    assert len(rows) >= ACHIEVED["k_op"] - SLACK
    bad = {r["case"]: r["errors"]["k_op"] for r in rows if not r["ok"]["k_op"]}
    assert len(rows) - len(bad) >= ACHIEVED["k_op"] - SLACK, bad
    covered = sum(bool(r["k_op_covered"]) for r in rows)
    assert covered >= ACHIEVED["k_op_covered"] - SLACK, covered


def test_a_zero_offset_moves_k_but_not_the_operating_stiffness(corpus_dir, fits, truths):
    """hardening-03 with the generator's torque zero offset taken out of its torque: k
    moves by the stated sensitivity (−1.8 % → within 1 %), the operating stiffness by
    less than a tenth of its standard error."""
    import ident

    name = "hardening-03"
    table = _corpus_table(corpus_dir, name)
    b = truths[name]["sensors"]["torque_offsets_Nm"]["shaft"]
    table["torque"] -= b
    res = ident.fit(table, model="hardening")
    k0, op0 = fits[name]["parameters"]["k"]["value"], fits[name]["operating_stiffness"]
    k_true = truths[name]["parameters"]["k"]
    assert abs(k0 / k_true - 1) > 0.015 and abs(res.parameters["k"].value / k_true - 1) < 0.01
    op = res.operating_stiffness
    assert abs(op["value"] - op0["value"]) < 0.1 * op0["stderr"], (op, op0)
    assert op["mean_torque_Nm"] == pytest.approx(op0["mean_torque_Nm"] - b, abs=1e-6)


def test_forced_hardening_escapes_the_soft_minimum(corpus_dir, fits):
    """``model="hardening"`` alone (no linear candidate beside it) still gets the refit from
    the linear solution that auto selection uses: on hardening-02 the first hardening fit
    stops in a soft local minimum (k ≈ 1300 ± 13000 N·m/rad before the rescue ran for a
    forced model too); forced, it must reach the auto fit's k."""
    import ident

    name = "hardening-02"
    res = ident.fit(_corpus_table(corpus_dir, name), model="hardening")
    auto = fits[name]["parameters"]["k"]["value"]
    assert fits[name]["model"] == "hardening"
    assert res.parameters["k"].value == pytest.approx(auto, rel=1e-3)
    assert res.parameters["k"].stderr < 0.1 * res.parameters["k"].value


def test_readme_k_misses_as_stated(fits, truths):
    """The README's account of the k misses: hardening-02's 95 % interval is about ±5 %
    and three-as-two-01's about ±1.7 %, its error 0.85 standard errors (of the truth times
    the gain); linear-06 is within 0.5 % (rounded) since the walk term of the noise
    estimate."""
    def k_of(name: str) -> tuple[float, float, float]:
        k = fits[name]["parameters"]["k"]
        half = (k["ci95"][1] - k["ci95"][0]) / 2
        return k["value"], half, truths[name]["apparent_with_gain"]["k"]

    v, half, _ = k_of("hardening-02")
    assert 0.045 <= half / v <= 0.056, half / v
    v, half, ka = k_of("three-as-two-01")
    assert 0.015 <= half / v <= 0.019, half / v
    assert 0.7 <= abs(v - ka) / (half / 1.959964) <= 1.0
    k6 = fits["linear-06"]["parameters"]["k"]["value"]
    assert abs(k6 / truths["linear-06"]["parameters"]["k"] - 1) <= 0.0055
    assert any("errors in variables" in n for n in fits["linear-06"]["notes"])


def test_clutch_pitch(evaluation):
    # every overrun case whose model is right also gets the clutch's kind right (p = 0 for a
    # sprag, ∞ for the paper's memory): nothing here may slip
    rows = [r for r in evaluation["rows"] if "pitch" in r["ok"]]
    bad = [r["case"] for r in rows if not r["ok"]["pitch"]]
    assert len(rows) >= ACHIEVED["pitch"] - SLACK and not bad, (len(rows), bad)


@pytest.mark.parametrize("name", ["k", "c", "backlash", "freeplay", "slip_torque", "k1", "I1",
                                  "I2", "fn"])
def test_parameters_within_tolerance(evaluation, name):
    rows = [r for r in evaluation["rows"] if name in r["ok"]]
    good = [r["case"] for r in rows if r["ok"][name]]
    bad = {r["case"]: f"{100 * r['errors'][name]:.2f} %" for r in rows if not r["ok"][name]}
    assert len(good) >= ACHIEVED[name] - SLACK, (
        f"{name} within {100 * TOLERANCES[name]:g} % in {len(good)}/{len(rows)}; "
        f"outside: {bad}")


def test_inertias_always_within_tolerance(evaluation):
    # the figure holds in full: both inertias within 5 % in every case, without a
    # driveline file
    for name in ("I1", "I2"):
        worst = max(r["errors"][name] for r in evaluation["rows"])
        assert worst <= TOLERANCES[name], (name, worst)


def test_interval_coverage(evaluation):
    s = evaluation["summary"]
    n, hits = s["coverage_n"], s["coverage_hits"]
    need = int(binom.ppf(COVERAGE_QUANTILE, n, COVERAGE_NOMINAL))
    missed = [f"{r['case']}:{p}" for r in evaluation["rows"]
              for p, v in r["covered"].items() if not v]
    msg = (f"{hits}/{n} intervals cover the truth ({100 * hits / n:.1f} %); the issue needs "
           f"≥ {100 * COVERAGE_SHARE:g} % and ≥ {need} (1 % quantile of Binomial({n}, 0.95)); "
           f"not covered: {', '.join(missed)}")
    assert hits >= ACHIEVED["coverage"] - SLACK, msg
    assert hits >= COVERAGE_SHARE * n and hits >= need, msg   # the share and bound


@pytest.mark.parametrize("name", IN_MODEL)
def test_reliable(evaluation, name):
    r = _row(evaluation, name)
    assert r["reliable"] is True, f"{name}: reliable = {r['reliable']}; {r['warnings']}"


def test_readme_states_the_achieved_counts():
    # every count of the README's validation table is the one asserted above (ACHIEVED)
    text = (Path(__file__).resolve().parents[2] / "README.md").read_text(encoding="utf-8")
    rows = {
        "right model": ["model_right"],
        "k within 1 % (right model)": ["k"],
        "c within 5 % (right model)": ["c"],
        "backlash within 5 % / free play within 5 % / k1 within 10 %":
            ["backlash", "freeplay", "k1"],
        "slip torque within 3 %": ["slip_torque"],
        "overrun clutch kind (sprag p = 0 / memory p = ∞), right-model cases": ["pitch"],
        "I1 and I2 within 5 %, without a driveline file": ["I1"],
        "model natural frequency within 1 %": ["fn"],
        "95 % intervals covering the truth": ["coverage"],
        "in-model fits reported reliable": ["reliable"],
        "hardening: k at the operating twist within 1 % (its intervals cover)": ["k_op"],
    }
    assert len(IN_MODEL) == ACHIEVED["reliable"]   # test_reliable holds for every one of them
    for label, keys in rows.items():
        line = next((ln for ln in text.splitlines() if ln.startswith(f"| {label} |")), None)
        assert line is not None, f"README has no row {label!r}"
        achieved = line.split("|")[2]
        counts = [int(m) for m in re.findall(r"(\d+) / \d+", achieved)]
        assert counts[:len(keys)] == [ACHIEVED[k] for k in keys], (label, achieved)


def test_a_large_twist_wander_is_taken_up():
    """Draw 19 of three-as-two-01's sensor chain (:mod:`.redraw`; the same truth) needs the
    drift spline to take up about 11 mrad rms of wander: with 4 rounds of spline and law the
    linear fit stopped at k 34.7 % low behind a 4.8 % standard error; with up to 8 it is
    within 0.5 % (−0.12 % when written), inside its interval."""
    from .redraw import run_seed

    index = _index("three-as-two-01")
    row = run_seed(index, 19, speed_noise=True, auto=False)
    assert row["model"] == "linear"
    assert abs(row["k"]) < 0.005, row
    assert row["k_covered"], row


def test_an_overrun_under_a_positive_transducer_zero():
    """Draw 2 of overrun-02's sensor chain (:mod:`.redraw`) has a shaft zero offset of
    +2.5 % of the torque range (+17 N·m), above the contact threshold (13.4 N·m): the start
    stage found the open shaft by T > threshold against 0, never saw the 53 overruns, and
    auto selection chose an unreliable linear fit (k −8 %, c +38 %). Measured against the
    open shaft's own level, the overrun clutch is found with k and c in tolerance."""
    row = _auto_draw("overrun-02", 2, "overrun")
    assert row["reliable"] and row["k_covered"], row


def test_a_sprag_segment_that_starts_overrunning():
    """Draw 8 of overrun-02's sensor chain has a 4 ms gap at 3.51 s. The second segment
    starts with the shaft overrunning, so a sprag takes its engagement from the twist
    there and the segment's twist offset drops out of the residual. The fit ran that
    offset off to −1.8e5 rad, the covariance was singular, and k and c had no standard
    errors (fit flagged unreliable). Placed at the engagement edge and left out of the
    covariance, the fit is reliable and its interval covers k. (It covered c as well until
    the speeds were blended with their equations of motion, ident.fusion; c is now −2.5 %
    at 3 standard errors, the one c interval of overrun-02's 11 draws that misses.)"""
    row = _auto_draw("overrun-02", 8, "overrun")
    assert row["reliable"] and row["k_covered"], row
    assert not row["warnings"], row


def test_a_linear_record_with_a_slow_twist_error_stays_linear():
    """Draw 6 of linear-01's sensor chain: a 1.5 mrad twist error for 0.4 s around a
    torque peak, which the 0.5 s drift spline does not follow. The slip candidate put a
    24 ms "slip" there (its offset step takes up the error) and won by 34 in BIC, on an
    effective sample size from the lag-1 autocorrelation (AR(1): 5.6 samples a degree of
    freedom); the residual's integrated autocorrelation time is 43 samples, and on that
    the linear model wins by 12."""
    _auto_draw("linear-01", 6, "linear")


def test_a_slip_plateau_beside_the_breakaway_peaks():
    """Draw 4 of slip-03's sensor chain (breakaway 680 N·m, slip 618 N·m): the breakaway
    peaks pile up at one torque, a few counts a bin where nothing lies above them, and
    their density ratio (2.79) beat the slip plateau's (2.65) on a fifth of its samples;
    two "slips" at 675 N·m were found, the slip fit lost to linear (k −1.7 %, c +7.8 %).
    The plateau is now the most significant of the sharp peaks."""
    _auto_draw("slip-03", 4, "slip")


def test_the_prediction_follows_the_errors_in_variables_correction():
    """Draw 1 of slip-02's sensor chain: the errors-in-variables step moved the linear
    fit's k by +4 % (a twist error of 0.8 mrad) and left the twist offsets where least
    squares put them, so the prediction's level was off by 4 % of the mean torque: fit
    36 % against the least-squares residual's 81 %, and the fit was reported as failed.
    The offsets now follow the corrected law."""
    import ident
    from ident.result import fit_percent

    from .redraw import draw_table

    index = _index("slip-02")
    table, _, _ = draw_table(index, 1)
    res = ident.fit(table, model="linear")
    assert res.success, res.message
    assert res.fit_percent["torque"] > 78.0, res.fit_percent
    out = res.best_fit
    assert fit_percent(out["torque"], out["model"]) > 78.0


def test_an_overrun_that_never_opens_is_not_a_candidate():
    """Draw 10 of slip-02's sensor chain: a sprag's memory that only ratchets takes up
    the slips' one-sided twist jumps at no cost in parameters; "overrun" won the selection
    with k −15 %, no disengaged sample and a torque offset of −440 ± 4.6e8 N·m. An overrun
    clutch that never opens is now unidentifiable, and the slip model is selected."""
    import ident

    from .redraw import draw_table

    index = _index("slip-02")
    table, setup, tp = draw_table(index, 10)
    res = ident.fit(table, model="overrun")
    assert not res.success and "never opened" in res.message, res.message
    auto = ident.fit(table)
    assert auto.model == "slip", auto.model
    k = auto.parameters["k"]
    assert k.ci95 is not None and k.ci95[0] <= tp["k"] * setup.gain <= k.ci95[1]


def test_the_slip_fits_spline_moves_with_its_stuck_offsets():
    """Draw 3 of slip-02's sensor chain: the slip model re-solves each stuck stretch's
    twist offset for the current twist, but its drift spline was solved with the offsets
    held, so the two took turns and a long stretch's level was left off: ramps of ±2 mrad
    across the onsets, a slip fit whose residual lay above the linear shaft's, and the
    linear shaft selected (k −2.1 %). With the offsets profiled out of the spline's step
    (``free`` of ``ident.drift.solve_correction``) the slip clutch is found."""
    row = _auto_draw("slip-02", 3, "slip")
    assert row["k_covered"] and row["c_covered"], row


def test_a_slip_fit_that_loses_on_bic_says_it_fits_better():
    """Draw 1 of slip-02's sensor chain (the README's example of the selection table): the
    slip fit's residual is 21 % below the linear shaft's, but its 18 extra parameters (the
    detected slips' offsets) lose by 9.2 on the effective sample size; the table says
    both. (Draw 2 was the example until the speeds were blended with their equations of
    motion, ident.fusion: it now selects the slip clutch. Before the local jump test of
    the slip detection, ident.slip_segments.LOCAL_S, this draw's slip fit had 25 extra
    parameters and lost by 36.3 with a residual 23 % lower.)"""
    import ident

    from .redraw import draw_table

    table, _, _ = draw_table(_index("slip-02"), 1)
    res = ident.fit(table)
    assert res.model == "linear", res.model
    why = next(c["why"] for c in res.candidates if c["model"] == "slip")
    m = re.fullmatch(r"BIC higher by ([0-9.]+) than linear, though its residual sum of "
                     r"squares is ([0-9.]+) % lower: its 18 extra parameters cost more than "
                     r"that on the record's effective sample size", why)
    assert m is not None, why
    assert float(m.group(1)) == pytest.approx(9.2, abs=0.05), why   # as the README quotes
    assert float(m.group(2)) == pytest.approx(21, abs=0.5), why


def test_torque_peaks_on_a_wandering_twist_are_not_slips():
    """Draw 103 of three-as-two-02's sensor chain (a shaft that never slips): its three
    highest torque peaks touch the plateau finder's level, and the stuck offsets of the
    stretches either side differ by 2.2-3.1 mrad, over the 1.3 mrad jump tolerance, from
    the twist error's wander alone; the slip clutch won by 10.6. Measured over 20 ms either
    side of each run (ident.slip_segments.LOCAL_S) the jumps are below 0.4 mrad, so there is
    no slip and the linear shaft is selected."""
    _auto_draw("three-as-two-02", 103, "linear")


def test_blend_speeds_false_uses_the_channels_as_logged(corpus_dir, fits, truths):
    """``blend_speeds=False`` (``ptoid fit --no-blend``) integrates the twist from the speed
    channels as logged: on three-as-two-01 that is the fit before ident.fusion (k −1.77 %,
    outside its interval); the default blends both channels and says so (k −1.22 %)."""
    import ident

    name = "three-as-two-01"
    res = ident.fit(_corpus_table(corpus_dir, name), blend_speeds=False)
    k_true = truths[name]["parameters"]["k"]
    assert res.parameters["k"].value / k_true - 1 == pytest.approx(-0.0177, abs=5e-4)
    assert not any(n.startswith("speeds blended") for n in res.notes)
    blended = [n for n in fits[name]["notes"] if n.startswith("speeds blended")]
    assert len(blended) == 1 and "speed_in above" in blended[0] and "speed_out" in blended[0]
    assert fits[name]["parameters"]["k"]["value"] / k_true - 1 == pytest.approx(-0.0122,
                                                                                abs=5e-4)
