"""Candidate models as objects (issue 10 item 3): each element set owns its parameters, its
law, its structure checks and ``to_elements()``; a candidate is added by one class.

References: the element sets of MODEL.md section 3 (:mod:`sim.elements`), the compiled
law codes of :mod:`ident.laws`, and a fit of a class written here that the estimators have
never heard of.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from ident.models import (
    MODELLED_KINDS,
    MODELS,
    BacklashShaft,
    Candidate,
    candidate,
    candidate_for,
)
from sim.elements import Backlash, FreePlay, Hardening, Overrun, SlipClutch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from char_records import K_TRUE, record  # noqa: E402


def test_the_registry_names_every_candidate_once() -> None:
    assert list(MODELS) == ["linear", "backlash", "overrun", "freeplay-overrun", "slip",
                            "hardening"]
    assert all(m.name == name for name, m in MODELS.items())
    assert len({m.law_code for m in MODELS.values()}) == len(MODELS)
    assert candidate("slip") is MODELS["slip"] and candidate(MODELS["slip"]) is MODELS["slip"]
    with pytest.raises(KeyError, match="unknown model 'spring'; expected one of linear"):
        candidate("spring")


def test_the_law_codes_are_the_kernels() -> None:
    from ident.laws import LAW_CODES, torque_law

    assert LAW_CODES == {"linear": 0, "backlash": 1, "overrun": 2, "freeplay-overrun": 3,
                         "slip": 4, "hardening": 5}
    y = np.array([-0.05, -0.01, 0.01, 0.05])
    zero = np.zeros_like(y)
    # a dead band of ±0.02 rad on both flanks; a free play of 0.02 rad before a one-way clutch
    np.testing.assert_allclose(torque_law("backlash", y, zero, k=1000.0, c=0.0, backlash=0.02),
                               [-30.0, 0.0, 0.0, 30.0])
    np.testing.assert_allclose(torque_law("freeplay-overrun", y, zero, k=1000.0, c=0.0,
                                          freeplay=0.02), [0.0, 0.0, 0.0, 30.0])


@pytest.mark.parametrize(("name", "values", "expected"), [
    ("linear", {}, ()),
    ("backlash", {"backlash": 0.03}, (Backlash(0.03),)),
    ("overrun", {}, (Overrun(),)),
    ("freeplay-overrun", {"freeplay": 0.05}, (FreePlay(0.05), Overrun())),
    ("slip", {"slip_torque": 250.0, "breakaway_torque": 300.0}, (SlipClutch(250.0, 300.0),)),
    ("slip", {"slip_torque": 250.0, "breakaway_torque": 200.0}, (SlipClutch(250.0, 250.0),)),
    ("hardening", {"k1": 2e5}, (Hardening(2e5),)),
])
def test_to_elements(name: str, values: dict[str, float], expected: tuple) -> None:  # type: ignore[type-arg]
    assert MODELS[name].to_elements(values) == expected
    # the output-error kernel's placeholders are the same element kinds
    got = MODELS[name].placeholder_elements(0.0)
    assert [type(e) for e in got] == [type(e) for e in expected]


def test_fitted_driveline_uses_the_candidate() -> None:
    from ident.fit import fitted_driveline

    d = fitted_driveline({"k": 4000.0, "c": 40.0, "freeplay": 0.05}, "freeplay-overrun",
                         0.5, 2.0)
    sh = d.shafts[0]
    assert sh.k == 4000.0 and sh.freeplay == FreePlay(0.05) and sh.overrun == Overrun()


@pytest.mark.parametrize(("name", "element_names"), [
    ("linear", ["k", "c", "overrun"]),
    ("backlash", ["k", "c", "backlash", "torque_offset", "overrun"]),
    ("overrun", ["k", "c", "torque_offset", "overrun", "pitch"]),
    ("freeplay-overrun", ["k", "c", "freeplay", "torque_offset", "overrun", "pitch"]),
    ("slip", ["k", "c", "slip_torque", "breakaway_torque", "overrun"]),
    ("hardening", ["k", "c", "k1", "overrun"]),
])
def test_parameters(name: str, element_names: list[str]) -> None:
    from ident.characteristic import default_parameters

    p = default_parameters(name, n_segments=2)
    assert list(p) == element_names + ["twist_offset", "twist_drift", "twist_scale",
                                       "twist_offset_1"]
    assert p["overrun"].value == (1.0 if MODELS[name].overrun else 0.0)
    for e in MODELS[name].element_parameters:
        assert p[e].min == 0.0 and p[e].vary


def test_truth_elements_map_to_candidates() -> None:
    assert candidate_for([]).name == "linear"
    assert candidate_for(["backlash"]).name == "backlash"
    assert candidate_for(["overrun"]).name == "overrun"
    assert candidate_for(["freeplay", "overrun"]).name == "freeplay-overrun"
    assert candidate_for(["slip"]).name == "slip"
    assert candidate_for(["hardening"]).name == "hardening"
    assert candidate_for(["hooke"]).name == "linear"
    assert MODELLED_KINDS == {"backlash", "overrun", "freeplay", "slip", "hardening"}


def test_structure_check_of_backlash_without_reversal() -> None:
    from ident.characteristic import default_parameters

    p = default_parameters("backlash")
    tq = np.linspace(10.0, 500.0, 5000)  # never reverses
    why = MODELS["backlash"].check_structure(tq, 5.0, p, math.inf)
    assert list(why) == ["backlash"] and "never reverses" in why["backlash"]
    assert MODELS["backlash"].check_structure(np.concatenate((tq, -tq)), 5.0, p,
                                              math.inf) == {}


class _WideBacklash(BacklashShaft):
    """A candidate written here only: backlash whose grid also tries a closed dead band
    and whose name the estimators have never seen."""

    name = "wide-backlash"
    description = "backlash, written in a test"
    simplicity = 6


def test_a_new_candidate_is_one_class(monkeypatch: pytest.MonkeyPatch) -> None:
    """A subclass registered in MODELS is fitted by the characteristic estimator and by
    ``ident.fit`` with no other edit, and gives the backlash candidate's numbers."""
    from ident.characteristic import fit_characteristic
    from ident.fit import fit

    new = _WideBacklash()
    assert isinstance(new, Candidate) and new.opens and new.gap == "backlash"
    monkeypatch.setitem(MODELS, new.name, new)
    tab = record("backlash", duration=20.0)
    ref = fit_characteristic(tab, "backlash")
    got = fit_characteristic(tab, "wide-backlash")
    assert got.model == "wide-backlash" and got.success, got.message
    for name in ("k", "c", "backlash"):
        assert got.params[name].value == pytest.approx(ref.params[name].value, rel=1e-9)
    assert got.params["k"].value == pytest.approx(K_TRUE, rel=0.02)
    res = fit(tab, "wide-backlash")
    assert res.model == "wide-backlash"
    assert res.value("backlash") == pytest.approx(0.03, rel=0.1)
