"""Structured (multiple-shooting) Levenberg-Marquardt of :mod:`ident.lm` (issue 9, item 7).

The Schur-complement step and the marginal covariance are checked against the dense normal
equations assembled explicitly; the solver against a nonlinear problem with a known
solution; the Jacobian of the output-error problem for its compact storage.
"""

from __future__ import annotations

import sys
from pathlib import Path

import lmfit
import numpy as np

from ident.dynamic import _covariance, fit_dynamic
from ident.lm import BlockJacobian, NormalEquations, covariance_blocks, levenberg_marquardt
from ident.output_error import GLOBALS, IDX, Channels, OutputErrorProblem
from ident.segments import split

sys.path.insert(0, str(Path(__file__).resolve().parent))

from test_dynamic import record  # noqa: E402

N_G, N_SEG, N_NU = 3, 50, 2


def random_block(rng: np.random.Generator, n_ch: int = 2) -> tuple[BlockJacobian, np.ndarray]:
    """Random block Jacobian with the output-error row layout (channel after channel, each
    cut into the segments) and a random residual."""
    edges = np.r_[0, np.cumsum(rng.integers(8, 30, N_SEG))]
    seg_of = np.repeat(np.arange(N_SEG), np.diff(edges))
    row_segment = np.tile(seg_of, n_ch)
    n_res = row_segment.size
    jac = BlockJacobian(glob=rng.normal(size=(n_res, N_G)) * [1.0, 1e3, 1e-2],
                        nuis=rng.normal(size=(n_res, N_NU)), row_segment=row_segment,
                        n_seg=N_SEG)
    return jac, rng.normal(size=n_res)


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def test_dense_equivalent_layout() -> None:
    jac, r = random_block(np.random.default_rng(0))
    dense = jac.dense()
    assert dense.shape == jac.shape == (r.size, N_G + N_SEG * N_NU)
    # each nuisance column non-zero on its own segment's rows only
    for i in (0, 17, N_SEG - 1):
        col = dense[:, N_G + i * N_NU]
        assert np.all(col[jac.row_segment != i] == 0.0)
        assert np.all(col[jac.row_segment == i] != 0.0)
    x = np.random.default_rng(1).normal(size=jac.shape[1])
    assert rel_err(jac.matvec(x), dense @ x) < 1e-12
    ne = NormalEquations.from_jacobian(jac, r)
    a = dense.T @ dense
    assert rel_err(ne.gradient(), dense.T @ r) < 1e-12
    assert rel_err(ne.diagonal(), np.diag(a)) < 1e-12
    assert abs(ne.quad(x) / (x @ a @ x) - 1.0) < 1e-12


def test_schur_step_matches_dense_solve() -> None:
    rng = np.random.default_rng(2)
    jac, r = random_block(rng)
    dense = jac.dense()
    a, b = dense.T @ dense, dense.T @ r
    ne = NormalEquations.from_jacobian(jac, r)
    p = a.shape[0]
    d = np.diag(a)
    for lam in (0.0, 1e-3, 10.0):
        free = np.ones(p, dtype=bool)
        if lam == 10.0:  # some variables frozen (at a bound): a global and two nuisances
            free[[1, N_G + 5, N_G + 2 * 31 + 1]] = False
        ref = np.zeros(p)
        af = (a + lam * np.diag(d))[np.ix_(free, free)]
        ref[free] = -np.linalg.solve(af, b[free])
        step = ne.solve(lam * d, free)
        assert rel_err(step, ref) < 1e-10, lam
        assert np.all(step[~free] == 0.0)


def test_marginal_covariance_matches_dense_inverse() -> None:
    jac, _ = random_block(np.random.default_rng(3))
    dense = jac.dense()
    inv = np.linalg.inv(dense.T @ dense)
    blocks = covariance_blocks(NormalEquations.from_jacobian(jac))
    assert blocks is not None
    cov_g, var_nu = blocks
    assert cov_g.shape == (N_G, N_G) and var_nu.shape == (N_SEG, N_NU)
    assert rel_err(cov_g, inv[:N_G, :N_G]) < 1e-10
    assert rel_err(var_nu.ravel(), np.diag(inv)[N_G:]) < 1e-10


