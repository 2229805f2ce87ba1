"""The selection table's reasons (``ident.fit._reasons``): a candidate that loses on BIC
although it fits better is told apart from one that fits worse."""

from __future__ import annotations

import importlib
from types import SimpleNamespace

import numpy as np

fit_mod = importlib.import_module("ident.fit")


def _out(rss: float, n_free: int) -> SimpleNamespace:
    r = np.full(100, np.sqrt(rss / 100))
    return SimpleNamespace(residual=r, n_free=n_free)


def test_a_better_fit_that_loses_on_bic_says_so():
    outs = {"linear": _out(100.0, 4), "slip": _out(86.0, 17), "hardening": _out(101.0, 5),
            "backlash": _out(99.5, 5)}
    cands = [{"model": m, "success": True, "bic_eff": b, "message": ""}
             for m, b in (("linear", 1790.0), ("slip", 1804.7), ("hardening", 1795.0),
                          ("backlash", 1792.0))]
    fit_mod._reasons(cands, "linear", outs)
    why = {c["model"]: c["why"] for c in cands}
    assert why["linear"] == "selected"
    assert why["slip"] == ("BIC higher by 14.7 than linear, though its residual sum of "
                           "squares is 14 % lower: its 13 extra parameters cost more than "
                           "that on the record's effective sample size")
    assert why["hardening"] == "BIC higher by 5 than linear"   # fits worse: nothing more
    assert why["backlash"].endswith("its extra parameter costs more than that on the "
                                    "record's effective sample size")
