"""FitResult evaluates itself (issue 10 item 2): ``best_fit`` is the fit's own trace, ``law``
reproduces its model torque from the fitted parameters, ``plot`` draws the characteristic
and ``_repr_html_`` shows the parameters in a notebook."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module", params=["backlash.blf", "overrun.blf", "linear.blf"])
def fitted(request):  # type: ignore[no-untyped-def]
    from ident.fit import fit
    from pipelines.recordings.ingest import read_signal_table

    rec = REPO / "data" / "synthetic" / request.param
    return fit(read_signal_table(rec), request.param.split(".")[0])


def test_the_law_reproduces_the_fits_own_model_torque(fitted) -> None:  # type: ignore[no-untyped-def]
    bf = fitted.best_fit
    n = bf["time"].size
    assert n > 1000 and all(bf[k].shape == (n,) for k in ("torque", "model", "twist",
                                                           "twist_rate"))
    got = fitted.law(bf["twist"], bf["twist_rate"])
    scale = float(np.ptp(bf["torque"]))
    np.testing.assert_allclose(got, bf["model"], atol=1e-9 * scale)
    # and the model torque is the fit: its residual is what fit_percent says
    fp = 100 * (1 - np.linalg.norm(bf["torque"] - bf["model"])
                / np.linalg.norm(bf["torque"] - bf["torque"].mean()))
    assert fp == pytest.approx(next(iter(fitted.fit_percent.values())), abs=1e-6)


def test_plot_and_html(fitted) -> None:  # type: ignore[no-untyped-def]
    ax = fitted.plot()
    assert len(ax.lines) == 2 and ax.get_xlabel() == "twist y (rad)"
    html = fitted._repr_html_()
    assert f"ptoid fit: {fitted.model}" in html and "<td>k</td>" in html
    assert "N·m/rad" in html
