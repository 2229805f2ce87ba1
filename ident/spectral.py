"""Natural frequency and damping from the data: H1 frequency response and output-only peak.

``h1_modal``
    When the machine load torque is measured, the H1 estimate H = S_xy/S_xx (Welch, Hann
    windows) from ``load_torque`` to the shaft ``torque`` is fitted near its peak with the
    frequency response of one mode, ``H(s) = (b0 + b1·s)/(s² + 2ζω_n·s + ω_n²)``, weighted by
    the coherence; this gives ω_n and ζ without the bias of reading the peak of |H|.
``output_only``
    Otherwise, the power spectral density of the twist rate ω_in − ω_out (the shaft torque
    when the speeds are missing) is searched for its largest peak and the damping is taken from
    the half-power bandwidth, ζ ≈ (f₂ − f₁)/(2·f_n). For a mode under broadband force
    excitation the velocity response peaks exactly at ω_n and its half-power band is 2ζω_n
    exactly, while the torque ((k + cs)·y) peaks slightly above ω_n.

Frequencies in Hz, damping ratios dimensionless; the input is the signal table.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import signal
from scipy.optimize import least_squares

from ident.errors import IdentificationError
from ident.signal_table import validate_signal_table


@dataclass
class SpectralEstimate:
    """A data-based modal estimate.

    Attributes
    ----------
    method : str
        ``"H1"`` or ``"output-only"``.
    natural_frequency : float
        Hz.
    damping_ratio : float
        Dimensionless (NaN when the peak is not resolved).
    frequency, response : ndarray
        The estimated FRF (complex, H1) or PSD (real), for plots.
    coherence : ndarray or None
        Coherence of the H1 estimate.
    resolution : float
        Frequency resolution of the spectral estimate, Hz.
    """

    method: str
    natural_frequency: float
    damping_ratio: float
    frequency: np.ndarray
    response: np.ndarray
    coherence: np.ndarray | None
    resolution: float

    def to_dict(self) -> dict[str, float | str]:
        """JSON-ready summary (without the spectra)."""
        return {"method": self.method, "natural_frequency_hz": self.natural_frequency,
                "damping_ratio": self.damping_ratio, "resolution_hz": self.resolution}


def finite_block(df: pd.DataFrame, cols: list[str]) -> tuple[np.ndarray, ...]:
    """The longest run of rows where every column of ``cols`` is finite, one array per
    column (spectra need contiguous samples: NaN runs are not bridged)."""
    arrs = [df[c].to_numpy(dtype=float) for c in cols]
    ok = np.ones(arrs[0].size, dtype=bool)
    for a in arrs:
        ok &= np.isfinite(a)
    # the longest finite run: spectra need contiguous samples (NaN runs are not bridged)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(int), [0]])))
    runs = edges.reshape(-1, 2)
    if runs.size == 0:
        raise IdentificationError(f"no finite samples in {', '.join(cols)}")
    a, b = runs[int(np.argmax(runs[:, 1] - runs[:, 0]))]
    return tuple(x[a:b] for x in arrs)


def _nperseg(n: int, fs: float, resolution: float | None) -> int:
    if resolution is not None:
        return int(min(n, max(64, round(fs / resolution))))
    return int(min(n, max(256, 2 ** int(np.floor(np.log2(max(n // 8, 256)))))))


def h1_modal(table: pd.DataFrame, *, fmin: float = 0.3, fmax: float | None = None,
             resolution: float | None = None) -> SpectralEstimate:
    """Natural frequency and damping of the dominant mode from the H1 estimate.

    Parameters
    ----------
    table : DataFrame
        Signal table with ``load_torque`` and ``torque`` (N·m).
    fmin, fmax : float
        Band searched for the mode, Hz (``fmax`` defaults to a quarter of the sample rate).
    resolution : float, optional
        Spectral resolution, Hz (default: eight averages over the longest finite run).
    """
    fs = validate_signal_table(table, required=("torque", "load_torque"), source="H1")
    x, y = finite_block(table, ["load_torque", "torque"])
    x = x - x.mean()
    y = y - y.mean()
    if np.std(x) == 0:
        raise IdentificationError("load_torque is constant: it does not excite the driveline, "
                                  "so no frequency response can be estimated")
    nps = _nperseg(x.size, fs, resolution)
    f, pxy = signal.csd(x, y, fs=fs, nperseg=nps)
    _, pxx = signal.welch(x, fs=fs, nperseg=nps)
    _, coh = signal.coherence(x, y, fs=fs, nperseg=nps)
    h = pxy / np.where(pxx > 0, pxx, np.inf)
    hi = fs / 4 if fmax is None else fmax
    # only lines the load actually excites: coherence above 0.5
    band = (f >= fmin) & (f <= hi) & (coh > 0.5)
    if np.count_nonzero(band) < 8:
        raise IdentificationError(
            f"too few coherent spectral lines (coherence > 0.5) between {fmin:g} and {hi:g} Hz: "
            "the load torque does not excite the driveline there, or the record is too short")
    fb, hb, cb = f[band], h[band], coh[band]
    ipk = int(np.argmax(np.abs(hb)))
    f0 = float(fb[ipk])
    # half-power bandwidth start for ζ
    half = np.abs(hb) >= np.abs(hb[ipk]) / np.sqrt(2)
    z0 = max(0.01, min(0.5, (np.count_nonzero(half) * (fb[1] - fb[0])) / (2 * f0)))
    sel = (fb > f0 * 0.5) & (fb < f0 * 1.6)
    s = 2j * np.pi * fb[sel]
    hh = hb[sel]
    w = np.sqrt(np.clip(cb[sel], 1e-3, 1.0))

    def resid(p: np.ndarray) -> np.ndarray:
        wn, z, b0r, b1r = p
        model = (b0r + b1r * s) / (s * s + 2 * z * wn * s + wn * wn)
        e = (model - hh) * w
        return np.concatenate([e.real, e.imag])

    wn0 = 2 * np.pi * f0
    # linear start for b0, b1 given ωn, ζ
    den = s * s + 2 * z0 * wn0 * s + wn0 * wn0
    a = np.stack([1 / den, s / den], axis=1)
    bb, *_ = np.linalg.lstsq(np.concatenate([a.real, a.imag]),
                             np.concatenate([hh.real, hh.imag]), rcond=None)
    sol = least_squares(resid, [wn0, z0, float(bb[0]), float(bb[1])],
                        bounds=([0.3 * wn0, 1e-4, -np.inf, -np.inf],
                                [3 * wn0, 0.9, np.inf, np.inf]), x_scale="jac")
    wn, z = float(sol.x[0]), float(sol.x[1])
    if z <= 2e-4 or z >= 0.89:  # at a bound: the damping is not resolved by the data
        z = float("nan")
    return SpectralEstimate("H1", wn / (2 * np.pi), z, f, h, coh, float(f[1] - f[0]))


def output_only(table: pd.DataFrame, *, channel: str = "auto", fmin: float = 0.3,
                fmax: float | None = None, resolution: float | None = None
                ) -> SpectralEstimate:
    """Natural frequency (PSD peak) and half-power damping of ``channel`` without an input.

    Parameters
    ----------
    table : DataFrame
        Signal table.
    channel : str
        Output channel; ``"auto"``: the twist rate ``speed_in − speed_out`` when both speeds
        are present, else ``torque``.
    fmin, fmax : float
        Band searched for the peak, Hz.
    resolution : float, optional
        Spectral resolution, Hz.
    """
    if channel == "auto":
        if {"speed_in", "speed_out"} <= set(table.columns):
            fs = validate_signal_table(table, required=("speed_in", "speed_out"),
                                       source="output-only spectrum")
            a, b = finite_block(table, ["speed_in", "speed_out"])
            y = a - b
            channel = "twist rate"
        else:
            channel = "torque"
    if channel != "twist rate":
        fs = validate_signal_table(table, required=(channel,), source="output-only spectrum")
        (y,) = finite_block(table, [channel])
    y = signal.detrend(y)
    if np.std(y) == 0:
        raise IdentificationError(f"{channel} is constant: nothing to identify")
    nps = _nperseg(y.size, fs, resolution)
    f, p = signal.welch(y, fs=fs, nperseg=nps)
    hi = fs / 4 if fmax is None else fmax
    band = np.flatnonzero((f >= fmin) & (f <= hi))
    if band.size < 8:
        raise IdentificationError(f"too few spectral lines between {fmin:g} and {hi:g} Hz")
    i = int(band[np.argmax(p[band])])
    if i in (band[0], band[-1]):
        raise IdentificationError(
            f"the {channel} spectrum has no interior peak between {fmin:g} and {hi:g} Hz (largest "
            f"at the band edge {f[i]:.3g} Hz): no resonance is excited in the record")
    df = float(f[1] - f[0])
    f0 = float(f[i])
    # a resonance rises above both its flanks (0.5·f0 and 1.6·f0); a falling or flat
    # spectrum does not, whatever its largest line
    flank = [p[int(np.argmin(np.abs(f - r * f0)))] for r in (0.5, 1.6)]
    if p[i] < 3 * max(flank):
        raise IdentificationError(
            f"the {channel} spectrum has no resonance peak between {fmin:g} and {hi:g} Hz (its "
            f"largest line, {f0:.3g} Hz, is not 3× above its flanks): no mode is excited in "
            "the record")
    # half-power start value, then a least-squares fit of the one-mode spectrum in the log
    # domain around the peak (a raw PSD peak is biased by the estimate's own scatter)
    half = p[i] / 2
    lo, up = i, i
    while lo > band[0] and p[lo] > half:
        lo -= 1
    while up < band[-1] and p[up] > half:
        up += 1
    z0 = float(np.clip((f[up] - f[lo]) / (2 * f0), 0.01, 0.5))
    sel = (f > 0.5 * f0) & (f < 1.6 * f0) & (p > 0)
    w = 2 * np.pi * f[sel]
    lp = np.log(p[sel])
    velocity = channel == "twist rate"

    def model(q: np.ndarray) -> np.ndarray:
        wn, z, la = q
        den = (wn * wn - w * w) ** 2 + (2 * z * wn * w) ** 2
        num = w * w if velocity else wn**4 * (1 + (2 * z * w / wn) ** 2)
        return la + np.log(num / den)

    wn0 = 2 * np.pi * f0
    la0 = float(np.mean(lp - model(np.array([wn0, z0, 0.0]))))
    sol = least_squares(lambda q: model(q) - lp, [wn0, z0, la0],
                        bounds=([0.5 * wn0, 1e-4, -np.inf], [1.6 * wn0, 0.9, np.inf]))
    fn = float(sol.x[0] / (2 * np.pi))
    zeta = float(sol.x[1])
    if zeta <= 2e-4 or zeta >= 0.89:
        # at a bound of the fit: the peak's width is not resolved (a line narrower than the
        # resolution, or a non-linear record's response): report no damping, not the bound
        zeta = float("nan")
    return SpectralEstimate("output-only", fn, zeta, f, p, None, df)