def test_covariance_reports_rank_deficiency() -> None:
    jac, _ = random_block(np.random.default_rng(4))
    jac.glob[:, 2] = jac.glob[:, 0] * 3.0  # two globals indistinguishable
    assert covariance_blocks(NormalEquations.from_jacobian(jac)) is None
    jac, _ = random_block(np.random.default_rng(4))
    # a global indistinguishable from the nuisance offsets of all segments
    jac.glob[:, 1] = jac.nuis[:, 0]
    assert covariance_blocks(NormalEquations.from_jacobian(jac)) is None


def test_nonlinear_offsets_and_shared_rate() -> None:
    """y = o_i + s_i·τ + A·exp(−κ·τ) + B·τ² on each segment (τ the segment's local time):
    per-segment offset and slope (nuisances), shared A, κ, B; exact data."""
    n_seg, per = 40, 25
    tau = np.tile(np.linspace(0.0, 2.0, per), n_seg)
    seg = np.repeat(np.arange(n_seg), per)
    rng = np.random.default_rng(5)
    g_true = np.array([2.0, 1.3, -0.4])
    nu_true = rng.normal(size=(n_seg, 2))

    def model(x: np.ndarray) -> np.ndarray:
        a, kappa, bq = x[:3]
        nu = x[3:].reshape(n_seg, 2)
        return nu[seg, 0] + nu[seg, 1] * tau + a * np.exp(-kappa * tau) + bq * tau**2

    x_true = np.r_[g_true, nu_true.ravel()]
    y = model(x_true)

    def fun(x: np.ndarray) -> np.ndarray:
        return model(x) - y

    def jac(x: np.ndarray) -> BlockJacobian:
        a, kappa, _ = x[:3]
        e = np.exp(-kappa * tau)
        return BlockJacobian(glob=np.column_stack([e, -a * tau * e, tau**2]),
                             nuis=np.column_stack([np.ones_like(tau), tau]),
                             row_segment=seg, n_seg=n_seg)

    x0 = np.r_[1.0, 0.5, 0.0, np.zeros(2 * n_seg)]
    p = x0.size
    lb = np.r_[0.0, 0.0, -np.inf, np.full(p - 3, -np.inf)]
    ub = np.full(p, np.inf)
    res = levenberg_marquardt(fun, jac, x0, lb, ub, max_nfev=200, ftol=1e-15, xtol=1e-14)
    assert res.success, res.message
    assert np.max(np.abs(res.x - x_true)) < 1e-8
    assert isinstance(res.jac, BlockJacobian)
    # the dense Jacobian (no structure) reaches the same solution
    res_d = levenberg_marquardt(fun, lambda x: jac(x).dense(), x0, lb, ub, max_nfev=200,
                                ftol=1e-15, xtol=1e-14)
    assert np.max(np.abs(res_d.x - x_true)) < 1e-8
    assert isinstance(res_d.jac, np.ndarray)


def test_output_error_jacobian_is_compact() -> None:
    """200 segments: the Jacobian holds n_res × (n_g + n_ν) floats, not n_res × (n_g + 400),
    and a nuisance column equals the difference quotient of that segment's state alone."""
    rate, duration = 1000.0, 20.0
    t = np.arange(int(duration * rate) + 1) / rate
    rng = np.random.default_rng(6)
    load = 100.0 + 50.0 * np.sin(2 * np.pi * 2.0 * t) + rng.normal(0.0, 2.0, t.size)
    w_in = 57.0 + 0.5 * np.sin(2 * np.pi * 1.3 * t)
    ch = Channels(time=t, torque=load + rng.normal(0.0, 2.0, t.size), speed_in=w_in,
                  speed_out=w_in + rng.normal(0.0, 0.02, t.size), load_torque=load,
                  drive_torque=None)
    segs = split(t.size, rate, 0.1)
    assert len(segs) == 200
    prob = OutputErrorProblem(ch, "linear", segs, {"torque": 2.0, "speed_out": 0.02})
    g = np.zeros(len(GLOBALS))
    g[[IDX["I1"], IDX["I2"], IDX["k"], IDX["c"]]] = [13.6, 34.1, 4100.0, 40.0]
    nu = prob.nuisance_start(np.full(len(segs), 100.0 / 4100.0))
    vary = [IDX["I2"], IDX["k"], IDX["c"]]
    steps = 1e-4 * g[vary]
    jac = prob.jacobian(g, nu, vary, True, steps, np.full(3, np.inf))
    n_res = prob.n_res
    assert n_res == 2 * t.size
    assert jac.glob.shape == (n_res, 3)
    assert jac.nuis.shape == (n_res, 2)
    assert jac.row_segment.shape == (n_res,)
    assert jac.shape == (n_res, 3 + 400)  # the dense equivalent, never allocated
    # segment 57's initial twist, perturbed alone
    i, h = 57, 1e-6 + 1e-4 * abs(nu[57, 0])
    r0 = prob.residual(g, nu).copy()
    nup = nu.copy()
    nup[i, 0] += h
    diff = (prob.residual(g, nup) - r0) / h
    mine = np.where(jac.row_segment == i, jac.nuis[:, 0], 0.0)
    assert np.max(np.abs(mine - diff)) <= 1e-6 * np.max(np.abs(diff))


