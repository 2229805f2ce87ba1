"""FitResult evaluates itself (issue 10 item 2): ``best_fit`` is the fit's own trace, ``eval``
puts the model on any signal table, ``law``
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


def _fit_percent(ev: dict[str, np.ndarray]) -> float:
    y, yh = ev["torque"], ev["model"]
    return float(100 * (1 - np.linalg.norm(y - yh) / np.linalg.norm(y - y.mean())))


@pytest.mark.parametrize("model", ["linear", "backlash", "overrun", "hardening", "slip"])
def test_eval_on_the_fitted_and_on_a_new_recording(model: str) -> None:
    """``eval(table)`` puts the fitted model on a table: on the fitted one with its own
    offsets it explains the torque as the fit did (only the drift spline and the skew are
    not carried over); on another recording of the same driveline (another seed of the
    excitation and the noise) it explains it nearly as well, offsets estimated."""
    import sys

    from ident.fit import fit

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from char_records import record

    a, b = record(model, duration=20.0, seed=1), record(model, duration=20.0, seed=2)
    res = fit(a, model)
    own = res.eval(a, offsets="fit")
    assert set(own) == {"time", "torque", "model", "twist", "twist_rate", "segment"}
    assert own["time"].size == len(a)
    assert _fit_percent(own) == pytest.approx(res.fit_percent["torque"], abs=0.5)
    assert _fit_percent(res.eval(b)) > 88.0


def test_eval_rejects_an_unknown_offset_rule(fitted) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match="offsets must be 'estimate' or 'fit'"):
        fitted.eval(None, offsets="guess")
