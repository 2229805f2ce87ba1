"""The committed synthetic recordings (simulate → CAN/MCAP with sensor noise, quantisation,
jitter and dropped frames → ingest) through ``ident.fit(..., "auto",
estimator="characteristic")``: the right model is picked by BIC and the parameters are
within the issue's tolerances — k 2 %, c 10 %, backlash and free play 10 % (or 0.002 rad),
slip torque 3 %. The Hooke's-joint recordings are not in the candidate set and are left out.

Identifiability: the CAN recordings carry speeds only (the angle signals wrap at one turn and
are not mapped), the MCAP ones the angles too. The free play of ``freeplay-overrun`` is
identifiable from speeds because its clutch is a sprag (pitch 0): every overrun resets the
engagement, and the next engagement comes the free play above the lowest twist (see
``ident.characteristic``).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest

from ident.fit import fit

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _records import case, recordings, table, truth  # noqa: E402

NAMES = recordings()


def test_every_case_is_covered() -> None:
    assert {case(n) for n in NAMES} == {"linear", "backlash", "overrun", "freeplay-overrun",
                                       "slip"}


@pytest.mark.parametrize("name", NAMES)
def test_synthetic_recording(name: str) -> None:
    tr = truth(name)
    two = tr["driveline"]["two_inertia"]
    elements = tr["driveline"]["shafts"][0]["elements"]
    res = fit(table(name), "auto", estimator="characteristic", operating_point=False)
    assert res.model == case(name), [(c["model"], c["bic"], c["message"][:80])
                                     for c in res.candidates]
    assert res.success, res.message
    p = res.parameters
    assert p["k"].value == pytest.approx(two["k"], rel=0.02)
    assert p["c"].value == pytest.approx(two["c"], rel=0.10)
    if "backlash" in elements:
        g = elements["backlash"]["gap_referred"]
        assert abs(p["backlash"].value - g) <= max(0.1 * g, 0.002)
    if "freeplay" in elements:
        g = elements["freeplay"]["gap_referred"]
        assert abs(p["freeplay"].value - g) <= max(0.1 * g, 0.002)
    if "slip" in elements:
        ts = elements["slip"]["torque_referred"]
        tb = elements["slip"]["breakaway_referred"]
        assert p["slip_torque"].value == pytest.approx(ts, rel=0.03)
        # the breakaway torque shows as a peak above the plateau before every slip
        assert p["breakaway_torque"].value == pytest.approx(tb, rel=0.03)
    if "overrun" in elements:
        # a sprag is told apart from a clutch without re-engagement memory by the fit; a
        # ratchet whose teeth are never skipped in the record behaves as pitch ∞
        pitch = elements["overrun"]["pitch_referred"]
        assert p["pitch"].value == (0.0 if pitch == 0.0 else math.inf)
    for name_ in ("k", "c"):
        se = p[name_].stderr
        assert se is not None and se > 0
