"""Optional quantisation (``levels=K`` as fatpack's k classes, ``resolution=R`` + ``origin``).

fatpack (``find_reversals(y, k)``) quantises into k + 1 classes of width (max - min)/k centred
on min + j*w, a sample on an edge going to the upper class (``numpy.digitize``), and carries
the class centre; ``levels=K`` must reproduce it bit for bit. fatpack counts four-point and
joins its residue to itself with ``concatenate_reversals``, which (0.7.8) keeps the wrong point
in two of its four join cases (see test_crosscheck.py), so the residue pass is compared with
fatpack's cycle finder on the correctly joined residue.
"""

import warnings

import fatpack
import numpy as np
import pytest
import rainflow as rf

from ident import fatigue as F
from ident.fatigue import _kernel as K
from ident.fatigue._engine import Quantiser


def _fatpack_classes(x: np.ndarray, k: int) -> np.ndarray:
    """fatpack's quantised signal z (the body of ``fatpack.find_reversals``)."""
    y = fatpack.rainflow.get_load_class_boundaries(x, k)
    dy = y[1] - y[0]
    return y[0] + dy / 2.0 + (np.digitize(x, y) - 1) * dy


def _walk(seed: int, n: int, integer: bool = False) -> np.ndarray:
    rng = np.random.default_rng(seed)
    steps = rng.integers(-3, 4, n) if integer else rng.standard_normal(n)
    return np.cumsum(steps).astype(float)


def _edge_signal(seed: int) -> tuple[np.ndarray, int]:
    """Integer walk whose class width is 2: every odd offset from min is a class edge."""
    x = _walk(seed, 20_000, integer=True)
    span = int(x.max() - x.min())
    if span % 2:
        x = np.append(x, x.max() + 1)
        span += 1
    return x, span // 2


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("k", [8, 64, 256])
def test_levels_equals_fatpack_four_point(seed, k):
    x = 1000.0 * _walk(seed, 30_000)
    rev, _ = fatpack.find_reversals(x, k=k)
    cyc, res = fatpack.find_rainflow_cycles(rev)
    np.testing.assert_array_equal(F.turning_points(x, levels=k).value, rev)
    c = F.rainflow(x, method="fourpoint", residue="discard", levels=k)
    np.testing.assert_array_equal(np.c_[c.from_value, c.to_value], cyc)  # same float values
    np.testing.assert_array_equal(c.residue.value, res)
    # residue repeated once (ASTM 5.4.5) vs fatpack's cycle finder on residue + residue
    rep = F.rainflow(x, method="fourpoint", residue="repeated", levels=k)
    joined = F.turning_points(np.concatenate((res, res))).value
    rep_ref, _ = fatpack.find_rainflow_cycles(joined)
    ref = np.concatenate((np.abs(np.diff(cyc, axis=1)).ravel(),
                          np.abs(np.diff(rep_ref, axis=1)).ravel()))
    np.testing.assert_array_equal(np.sort(rep.range), np.sort(ref))
    # and with fatpack's own find_rainflow_ranges where its join is right (closed part)
    np.testing.assert_array_equal(
        np.sort(c.range), np.sort(fatpack.find_rainflow_ranges(x, k=k)[: len(cyc)]))


@pytest.mark.parametrize("seed", range(3))
def test_levels_on_class_edges_equals_fatpack(seed):
    x, k = _edge_signal(seed)
    z = _fatpack_classes(x, k)
    q = Quantiser.from_levels(k, x.min(), x.max())
    assert q is not None
    np.testing.assert_array_equal(K.quantise(x, q.params), z)  # edges go to the upper class
    rev, _ = fatpack.find_reversals(x, k=k)
    cyc, _ = fatpack.find_rainflow_cycles(rev)
    c = F.rainflow(x, method="fourpoint", residue="discard", levels=k)
    np.testing.assert_array_equal(np.c_[c.from_value, c.to_value], cyc)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("k", [16, 64])
def test_levels_astm_equals_rainflow_package_on_quantised_signal(seed, k):
    # ASTM three-point with half-cycle residue: identical to the `rainflow` package run on
    # fatpack's quantised samples (values, means, counts, indices, order).
    x = _walk(seed, 20_000)
    ref = list(rf.extract_cycles(_fatpack_classes(x, k)))
    c = F.rainflow(x, levels=k)
    got = list(zip(c.range, c.mean, c.count, c.start_index, c.end_index, strict=True))
    assert got == [tuple(r) for r in ref]


@pytest.mark.parametrize("chunk", [1, 7, K.BLOCK - 1, K.BLOCK + 3, 65_536])
@pytest.mark.parametrize("method", ["astm", "fourpoint"])
def test_resolution_chunk_invariance(chunk, method):
    x = _walk(8, 150_000)
    t = 0.001 * np.arange(x.size)
    whole = F.rainflow(x, t, method=method, resolution=7.5, origin=0.25)
    c = F.RainflowCounter(method=method, resolution=7.5, origin=0.25)
    for k in range(0, x.size, chunk):
        c.process(x[k:k + chunk], t[k:k + chunk])
    part = c.result()
    for a in ("from_value", "to_value", "count", "start_index", "end_index", "start_time",
              "kind"):
        np.testing.assert_array_equal(getattr(part, a), getattr(whole, a))
    np.testing.assert_array_equal(part.residue.value, whole.residue.value)


