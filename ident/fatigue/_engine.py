"""Chunk, NaN-segment and state bookkeeping around the compiled detector (the *detector* half).

:class:`Engine` owns the detector state of the live segment and the raw output of finished
segments. It is fed chunk by chunk; a whole signal is one chunk. Recording policies (residue
handling, cycle records, turning-point records) live in the public modules that use it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _kernel as K
from ._validate import (
    SignalError,
    as_signal,
    check_hysteresis,
    check_nan_policy,
    check_time,
    describe_nan,
)

METHODS = {"turning": 0, "astm": 1, "fourpoint": 2}


@dataclass(frozen=True)
class Quantiser:
    """Load classes applied to every sample before turning points are found.

    Class ``j`` covers ``[lo + j*step, lo + (j+1)*step)`` (left-closed; edges computed as
    ``j*step + lo`` in float64, as ``numpy.linspace``) and carries ``vbase + j*vstep``, its
    centre. Build with :meth:`from_levels` (fatpack's ``k`` classes over [min, max]) or
    :meth:`from_resolution` (fixed width and origin, for streaming).
    """

    lo: float
    step: float
    vbase: float
    vstep: float
    resolution: float  # nominal class width, N·m
    origin: float  # nominal centre of a class, N·m
    levels: int | None = None

    @property
    def params(self) -> np.ndarray:
        return np.array([self.lo, self.step, 1.0 / self.step, self.vbase, self.vstep])

    @classmethod
    def from_resolution(cls, resolution: float, origin: float = 0.0) -> Quantiser:
        """Classes of width ``resolution`` centred on ``origin + j*resolution``."""
        r = check_resolution(resolution)
        o = float(origin)
        if not np.isfinite(o):
            raise ValueError(f"origin must be a finite torque, N·m; got {origin}")
        return cls(lo=o - 0.5 * r, step=r, vbase=o, vstep=r, resolution=r, origin=o)

    @classmethod
    def from_levels(cls, levels: int, xmin: float, xmax: float) -> Quantiser | None:
        """fatpack's ``find_reversals(y, k=levels)`` classes (same float arithmetic).

        ``levels + 1`` classes of width ``w = (xmax - xmin) / levels`` centred on
        ``xmin + j*w``; ``None`` for a constant signal (nothing to quantise).
        """
        k = check_levels(levels)
        if not xmax > xmin:
            return None
        dy = (xmax - xmin) / (2.0 * k)  # fatpack.rainflow.get_load_class_boundaries
        y0, y1 = xmin - dy, xmax + dy
        step = (y1 - y0) / (k + 1)  # numpy.linspace(y0, y1, k + 2): edge j = j*step + y0
        dz = (1.0 * step + y0) - y0  # fatpack: dY = Y[1] - Y[0]
        return cls(lo=y0, step=step, vbase=y0 + dz / 2.0, vstep=dz,
                   resolution=(xmax - xmin) / k, origin=float(xmin), levels=k)


def check_levels(levels: Any) -> int:
    if isinstance(levels, bool) or not isinstance(levels, (int, np.integer)) or levels < 1:
        raise ValueError(f"levels must be an integer >= 1 (fatpack's k); got {levels!r}")
    return int(levels)


def check_resolution(resolution: Any) -> float:
    try:
        r = float(resolution)
    except (TypeError, ValueError):
        raise ValueError(
            f"resolution must be a class width > 0, N·m; got {resolution!r}") from None
    if not np.isfinite(r) or r <= 0:
        raise ValueError(f"resolution must be a finite class width > 0, N·m; got {r}")
    return r


def levels_quantiser(levels: int, x: np.ndarray) -> tuple[Quantiser | None, bool]:
    """The :meth:`Quantiser.from_levels` classes of a whole signal ``x`` (float64) over the
    min and max of its finite samples, and whether ``x`` is all finite.
    The quantiser is ``None`` when ``x`` is constant or has no finite sample."""
    check_levels(levels)
    if x.shape[0] == 0:
        return None, True
    lo, hi, nan = K.min_max(x)
    finite = bool(not nan and np.isfinite(lo) and np.isfinite(hi))
    if not finite:
        f = x[np.isfinite(x)]
        if f.shape[0] == 0:
            return None, False
        lo, hi = float(f.min()), float(f.max())
    return Quantiser.from_levels(levels, lo, hi), bool(finite)


@dataclass
class RawSegment:
    """Raw detector output of one finite segment (no policy applied yet)."""

    fv: np.ndarray
    tv: np.ndarray
    fi: np.ndarray
    ti: np.ndarray
    ft: np.ndarray
    tt: np.ndarray
    kind: np.ndarray
    residue_v: np.ndarray
    residue_i: np.ndarray
    residue_t: np.ndarray
    last_index: int


def _outputs(cap: int) -> tuple[np.ndarray, ...]:
    return (
        np.empty(cap), np.empty(cap), np.empty(cap, np.int64), np.empty(cap, np.int64),
        np.empty(cap), np.empty(cap), np.empty(cap, np.int8),
    )


_NO_TIME = np.zeros(1)
_BIG = 1 << 18  # entries (2 MiB of float64)
_HUGE = 1 << 22


class Engine:
    """Stateful turning-point detector and rainflow stack, fed chunk by chunk.

    Parameters
    ----------
    method : {"turning", "astm", "fourpoint"}
        ``"turning"`` records turning points only.
    hysteresis : float
        Hysteresis gate h, N·m: a reversal is accepted only once the torque has moved back by
        more than h from it.
    nan_policy : {"raise", "split"}
        ``"raise"``: a NaN sample is an error. ``"split"``: NaN runs end the current segment
        and the next finite sample starts a new, independent one (never bridged).
    """

    def __init__(
        self,
        method: str,
        hysteresis: float = 0.0,
        nan_policy: str = "raise",
        quantiser: Quantiser | None = None,
    ):
        if method not in METHODS:
            raise ValueError(f"method must be one of {tuple(METHODS)}; got {method!r}")
        check_nan_policy(nan_policy)
        self.method = method
        self.hysteresis = check_hysteresis(hysteresis)
        self.nan_policy = nan_policy
        self._code = METHODS[method]
        self.n_samples = 0
        self.has_time: bool | None = None
        self.done: list[RawSegment] = []
        self._scratch = K.scratch()  # per engine: the kernels release the GIL
        self.quantiser = quantiser
        self._qp = quantiser.params if quantiser is not None else None
        self._new_live()

    # -- live segment -------------------------------------------------------------------
    def _new_live(self) -> None:
        self._si, self._sf = K.new_state()
        self._stk: tuple[np.ndarray, ...] = (np.empty(64), np.empty(64, np.int64), np.empty(64))
        self._out: tuple[np.ndarray, ...] = _outputs(64)
        self._shared = False  # a result() holds views of the buffers: copy before writing
        self._last = -1

    @staticmethod
    def _grown(
        arrs: tuple[np.ndarray, ...], used: int, need: int, force: bool
    ) -> tuple[np.ndarray, ...]:
        cap = arrs[0].shape[0]
        if need <= cap and not force:
            return arrs
        new = max(2 * cap, need) if need > cap else cap
        if new >= _BIG:
            # Large buffers get at least _HUGE entries (32 MiB): glibc then always maps them
            # afresh (huge-page backed with numpy's madvise) instead of carving them from a
            # heap it trims on every free, which re-faults every 4 KiB page on the next call
            # (+4 ms per 1e6 samples measured). Untouched capacity costs address space only.
            new = max(new, _HUGE)
        out = []
        for a in arrs:
            b = np.empty(new, a.dtype)
            b[:used] = a[:used]
            out.append(b)
        return tuple(out)

    def _reserve(self, n: int) -> None:
        si = self._si
        top = int(si[K.I_TOP])
        live = top - int(si[K.I_BASE])
        self._stk = self._grown(self._stk, top, top + n + 2, self._shared)
        if self._code != 0:
            nout = int(si[K.I_NOUT])
            self._out = self._grown(self._out, nout, nout + live + n + 2, self._shared)
        self._shared = False

    def _scan(self, x: np.ndarray, t: np.ndarray | None, offset: int) -> None:
        n = x.shape[0]
        self._reserve(n)
        has_t = t is not None
        tt = t if has_t else _NO_TIME
        if self._qp is not None and self.hysteresis == 0.0:
            K.scan_quant(x, tt, has_t, offset, self._code, self._qp, self._si, self._sf,
                         *self._stk, *self._out, *self._scratch)  # type: ignore[call-arg]
        elif self._qp is not None:
            K.scan(K.quantise(x, self._qp), tt, has_t, offset, self.hysteresis, self._code,
                   self._si, self._sf, *self._stk, *self._out)
        elif self.hysteresis == 0.0:
            K.scan_exact(x, tt, has_t, offset, self._code, self._si, self._sf,
                         *self._stk, *self._out, *self._scratch)  # type: ignore[call-arg]
        else:
            K.scan(x, tt, has_t, offset, self.hysteresis, self._code, self._si, self._sf,
                   *self._stk, *self._out)
        self._last = offset + n - 1

    def _finished_copy(self) -> RawSegment | None:
        """The live segment as if the signal ended now (the live state is left untouched).

        The final cycles are written into spare capacity of the output buffers and returned
        as views; the buffers are then marked shared and copied before the next write.
        """
        if self._si[K.I_STARTED] == 0:
            return None
        self._reserve(0)
        si = self._si.copy()
        sf = self._sf.copy()
        top = int(si[K.I_TOP])
        if self._code == 0:  # append-only stack: finish only writes at top
            stk = self._stk
        else:  # finish reshapes the stack: work on a copy (the residue is small)
            stk = tuple(np.concatenate((a[:top], a[:2])) for a in self._stk)
        has_t = bool(self.has_time)
        K.finish(self._code, has_t, si, sf, *stk, *self._out)
        self._shared = True
        nout = int(si[K.I_NOUT])
        top = int(si[K.I_TOP])
        o = [a[:nout] for a in self._out]
        return RawSegment(fv=o[0], tv=o[1], fi=o[2], ti=o[3], ft=o[4], tt=o[5], kind=o[6],
                          residue_v=stk[0][:top], residue_i=stk[1][:top],
                          residue_t=stk[2][:top], last_index=self._last)

    def _close_live(self) -> None:
        seg = self._finished_copy()
        if seg is not None:
            self.done.append(seg)
        self._new_live()

    # -- public -------------------------------------------------------------------------
    def feed(self, chunk: Any, time: Any = None, all_finite: bool = False) -> None:
        """Feed the next chunk of torque samples (N·m) and, optionally, their times (s).

        ``all_finite=True`` vouches that the chunk is all finite (already checked).
        """
        x = as_signal(chunk, name="torque chunk")
        n = x.shape[0]
        has_t = time is not None
        if self.has_time is None:
            self.has_time = has_t
        elif self.has_time != has_t:
            raise SignalError(
                "give a time vector with every chunk or with none: the first chunk "
                f"{'had' if self.has_time else 'had no'} time, this one "
                f"{'has' if has_t else 'has none'}"
            )
        t = check_time(time, n) if has_t else None
        if n == 0:
            return
        offset = self.n_samples
        if all_finite or K.all_finite(x):
            self._scan(x, t, offset)
        else:
            finite = np.isfinite(x)
            inf = np.isinf(x)
            if inf.any():
                k = int(np.argmax(inf))
                raise SignalError(
                    f"torque signal has {int(inf.sum())} infinite sample(s), first at sample "
                    f"{offset + k}; infinite torque is a sensor or conversion fault, not a load"
                )
            if self.nan_policy == "raise":
                raise SignalError(
                    f"torque signal has {describe_nan(x, offset, t)}. NaN runs are never "
                    "bridged: pass nan_policy='split' (CLI: --nan split) to count the finite "
                    "segments separately, or fill the gaps before counting"
                )
            padded = np.concatenate(([False], finite, [False])).view(np.int8)
            bounds = np.flatnonzero(np.diff(padded))
            pos = 0
            for s, e in zip(bounds[0::2], bounds[1::2], strict=True):
                if s > pos:
                    self._close_live()
                self._scan(x[s:e], None if t is None else t[s:e], offset + int(s))
                pos = int(e)
            if pos < n:
                self._close_live()
        self.n_samples += n

    def segments(self) -> list[RawSegment]:
        """Raw output of every segment so far, the live one finished on a copy."""
        live = self._finished_copy()
        return self.done + ([live] if live is not None else [])

    def absorb(self, other: Engine) -> None:
        """Append ``other``'s segments (an independent history) as finished segments."""
        if self.has_time is not None and other.has_time is not None:
            if self.has_time != other.has_time:
                raise SignalError("cannot merge a counter fed with time and one fed without")
        self._close_live()
        self.done.extend(other.segments())
        self.n_samples += other.n_samples
        if self.has_time is None:
            self.has_time = other.has_time
