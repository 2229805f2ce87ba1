"""Shaft twist y(t) and twist rate ẏ(t) from a signal table.

The twist is taken from the recorded angles (``angle_in − angle_out``) when both are present,
else from the trapezoidal integral of the speed difference ``∫(ω_in − ω_out) dt``. An
integrated twist starts at 0 at the first sample of each finite run, so it misses

* the static deflection at that instant (an unknown constant, ``twist_offset``, rad), and
* a slow drift (``twist_drift``, rad/s) caused by a speed-sensor mismatch: a relative scale
  error e of one sensor adds e·∫ω dt ≈ e·Ω·t at a near-constant mean speed Ω, and a speed
  offset b adds b·t. Both are linear in time.

A relative *scale* error ε of a speed sensor adds ``ε·∫ω_in dt`` to the integrated twist:
its mean-speed part ``ε·ω̄_in·t`` is a drift, but the rest, ``ε·∫(ω_in − ω̄_in)dt``, follows the
drive-side angle fluctuation and is not linear in time (a scale error of ``speed_out`` gives
``ε·∫ω_out dt = ε·(∫ω_in dt − y)``, the same basis up to a rescaling of the twist). The
record carries that basis (``scale_basis``, and its rate ``scale_rate``).

Neither is assumed away: the estimators model the twist as
``y = y_base + twist_offset[segment] + twist_drift·t + twist_scale·scale_basis`` and fit the
three as nuisance parameters. Angles carry their own origin, so with angles they default to
fixed zeros (the caller may free offset and drift).

The twist rate is always the speed difference when speeds are recorded (the derivative of
the angle difference otherwise). The modelled twist rate is ``ẏ + twist_drift``, consistent
with the modelled twist; with angles, the speed difference is first shifted so that its
integral matches the angle difference over each segment (a speed-sensor mismatch would
otherwise bias the damper torque). An optional zero-phase low-pass filter can be applied to
the torque and to the speed difference together, so that both see the same phase and gain.

NaN runs: with ``nan_policy="raise"`` a non-finite value raises an
:class:`~ident.errors.IdentificationError` naming the time span of the first NaN run; with
``"omit"`` the record is split at every NaN run into finite segments, each with its own
integration start (so its own ``twist_offset``), and the NaN samples are dropped.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pandas as pd
from scipy.signal import butter, sosfiltfilt

from ident.errors import IdentificationError
from ident.signal_table import validate_signal_table

TwistSource = Literal["auto", "angles", "speeds"]
NanPolicy = Literal["raise", "omit"]


@dataclass
class TwistRecord:
    """Fit-ready arrays on the finite samples of a signal table.

    Attributes
    ----------
    time : ndarray
        Sample times, s.
    torque : ndarray
        Measured shaft torque, N·m (low-passed when requested).
    twist : ndarray
        Base twist y_base, rad: angle difference, or integrated speed difference starting at 0
        in each segment.
    twist_rate : ndarray
        Twist rate ẏ, rad/s.
    segment : ndarray of int
        Segment index of each sample (a new segment after every omitted NaN run).
    source : {"angles", "speeds"}
        Where the twist came from.
    rate : float
        Sample rate, Hz.
    segments : list of (float, float)
        Start and end time of each segment, s.
    dropped : list of (float, float)
        Time spans of the omitted NaN runs, s.
    scale_basis : ndarray or None
        Twist basis of a relative speed-sensor scale error, rad: ``∫(ω_in − ω̄_in)dt`` per
        segment (the integrated drive-side speed with its mean slope removed, which the
        linear drift already carries). ``None`` when the twist comes from the angles.
    scale_rate : ndarray or None
        Its rate ``ω_in − ω̄_in``, rad/s.
    """

    time: np.ndarray
    torque: np.ndarray
    twist: np.ndarray
    twist_rate: np.ndarray
    segment: np.ndarray
    source: str
    rate: float
    segments: list[tuple[float, float]] = field(default_factory=list)
    dropped: list[tuple[float, float]] = field(default_factory=list)
    scale_basis: np.ndarray | None = None
    scale_rate: np.ndarray | None = None

    @property
    def n_segments(self) -> int:
        """Number of finite segments."""
        return len(self.segments)


def true_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Start and stop (exclusive) indices of the runs of True in a boolean array."""
    m = np.concatenate(([False], mask, [False])).astype(np.int8)
    d = np.diff(m)
    starts = np.flatnonzero(d == 1)
    stops = np.flatnonzero(d == -1)
    return list(zip(starts.tolist(), stops.tolist(), strict=True))


