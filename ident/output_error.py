"""The output-error problem of the dynamic fit: parameters → simulated channels → residuals.

One :class:`OutputErrorProblem` holds a two-inertia driveline compiled once for the
candidate model, the measured excitation encoded once for the compiled ``sim`` integrator,
and the shooting segments (:mod:`ident.segments`). Each evaluation writes the parameter
values into the kernel's arrays in place (inertias and the shaft parameter row), runs every
segment through :func:`sim.simulate.run_kernel` into one preallocated output buffer and
returns the noise-scaled residuals. :meth:`OutputErrorProblem.jacobian` is a forward
finite-difference Jacobian that exploits the structure of multiple shooting: each
segment's initial state moves only that segment's rows, so one nuisance kind is perturbed in
all segments in a single simulation (one evaluation per physical parameter plus one per
nuisance kind), and the nuisance columns are stored compactly
(:class:`ident.lm.BlockJacobian`).

Inputs and outputs (the two-inertia chain: inertia 0 the tractor side, 1 the machine side):

* ``drive_torque`` measured → applied to inertia 0 and ``speed_in`` is a fitted output;
  otherwise ``speed_in`` is a prescribed motion of inertia 0 (then I1 does not enter);
* ``load_torque`` measured → applied to inertia 1 (resisting) and ``speed_out`` is a
  fitted output; otherwise ``speed_out`` is prescribed on inertia 1 (then I2 does not enter);
* ``torque`` (the shaft torque) is always a fitted output.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ident.lm import BlockJacobian
from ident.models import candidate
from ident.segments import Segment, smooth
from sim import kernel as kn
from sim.driveline import two_inertia
from sim.elements import Element, Form
from sim.excitation import Excitation, Series, SpeedSeries, encode
from sim.model import compile_model
from sim.simulate import State, run_kernel

#: the physical parameters the problem understands, in vector order
GLOBALS = ("I1", "I2", "k", "c", "backlash", "freeplay", "slip_torque", "k1")
IDX = {name: i for i, name in enumerate(GLOBALS)}
#: RK4 accuracy target of the fit's integration step, |λ|·h (λ the fastest rate)
STEP_LIMIT = 0.1
#: at most this many steps per sample (an optimiser trial with a tiny slip-clutch damping
#: would otherwise ask for millions; RK4 stays stable up to |λ|·h ≈ 2.8)
MAX_DECIM = 32
#: a segment's nuisance column whose norm is below this fraction of the largest of its kind
#: is taken as zero: the state has no influence there (a clutch overrunning the whole
#: segment) and the difference quotient is rounding noise, whose Gauss-Newton step would be
#: huge and meaningless
NUISANCE_FLOOR = 1e-6

# kernel output columns of a two-inertia chain (sim.simulate.columns)
COL_W1, COL_W2, COL_T, COL_Y, COL_S, COL_OFF, COL_MODE, COL_ENGAGED = 2, 3, 4, 5, 6, 7, 8, 9
CHANNEL_COL = {"torque": COL_T, "speed_in": COL_W1, "speed_out": COL_W2}


def model_elements(model: str, pitch: float = 0.0) -> tuple[Element, ...]:
    """Shaft elements of a candidate model, with placeholder values (set per evaluation)."""
    try:
        return candidate(model).placeholder_elements(pitch)
    except KeyError as e:
        raise ValueError(e.args[0]) from None


@dataclass
class Channels:
    """Measured arrays of one record (SI, referred), on a uniform grid starting at 0 s."""

    time: np.ndarray
    torque: np.ndarray
    speed_in: np.ndarray | None
    speed_out: np.ndarray | None
    load_torque: np.ndarray | None
    drive_torque: np.ndarray | None

    @property
    def rate(self) -> float:
        """Sample rate, Hz."""
        return float((self.time.size - 1) / (self.time[-1] - self.time[0]))


class OutputErrorProblem:
    """Simulate a candidate model against one record and return scaled residuals.

    Parameters
    ----------
    ch : Channels
        The record.
    model : str
        Candidate model (a key of :data:`ident.models.MODELS`).
    segments : sequence of Segment
        Shooting segments covering the record.
    sigma : dict of str → float
        Noise level of each fitted output channel (same unit as the channel).
    pitch : float
        Ratchet pitch of an overrun clutch, rad (0 = sprag freewheel).
    form : {"physical", "paper"}
        Torque-law form.
    """

    def __init__(self, ch: Channels, model: str, segments: Sequence[Segment],
                 sigma: dict[str, float], *, pitch: float = 0.0,
                 form: Form = "physical") -> None:
        self.ch = ch
        self.cand = candidate(model)
        self.model = self.cand.name
        self.segments = list(segments)
        self.torque_driven_in = ch.drive_torque is not None
        self.torque_driven_out = ch.load_torque is not None
        self.outputs = ["torque"]
        if self.torque_driven_in:
            self.outputs.append("speed_in")
        if self.torque_driven_out:
            self.outputs.append("speed_out")
        self.sigma = {c: float(sigma[c]) for c in self.outputs}
        self.dt = 1.0 / ch.rate
        n = ch.time.size
        self.n = n
        d = two_inertia(1.0, 1.0, 1000.0, 10.0, elements=model_elements(model, pitch),
                        form=form)
        self.driveline = d
        self.cm = compile_model(d)
        exc: list[Excitation] = []
        if ch.drive_torque is not None:
            exc.append(Series(ch.time, ch.drive_torque, role="drive"))
        else:
            assert ch.speed_in is not None
            exc.append(SpeedSeries(ch.time, ch.speed_in, target="tractor"))
        if ch.load_torque is not None:
            exc.append(Series(ch.time, ch.load_torque, role="load"))
        else:
            assert ch.speed_out is not None
            exc.append(SpeedSeries(ch.time, ch.speed_out, target="machine"))
        self.enc = encode(d, exc, float(ch.time[-1]))
        # initial speeds of each segment: the prescribed series itself, else the smoothed
        # measurement (see ident.segments)
        rate = ch.rate
        w_in = (smooth(ch.speed_in, rate) if (self.torque_driven_in and ch.speed_in is not None)
                else ch.speed_in)
        w_out = (smooth(ch.speed_out, rate)
                 if (self.torque_driven_out and ch.speed_out is not None) else ch.speed_out)
        starts = np.array([s.start for s in self.segments])
        self.w1_0 = np.zeros(len(starts)) if w_in is None else w_in[starts].astype(float)
        self.w2_0 = np.zeros(len(starts)) if w_out is None else w_out[starts].astype(float)
        # measured outputs, NaN-masked weights
        self.meas = {c: np.asarray(getattr(ch, c), dtype=float) for c in self.outputs}
        self.weight = {}
        for c in self.outputs:
            ok = np.isfinite(self.meas[c])
            self.weight[c] = ok / self.sigma[c]
            self.meas[c] = np.where(ok, self.meas[c], 0.0)
        self.out = np.zeros((n, kn.n_output_columns(2)))
        self.states = [State(np.zeros(self.cm.n_state), np.zeros(1), np.zeros(1))
                       for _ in self.segments]
        self.n_res = n * len(self.outputs)
        #: segment index of each residual row (rows outside every segment, if any, are
        #: counted to segment 0: their residual does not depend on any nuisance)
        seg_of = np.zeros(n, dtype=int)
        for i, seg in enumerate(self.segments):
            seg_of[seg.start:seg.stop] = i
        self.row_segment = np.tile(seg_of, len(self.outputs))
        self.nfev = 0

    # -- parameters -------------------------------------------------------------------------
    def _set(self, g: np.ndarray) -> None:
        cm = self.cm
        cm.inertia[0] = g[IDX["I1"]]
        cm.inertia[1] = g[IDX["I2"]]
        cm.set_shaft(0, k=g[IDX["k"]], c=g[IDX["c"]],
                     gap=g[IDX["backlash"]] + g[IDX["freeplay"]],
                     slip_torque=g[IDX["slip_torque"]], breakaway_torque=g[IDX["slip_torque"]],
                     k1=g[IDX["k1"]])

    def fastest_rate(self, g: np.ndarray, y_scale: float = 0.05) -> float:
        """Largest rate of the linearised model at parameters g, 1/s."""
        inv = 0.0
        if self.torque_driven_in:
            inv += 1.0 / g[IDX["I1"]]
        if self.torque_driven_out:
            inv += 1.0 / g[IDX["I2"]]
        k = g[IDX["k"]] + g[IDX["k1"]] * y_scale if self.cand.hardening else g[IDX["k"]]
        lam = max(math.sqrt(max(k, 0.0) * inv), g[IDX["c"]] * inv)
        if self.cand.slip and g[IDX["c"]] > 0:
            lam = max(lam, g[IDX["k"]] / g[IDX["c"]])
        return lam

    def decimation(self, g: np.ndarray) -> int:
        """Integration steps per sample so that |λ|·h ≤ :data:`STEP_LIMIT`."""
        return min(MAX_DECIM, max(1, math.ceil(self.fastest_rate(g) * self.dt / STEP_LIMIT)))

    # -- simulation ---------------------------------------------------------------------------
    @property
    def nuisance_names(self) -> list[str]:
        """Per-segment initial-state nuisances, in column order: the twist (rad), then the
        speeds of the torque-driven inertias (rad/s)."""
        names = ["twist0"]
        if self.torque_driven_out:
            names.append("speed_out0")
        if self.torque_driven_in:
            names.append("speed_in0")
        return names

    def nuisance_start(self, y0: np.ndarray) -> np.ndarray:
        """Nuisance matrix (segments × :attr:`nuisance_names`) from initial twists and the
        smoothed measured speeds."""
        cols = [y0]
        if self.torque_driven_out:
            cols.append(self.w2_0)
        if self.torque_driven_in:
            cols.append(self.w1_0)
        return np.column_stack(cols)

    def simulate(self, g: np.ndarray, nu: np.ndarray, decim: int | None = None,
                 which: Sequence[int] | None = None) -> np.ndarray:
        """Run the segments (all, or the indices ``which``) into the output buffer.

        ``nu`` is the nuisance matrix (segments × :attr:`nuisance_names`). Returns the buffer
        (n_samples × kernel output columns); rows of segments not run keep their content.
        """
        self._set(g)
        if decim is None:
            decim = self.decimation(g)
        h = self.dt / decim
        t = self.ch.time
        idx = range(len(self.segments)) if which is None else which
        i_out = 1 if self.torque_driven_out else -1
        i_in = (2 if self.torque_driven_out else 1) if self.torque_driven_in else -1
        for i in idx:
            seg = self.segments[i]
            st = self.states[i]
            x = st.x
            x[:] = 0.0
            x[0] = nu[i, 0]
            x[2] = nu[i, i_in] if i_in > 0 else self.w1_0[i]
            x[3] = nu[i, i_out] if i_out > 0 else self.w2_0[i]
            st.offset[0] = 0.0
            st.mode[0] = 0.0
            run_kernel(self.cm, self.enc, st, float(t[seg.start]), h, (seg.n - 1) * decim,
                       decim, self.out[seg.start:seg.stop])
        self.nfev += 1
        return self.out

    def residual_from(self, out: np.ndarray, dest: np.ndarray | None = None) -> np.ndarray:
        """Weighted residuals (measured − simulated)/σ, stacked channel after channel."""
        r = np.empty(self.n_res) if dest is None else dest
        n = self.n
        for k, c in enumerate(self.outputs):
            np.subtract(self.meas[c], out[:, CHANNEL_COL[c]], out=r[k * n:(k + 1) * n])
            r[k * n:(k + 1) * n] *= self.weight[c]
        return r

    def residual(self, g: np.ndarray, nu: np.ndarray, decim: int | None = None) -> np.ndarray:
        """Weighted residuals at physical parameters g and nuisances nu."""
        return self.residual_from(self.simulate(g, nu, decim))

    def predicted(self) -> dict[str, np.ndarray]:
        """Simulated output channels of the last evaluation (copies)."""
        return {c: self.out[:, CHANNEL_COL[c]].copy() for c in self.outputs}

    def rows_of(self, which: Sequence[int]) -> np.ndarray:
        """Residual row indices of the given segments (all channels)."""
        rows = [np.arange(self.segments[i].start, self.segments[i].stop) for i in which]
        base = np.concatenate(rows) if rows else np.zeros(0, dtype=int)
        return np.concatenate([base + k * self.n for k in range(len(self.outputs))])

    # -- Jacobian ----------------------------------------------------------------------------
    def jacobian(self, g: np.ndarray, nu: np.ndarray, vary_g: Sequence[int], vary_nu: bool,
                 steps: np.ndarray, upper: np.ndarray, r0: np.ndarray | None = None,
                 ) -> BlockJacobian:
        """Forward-difference Jacobian of the residuals in block form.

        Columns: the globals ``vary_g`` (dense, in that order), then, when ``vary_nu``, the
        nuisances compact (:class:`ident.lm.BlockJacobian`: column m of ``nuis`` holds each
        row's derivative with respect to nuisance m of its own segment, variable order
        ``nu.ravel()``). ``steps`` holds the absolute step of each varied global (same
        order), ``upper`` its upper bound (a step that would cross it is taken backwards).
        One nuisance kind is perturbed in all segments at once (each moves only its own
        segment's rows); a column below :data:`NUISANCE_FLOOR` of its kind's largest is
        set to zero.
        """
        decim = self.decimation(g)
        if r0 is None:
            r0 = self.residual(g, nu, decim)
        n_nu = nu.shape[1] if vary_nu else 0
        jg = np.empty((self.n_res, len(vary_g)))
        jn = np.empty((self.n_res, n_nu))
        r1 = np.empty(self.n_res)
        for col, (j, hstep) in enumerate(zip(vary_g, steps, strict=True)):
            gp = g.copy()
            hs = hstep if g[j] + hstep <= upper[col] else -hstep
            gp[j] += hs
            self.residual_from(self.simulate(gp, nu, decim), r1)
            jg[:, col] = (r1 - r0) / hs
        for m in range(n_nu):
            d = np.maximum(1e-7, 1e-4 * np.abs(nu[:, m])) + (1e-6 if m == 0 else 1e-5)
            nup = nu.copy()
            nup[:, m] += d
            self.residual_from(self.simulate(g, nup, decim), r1)
            jn[:, m] = (r1 - r0) / d[self.row_segment]
            norm2 = np.bincount(self.row_segment, weights=jn[:, m] ** 2,
                                minlength=len(self.segments))
            dead = norm2 <= NUISANCE_FLOOR**2 * float(np.max(norm2))
            jn[dead[self.row_segment], m] = 0.0
        # leave the buffer at the base point
        self.simulate(g, nu, decim)
        return BlockJacobian(glob=jg, nuis=jn, row_segment=self.row_segment,
                             n_seg=len(self.segments) if vary_nu else 0)