def test_resolution_convention():
    # classes centred on origin + j*R; [O + (j - 1/2) R, O + (j + 1/2) R), left-closed
    x = np.array([0.0, 0.99, 2.0, 1.999, -0.001, 0.0, 4.0])  # 0, 2, 4 are class edges
    tp = F.turning_points(x, resolution=2.0, origin=1.0)
    np.testing.assert_array_equal(tp.value, [1.0, 3.0, -1.0, 5.0])
    np.testing.assert_array_equal(tp.index, [0, 2, 4, 6])
    # quantise-then-count equals counting the class centres exactly
    y = _walk(2, 10_000)
    q = Quantiser.from_resolution(0.5, 0.1)
    z = K.quantise(y, q.params)
    np.testing.assert_array_equal(np.abs(np.round((z - 0.1) / 0.5) * 0.5 + 0.1 - z) < 1e-9,
                                  True)
    a, b = F.rainflow(y, resolution=0.5, origin=0.1), F.rainflow(z)
    np.testing.assert_array_equal(a.from_value, b.from_value)
    np.testing.assert_array_equal(a.start_index, b.start_index)


def test_resolution_matches_levels():
    x = _walk(4, 20_000)
    k = 64
    a = F.rainflow(x, levels=k)
    b = F.rainflow(x, resolution=(x.max() - x.min()) / k, origin=x.min())
    assert a.total_count == b.total_count
    np.testing.assert_allclose(np.sort(a.range), np.sort(b.range), rtol=1e-9)


def test_hysteresis_after_quantisation():
    x = _walk(5, 20_000)
    z = _fatpack_classes(x, 64)
    h = 3 * (x.max() - x.min()) / 64
    a, b = F.rainflow(x, levels=64, hysteresis=h), F.rainflow(z, hysteresis=h)
    np.testing.assert_array_equal(a.from_value, b.from_value)
    np.testing.assert_array_equal(a.start_index, b.start_index)
    c = F.RainflowCounter(hysteresis=1.0, resolution=0.5)
    for k in range(0, x.size, 999):
        c.process(x[k:k + 999])
    np.testing.assert_array_equal(
        c.result().start_index, F.rainflow(x, hysteresis=1.0, resolution=0.5).start_index)


def test_nan_split_with_levels():
    x = _walk(6, 5000)
    x[1000:1010] = np.nan
    c = F.rainflow(x, levels=32, nan_policy="split")
    f = x[np.isfinite(x)]
    q = Quantiser.from_levels(32, f.min(), f.max())
    assert q is not None
    z = x.copy()
    z[np.isfinite(x)] = K.quantise(f, q.params)
    ref = F.rainflow(z, nan_policy="split")
    np.testing.assert_array_equal(c.from_value, ref.from_value)
    np.testing.assert_array_equal(c.segment, ref.segment)
    with pytest.raises(F.SignalError, match="NaN"):
        F.rainflow(x, levels=32)


def test_exact_default_unchanged():
    x = _walk(9, 20_000)
    c = F.rainflow(x)
    ref = list(rf.extract_cycles(x))
    assert list(zip(c.range, c.count, c.start_index, strict=True)) == [
        (r[0], r[2], r[3]) for r in ref]
    assert np.isin(c.from_value, x).all()  # exact sample values, nothing quantised
    assert F.RainflowCounter().quantiser is None


def test_constant_signal_with_levels_warns():
    with pytest.warns(F.FatigueWarning, match="constant"):
        c = F.rainflow(np.full(100, 5.0), levels=64)
    assert len(c) == 0


def test_errors():
    with pytest.raises(ValueError, match="whole signal.*resolution=R"):
        F.RainflowCounter(levels=64)
    for bad in (0, -3, 2.5, True, "64"):
        with pytest.raises(ValueError, match="levels must be an integer"):
            F.rainflow([0.0, 1.0, 0.0], levels=bad)
    for bad in (0.0, -1.0, np.nan, np.inf, "x"):
        with pytest.raises(ValueError, match="resolution must be"):
            F.rainflow([0.0, 1.0, 0.0], resolution=bad)
    with pytest.raises(ValueError, match="origin must be"):
        F.RainflowCounter(resolution=1.0, origin=np.nan)
    with pytest.raises(ValueError, match="not both"):
        F.rainflow([0.0, 1.0, 0.0], levels=8, resolution=1.0)
    a = F.RainflowCounter(resolution=1.0).process([0.0, 2.0, 0.0])
    with pytest.raises(ValueError, match="different settings"):
        a.merge(F.RainflowCounter(resolution=2.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = a.merge(F.RainflowCounter(resolution=1.0).process([0.0, 3.0, 0.0])).result()
    assert m.total_count == 2.0


def test_cli_levels_and_resolution(tmp_path, capsys):
    import json

    import pandas as pd

    from pipelines.cli.main import main

    tq = 500 + 80 * _walk(2, 4000)
    pd.DataFrame({"time": np.arange(4000) * 1e-3, "torque [N·m]": tq}).to_csv(
        tmp_path / "run.csv", index=False)
    for opt, val, kw in (("--levels", "64", {"levels": 64}),
                         ("--resolution", "25", {"resolution": 25.0})):
        out = tmp_path / "o.json"
        assert main(["fatigue", str(tmp_path / "run.csv"), "--json", str(out), opt, val,
                     "--hysteresis", "0"]) == 0
        rep = json.loads(out.read_text())
        assert rep["total_count"] == F.rainflow(tq, **kw).total_count
        assert rep["levels"] == kw.get("levels")
        assert rep["resolution_Nm"] == kw.get("resolution")
    with pytest.raises(SystemExit):
        main(["fatigue", str(tmp_path / "run.csv"), "--json", str(out), "--levels", "8",
              "--resolution", "1"])
    assert main(["fatigue", str(tmp_path / "run.csv"), "--json", str(out),
                 "--levels", "0"]) != 0
    assert "levels must be an integer" in capsys.readouterr().err
