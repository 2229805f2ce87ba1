"""Issue 4 acceptance: 20 seeded synthetic recordings through the whole chain.

simulate → BLF or MCAP (sensor noise, quantisation to the DBC resolution, CAN jitter, dropped
frames) → ingest → ``ident.fit(model="auto")``. Tolerances are the issue's: k 2 %, c 10 %,
backlash and free play 10 % (or 0.002 rad), slip torque 3 %, natural frequency 1 % (with the
driveline file's inertias, as a user who knows the tractor and machine would give them), the
right model in at least 19 of 20 cases, and the 95 % intervals covering the truth for at
least 80 % of the fitted parameters across the suite.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ident.fit import fit
from pipelines.recordings.ingest import ingest
from pipelines.synthetic.suite import CASES, case_config, write_case
from sim.modal import modal_analysis

TOL = {"k": 0.02, "c": 0.10, "backlash": 0.10, "freeplay": 0.10, "slip_torque": 0.03}
ABS = {"backlash": 0.002, "freeplay": 0.002}


@pytest.fixture(scope="module")
def results(tmp_path_factory):  # type: ignore[no-untyped-def]
    folder: Path = tmp_path_factory.mktemp("suite")
    out = {}
    for case in CASES:
        path = write_case(case, folder)
        table = ingest(path, Path(str(path) + ".signals.toml")).table
        res = fit(table, "auto", driveline=case_config(case, 0).driveline,
                  operating_point=False)
        out[case.name] = (case, res)
    return out


def test_the_right_model_in_at_least_19_of_20(results) -> None:  # type: ignore[no-untyped-def]
    wrong = [(c.name, r.model) for c, r in results.values() if r.model != c.model]
    assert len(results) == 20 and len(wrong) <= 1, wrong


@pytest.mark.parametrize("name", [c.name for c in CASES])
def test_parameters_within_tolerance(results, name) -> None:  # type: ignore[no-untyped-def]
    case, res = results[name]
    if res.model != case.model:
        pytest.fail(f"wrong model {res.model}")  # counted by the test above as well
    assert res.success, res.message
    for p, truth in case.truth.items():
        if p not in TOL:
            continue
        got = res.value(p)
        err = abs(got - truth)
        assert err <= max(TOL[p] * abs(truth), ABS.get(p, 0.0)), f"{p}: {got} vs {truth}"
    # the true small-signal natural frequency at the operating point (the static twist of
    # the mean torque: it matters for the hardening spring only)
    d = case_config(case, 0).driveline
    y0 = d.shafts[0].static_twist(case.mean) if case.model == "hardening" else 0.0
    fn = float(modal_analysis(d, operating_twist=np.array([y0])).natural_frequencies[0])
    assert res.natural_frequencies[0] == pytest.approx(fn, rel=0.01)


def test_intervals_cover_the_truth_for_80_percent(results) -> None:  # type: ignore[no-untyped-def]
    covered, total, missed = 0, 0, []
    for case, res in results.values():
        if res.model != case.model:
            continue
        for p, truth in case.truth.items():
            if p not in res.parameters or not res.parameters[p].vary:
                continue
            ci = res.parameters[p].ci95
            total += 1
            if ci is not None and ci[0] <= truth <= ci[1]:
                covered += 1
            else:
                missed.append((case.name, p, ci, truth))
    assert total >= 45  # k and c of 20 cases plus the element parameters
    assert covered / total >= 0.8, missed
