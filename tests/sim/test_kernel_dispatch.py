"""The specialised two-inertia kernel equals the general chain kernel (same arithmetic)."""

from __future__ import annotations

import numpy as np
import pytest

from sim import kernel as kn
from sim.driveline import two_inertia
from sim.elements import Backlash, FreePlay, Hardening, Overrun, SlipClutch
from sim.excitation import Chirp, Constant, Harmonic, Impacts, encode
from sim.kernel import integrate2
from sim.model import compile_model
from sim.simulate import static_state

CASES = [
    ((), "physical", 500.0),
    ((Backlash(0.05),), "physical", 100.0),
    ((Backlash(0.03), Overrun(0.0)), "physical", 100.0),
    ((FreePlay(0.05), Overrun(0.02)), "physical", 150.0),
    ((Overrun(),), "paper", 100.0),
    ((SlipClutch(600.0, 700.0),), "physical", 400.0),
    ((SlipClutch(600.0),), "paper", 400.0),
    ((Hardening(2e4),), "physical", 300.0),
]


@pytest.mark.parametrize(("elements", "form", "t0"), CASES)
def test_two_kernels_agree(elements, form, t0) -> None:  # type: ignore[no-untyped-def]
    d = two_inertia(13.63, 34.07, 4098.0, 40.0, elements=elements, form=form)
    exc = [Constant(t0, "drive"), Harmonic(t0, 300.0, 2.5), Impacts(4, 50.0, 0.3),
           Chirp(0.0, 20.0, 1.0, 6.0, 5.0)]
    cm = compile_model(d)
    enc = encode(d, exc, 10.0)
    st = static_state(d, exc, cm)
    n = 20000
    outs = []
    for which in ("general", "two"):
        x, o, m = st.x.copy(), st.offset.copy(), st.mode.copy()
        out = np.zeros((n // 10 + 1, kn.n_output_columns(2)))
        if which == "general":
            kn.integrate(x, o, m, cm.inertia, cm.shafts, enc.sources, enc.tables,
                         enc.prescribed, enc.ptables, 0.0, 2e-4, n, 10, out)
        else:
            integrate2(x, o, m, cm.inertia, cm.shafts, enc.sources, enc.tables, 0.0, 2e-4,
                       n, 10, out)
        outs.append(out)
    # identical operations in a different order of summation: agreement to rounding,
    # scaled by each column's magnitude (a stick/slip switch could flip on a rounding
    # difference, which the slip cases would show as a large error)
    scale = np.maximum(np.max(np.abs(outs[0]), axis=0), 1.0)
    err = np.max(np.abs(outs[0] - outs[1]), axis=0) / scale
    assert np.max(err) < 1e-9