def integrate_trapezoid(rate_signal: np.ndarray, dt: float) -> np.ndarray:
    """Cumulative trapezoidal integral starting at 0 (vectorised).

    Parameters
    ----------
    rate_signal : ndarray
        Samples of the integrand (e.g. a speed difference, rad/s).
    dt : float
        Sample interval, s.

    Returns
    -------
    ndarray
        Integral at every sample (e.g. rad), same length as the input.
    """
    out = np.empty_like(rate_signal, dtype=float)
    out[0] = 0.0
    np.cumsum(0.5 * dt * (rate_signal[1:] + rate_signal[:-1]), out=out[1:])
    return out


#: default cut-off of the twist-rate low-pass, Hz (p.t.o. driveline modes: 1-10 Hz)
RATE_LOWPASS_HZ = 40.0


def reconstruct_twist(table: pd.DataFrame, *, source: TwistSource = "auto",
                      nan_policy: NanPolicy = "raise", lowpass: float | None = None,
                      rate_lowpass: float | None = RATE_LOWPASS_HZ,
                      name: str = "signal table") -> TwistRecord:
    """Twist and twist rate of the shaft from a signal table.

    Parameters
    ----------
    table : DataFrame
        Signal table with ``time`` (s), ``torque`` (N·m) and ``speed_in``/``speed_out``
        (rad/s) and/or ``angle_in``/``angle_out`` (rad).
    source : {"auto", "angles", "speeds"}
        ``"auto"`` uses the angles when both are present, else the speeds.
    nan_policy : {"raise", "omit"}
        What to do with non-finite values in the used channels (see the module docstring).
    lowpass : float, optional
        Cut-off of a zero-phase 4th-order Butterworth low-pass applied to the torque and the
        twist rate alike, Hz (per segment). ``None`` filters nothing.
    rate_lowpass : float or None
        Cut-off of a zero-phase low-pass applied to the twist rate only, Hz (default
        :data:`RATE_LOWPASS_HZ`; ``None`` or above 0.4 × the sample rate: no filter). The
        twist rate is the regressor of the damping: white speed-sensor noise on it biases c
        low by the noise-to-signal variance ratio (errors in variables, about −0.3 % with
        the synthetic sensors). Driveline modes lie well below the cut-off, so the filter
        removes noise, not signal; the torque (the fitted quantity) is left unfiltered.
    name : str
        Name used in messages.

    Returns
    -------
    TwistRecord

    Raises
    ------
    IdentificationError
        When the channels needed for the twist are missing, a NaN run is found under
        ``nan_policy="raise"``, or fewer than 10 finite samples remain.
    """
    cols = set(table.columns)
    has_angles = {"angle_in", "angle_out"} <= cols
    has_speeds = {"speed_in", "speed_out"} <= cols
    if source == "auto":
        source = "angles" if has_angles else "speeds"
    if source == "angles" and not has_angles:
        raise IdentificationError(f"{name}: twist from angles needs 'angle_in' and "
                                  "'angle_out'; found " + ", ".join(map(str, table.columns)))
    if source == "speeds" and not has_speeds:
        raise IdentificationError(
            f"{name}: the twist needs the speed channels 'speed_in' and 'speed_out' (or the "
            "angles 'angle_in' and 'angle_out'); found " + ", ".join(map(str, table.columns))
            + " — map them in signals.toml")
    if nan_policy not in ("raise", "omit"):
        raise IdentificationError(f"nan_policy must be 'raise' or 'omit', found {nan_policy!r}")
    rate = validate_signal_table(table, required=("torque",), source=name)
    dt = 1.0 / rate
    t = table["time"].to_numpy(dtype=float)
    torque = table["torque"].to_numpy(dtype=float)
    used = ["torque"]
    if has_speeds:
        wd = table["speed_in"].to_numpy(dtype=float) - table["speed_out"].to_numpy(dtype=float)
        used += ["speed_in", "speed_out"]
    if source == "angles":
        ang = table["angle_in"].to_numpy(dtype=float) - table["angle_out"].to_numpy(dtype=float)
        used += ["angle_in", "angle_out"]
    finite = np.ones(t.size, dtype=bool)
    for ch in used:
        finite &= np.isfinite(table[ch].to_numpy(dtype=float))
    bad = true_runs(~finite)
    dropped = [(float(t[a]), float(t[b - 1])) for a, b in bad]
    if bad and nan_policy == "raise":
        a, b = bad[0]
        chans = [ch for ch in used
                 if not np.all(np.isfinite(table[ch].to_numpy(dtype=float)[a:b]))]
        raise IdentificationError(
            f"{name}: NaN run in {', '.join(chans)} from {t[a]:.6g} s to {t[b - 1]:.6g} s "
            f"({b - a} samples; {len(bad)} run(s) in all); pass nan_policy='omit' to split the "
            "record into segments with separate twist offsets")
    good = true_runs(finite)
    good = [(a, b) for a, b in good if b - a >= 10]
    if not good:
        raise IdentificationError(f"{name}: fewer than 10 consecutive finite samples of "
                                  + ", ".join(used))
    parts_t, parts_T, parts_y, parts_yd, parts_seg = [], [], [], [], []
    parts_b, parts_bd = [], []
    w_in = table["speed_in"].to_numpy(dtype=float) if has_speeds else None
    segments = []
    sos = None
    rate_sos = None
    if rate_lowpass is not None and 0 < rate_lowpass < 0.4 * rate:
        rate_sos = butter(4, rate_lowpass, fs=rate, output="sos")
    if lowpass is not None:
        if not 0 < lowpass < 0.5 * rate:
            raise IdentificationError(f"lowpass must lie in (0, {0.5 * rate:g}) Hz (the Nyquist "
                                      f"frequency), found {lowpass}")
        sos = butter(4, lowpass, fs=rate, output="sos")
    for i, (a, b) in enumerate(good):
        tt = t[a:b]
        if has_speeds:
            yd = wd[a:b]
        else:
            yd = np.gradient(ang[a:b], dt)
        tq = torque[a:b]
        if sos is not None and b - a > 27:
            tq = sosfiltfilt(sos, tq)
            yd = sosfiltfilt(sos, yd)
        if source == "angles":
            y = ang[a:b].copy()
            if has_speeds and tt[-1] > tt[0]:
                # align the speed difference with the angles' mean slope: removes the
                # twist-rate bias of a speed-sensor offset or scale mismatch
                bias = (integrate_trapezoid(yd, dt)[-1] - (y[-1] - y[0])) / (tt[-1] - tt[0])
                yd = yd - bias
        else:
            y = integrate_trapezoid(yd, dt)
            assert w_in is not None
            wb = w_in[a:b] - float(np.mean(w_in[a:b]))
            if sos is not None and b - a > 27:
                wb = sosfiltfilt(sos, wb)
            parts_b.append(integrate_trapezoid(wb, dt))
            parts_bd.append(np.asarray(wb, dtype=float))
        if rate_sos is not None and b - a > 27:
            # the twist above comes from the unfiltered rate; only the damper's regressor
            # is smoothed
            yd = sosfiltfilt(rate_sos, yd)
        parts_t.append(tt)
        parts_T.append(np.asarray(tq, dtype=float))
        parts_y.append(y)
        parts_yd.append(np.asarray(yd, dtype=float))
        parts_seg.append(np.full(b - a, i, dtype=np.int64))
        segments.append((float(tt[0]), float(tt[-1])))
    return TwistRecord(time=np.concatenate(parts_t), torque=np.concatenate(parts_T),
                       twist=np.concatenate(parts_y), twist_rate=np.concatenate(parts_yd),
                       segment=np.concatenate(parts_seg), source=source, rate=rate,
                       segments=segments, dropped=dropped,
                       scale_basis=np.concatenate(parts_b) if parts_b else None,
                       scale_rate=np.concatenate(parts_bd) if parts_bd else None)
