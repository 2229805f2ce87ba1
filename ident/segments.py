"""Record segmentation and per-segment initial states for the dynamic (output-error) fit.

Multiple shooting: a long record is cut into segments that are simulated independently from
their own initial state, so that a marginally stable mode (the rigid-body speed when both
torques are inputs, the ratchet memory of an overrun clutch, the accumulated slip of a slip
clutch) or a parameter error cannot make the simulated trajectory run away from the data
over the whole record. Per segment:

* the speeds at the segment start are taken from the measurement, smoothed with a cubic
  Savitzky-Golay filter (a local cubic fit over about 51 ms), which removes most of the
  sensor noise without the curvature bias of a moving average;
* the initial twist is not measured (the speed integral has an unknown offset): it is a
  nuisance parameter, fitted together with the physical parameters; its start value
  inverts the static torque law at the measured (smoothed) torque.

The segments do not overlap and are not tied by continuity constraints (the shared physical
parameters tie them); every sample belongs to exactly one segment.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_filter

from ident.models import candidate
from ident.noise import noise_scale3

#: default segment length, s, of the smooth models. Many periods of a p.t.o. driveline mode
#: (2-7 Hz) and many decay times (1/(ν·ω_n) ≈ 0.5 s at ν = 0.1) fit in one segment, so the
#: fitted initial twist is well determined and initial-state transients are a small share of
#: the residual.
DEFAULT_SEGMENT_S = 5.0
#: default segment length, s, of the models with a contact or clutch threshold. Impacts
#: through a dead band make the trajectory sensitive to its inputs: with 2 N·m of noise on
#: the measured load and 0.02 rad/s on the prescribed speed, a backlash record simulated at
#: the true parameters drifts from the data by ~30 N·m rms over 5 s segments but stays at the
#: noise level (~1 N·m) over 1 s segments (several periods of a 3 Hz mode still fit in one).
THRESHOLD_SEGMENT_S = 1.0


def default_segment_s(model: str) -> float:
    """Default shooting segment length of a candidate model, s: :data:`THRESHOLD_SEGMENT_S`
    for a law that switches (a contact, a clutch), else :data:`DEFAULT_SEGMENT_S`."""
    return THRESHOLD_SEGMENT_S if candidate(model).has_threshold else DEFAULT_SEGMENT_S


@dataclass(frozen=True)
class Segment:
    """One shooting segment: sample rows ``[start, stop)`` of the record."""

    start: int
    stop: int

    @property
    def n(self) -> int:
        """Number of samples."""
        return self.stop - self.start


def split(n_samples: int, rate: float, segment_s: float | None) -> list[Segment]:
    """Cut ``n_samples`` at ``rate`` Hz into near-equal segments of about ``segment_s`` s.

    ``segment_s=None`` uses :data:`DEFAULT_SEGMENT_S`; ``segment_s=0`` or a length at least
    the record's gives one segment (single shooting). A remainder shorter than half a
    segment is spread over the others rather than left as a short last segment.
    """
    if segment_s is None:
        segment_s = DEFAULT_SEGMENT_S
    if segment_s < 0:
        raise ValueError(f"segment_s must be ≥ 0 s, found {segment_s}")
    per = int(round(segment_s * rate))
    if per <= 1 or per >= n_samples:
        return [Segment(0, n_samples)]
    n_seg = max(1, int(round(n_samples / per)))
    edges = np.linspace(0, n_samples, n_seg + 1).round().astype(int)
    return [Segment(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True)]


def smooth(x: np.ndarray, rate: float, window_s: float = 0.051) -> np.ndarray:
    """Cubic Savitzky-Golay smoothing over about ``window_s`` seconds (odd window ≥ 5)."""
    w = max(5, int(round(window_s * rate)) | 1)
    if x.size < w:
        return x.astype(float, copy=True)
    return np.asarray(savgol_filter(x, w, 3, mode="interp"), dtype=float)


def derivative(x: np.ndarray, rate: float, window_s: float = 0.051) -> np.ndarray:
    """Smoothed time derivative (cubic Savitzky-Golay), units of x per second."""
    w = max(5, int(round(window_s * rate)) | 1)
    if x.size < w:
        return np.gradient(x) * rate
    return np.asarray(savgol_filter(x, w, 3, deriv=1, delta=1.0 / rate, mode="interp"),
                      dtype=float)


def noise_level(x: np.ndarray) -> float:
    """Robust estimate of the white-noise standard deviation of a smooth signal.

    Uses the third difference (var = 20·σ² for white noise; a signal band-limited far below
    the sample rate contributes almost nothing) and the median absolute deviation, so that
    impacts and contact kinks do not inflate it. A floor of 1e-6 of the signal's spread (or
    1e-12) keeps noise-free (simulated) records usable.
    """
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size < 8:
        return 1.0
    sigma = noise_scale3(x)
    floor = max(1e-6 * float(np.std(x)), 1e-12)
    return max(sigma, floor)