def test_dense_jacobian_without_nuisances() -> None:
    """A plain ndarray Jacobian: the ordinary dense LM (a linear problem in one step)."""
    rng = np.random.default_rng(7)
    a = rng.normal(size=(200, 4))
    x_true = np.array([1.0, -2.0, 0.5, 3.0])
    y = a @ x_true
    res = levenberg_marquardt(lambda x: a @ x - y, lambda x: a, np.zeros(4),
                              np.full(4, -np.inf), np.full(4, np.inf), ftol=1e-15)
    assert np.max(np.abs(res.x - x_true)) < 1e-8
    assert isinstance(res.jac, np.ndarray)


def dense_covariance(jac: np.ndarray, chisqr: float, n_data: int, n_phys: int) -> np.ndarray:
    """The former dense ``ident.dynamic._covariance`` (reference)."""
    norms = np.linalg.norm(jac, axis=0)
    keep = np.ones(jac.shape[1], dtype=bool)
    keep[n_phys:] = norms[n_phys:] > 1e-9 * float(np.max(norms[:n_phys]))
    jk = jac[:, keep]
    cov = np.zeros((jac.shape[1], jac.shape[1]))
    cov[np.ix_(keep, keep)] = np.linalg.inv(jk.T @ jk) * chisqr / (n_data - jk.shape[1])
    return cov


def test_dynamic_covariance_matches_dense_with_dropped_nuisance() -> None:
    """A nuisance without influence (a clutch overrunning a whole segment) gets zero
    variance and does not count as a parameter, as in the dense computation."""
    jac, r = random_block(np.random.default_rng(8))
    jac.nuis[jac.row_segment == 12, 0] = 0.0
    chisqr = float(r @ r)
    cov, msg = _covariance(jac, chisqr, r.size)
    assert cov is not None, msg
    ref = dense_covariance(jac.dense(), chisqr, r.size, N_G)
    assert rel_err(cov[0], ref[:N_G, :N_G]) < 1e-10
    assert rel_err(cov[1].ravel(), np.diag(ref)[N_G:]) < 1e-10
    assert cov[1][12, 0] == 0.0


def test_covariance_without_nuisances() -> None:
    rng = np.random.default_rng(9)
    a = rng.normal(size=(100, 3))
    blocks = covariance_blocks(NormalEquations.from_jacobian(BlockJacobian.from_dense(a)))
    assert blocks is not None
    assert rel_err(blocks[0], np.linalg.inv(a.T @ a)) < 1e-12
    assert blocks[1].shape == (0, 0)


def test_dynamic_fit_with_expr_constraint_uses_block_form() -> None:
    """The plain-difference Jacobian (``expr`` constraints) is in block form too."""
    p = lmfit.Parameters()
    p.add("k", value=4000.0, min=1.0)
    p.add("c", expr="k / 100.0")
    out = fit_dynamic(record(duration=4.0), "linear", params=p, segment_s=1.0)
    assert out.success, out.message
    assert out.var_names == ["I2", "k"] and out.covar is not None
    assert out.covar.shape == (2, 2)
    assert len(out.extra["segments"]) == 4
    assert all(0.0 < s["twist0_stderr"] < 1e-3 for s in out.extra["segments"])
    assert abs(out.params["c"].value - out.params["k"].value / 100.0) < 1e-9
