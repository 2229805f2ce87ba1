"""Sensor and bus models of the synthetic recordings.

Every random draw comes from :func:`rng_for` — ``np.random.default_rng`` seeded with the
recording's seed and a stable key (the message or signal name), so the noise of one signal
does not change when another signal, message or rate is changed.

Models
------
sample times
    A message is sent at its nominal rate, ``t_k = k / rate``; each frame is delayed by a
    uniform CAN timing jitter in ``[0, jitter)``; each frame is dropped independently with
    probability ``drop``. Times are whole microseconds (the resolution of ASC and candump).
additive noise
    Gaussian, zero mean, standard deviation in the unit of the sensed quantity (N·m, rad/s
    of the sensed part, rad).
quantisation
    Rounding to the DBC resolution ``scale`` (raw = round((value - offset) / scale)),
    saturating at the signal's range.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "SampleTimes",
    "SensorSpec",
    "add_noise",
    "quantise",
    "rng_for",
    "sample_times",
]

#: Default noise standard deviations, unit of the sensed quantity (see :class:`SensorSpec`).
DEFAULT_NOISE: dict[str, float] = {
    "torque": 2.0,          # N·m, strain-gauge telemetry
    "load_torque": 2.0,     # N·m
    "speed_in": 0.02,       # rad/s (drive side of the measured shaft, referred)
    "speed_out": 0.02,      # rad/s (machine side)
    "angle_in": 2e-4,       # rad (encoder)
    "angle_out": 2e-4,      # rad
    "engine_speed": 0.05,   # rad/s of the engine crankshaft (≈ 0.5 rev/min)
    "pto_speed": 0.02,      # rad/s of the tractor's rear p.t.o. output shaft
}


@dataclass(frozen=True)
class SensorSpec:
    """Sensor and bus settings of a synthetic recording.

    Parameters
    ----------
    telemetry_rate_hz : float
        Rate of the rig telemetry messages (torque, speeds, angles, load torque), Hz.
    engine_rate_hz : float
        Rate of EEC1 (engine speed, SPN 190), Hz.
    pto_rate_hz : float
        Rate of the ISOBUS rear p.t.o. output shaft message (PGN 65091), Hz.
    noise : dict
        Standard deviation of the additive Gaussian noise per sensed quantity, in its unit:
        ``torque``, ``load_torque`` (N·m), ``speed_in``, ``speed_out`` (rad/s referred to the
        p.t.o. shaft), ``angle_in``, ``angle_out`` (rad), ``engine_speed`` (rad/s of the
        engine), ``pto_speed`` (rad/s of the p.t.o. output shaft). Missing keys take
        :data:`DEFAULT_NOISE`.
    noise_scale : float
        Factor on every noise level (0 switches noise off).
    jitter_s : float
        CAN timing jitter: each frame is delayed by U[0, jitter_s), s. Must be below half
        the shortest message period.
    drop : float
        Probability that a frame is lost (independently per frame), 0 ≤ drop < 1.
    quantise : bool
        Round values to the DBC resolution (the CAN encoding always does; this switch acts
        on the signal table of Parquet/CSV recordings).
    background : bool
        Add other bus traffic (J1939 messages that the channel map does not use).
    source_addresses : dict
        J1939 source address per message name, replacing the DBC id's last byte on the bus
        (e.g. ``{"EEC1": 0}``); messages not named keep the DBC's id.
    fine_rate_hz : float
        Output rate of the underlying simulation, Hz; sensor samples are interpolated
        linearly from it.
    block_size : int
        Samples per message of the MCAP block topic ``/rig/telemetry``.
    """

    telemetry_rate_hz: float = 1000.0
    engine_rate_hz: float = 100.0
    pto_rate_hz: float = 100.0
    noise: dict[str, float] = field(default_factory=dict)
    noise_scale: float = 1.0
    jitter_s: float = 100e-6
    drop: float = 0.001
    quantise: bool = True
    background: bool = True
    source_addresses: dict[str, int] = field(default_factory=dict)
    fine_rate_hz: float = 10000.0
    block_size: int = 100

    def __post_init__(self) -> None:
        for name in ("telemetry_rate_hz", "engine_rate_hz", "pto_rate_hz", "fine_rate_hz"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"SensorSpec.{name}: must be a positive rate in Hz, found {v}")
        fastest = max(self.telemetry_rate_hz, self.engine_rate_hz, self.pto_rate_hz)
        if not (0.0 <= self.jitter_s < 0.5 / fastest):
            raise ValueError(f"SensorSpec.jitter_s: must be in [0, {0.5 / fastest:g}) s (half "
                             f"the shortest message period), found {self.jitter_s}")
        if not (0.0 <= self.drop < 1.0):
            raise ValueError(f"SensorSpec.drop: must be in [0, 1), found {self.drop}")
        if not (math.isfinite(self.noise_scale) and self.noise_scale >= 0):
            raise ValueError(f"SensorSpec.noise_scale: must be ≥ 0, found {self.noise_scale}")
        unknown = set(self.noise) - set(DEFAULT_NOISE)
        if unknown:
            raise ValueError(f"SensorSpec.noise: unknown quantities {sorted(unknown)}; known: "
                             f"{', '.join(DEFAULT_NOISE)}")
        if self.block_size < 1:
            raise ValueError(f"SensorSpec.block_size: must be ≥ 1, found {self.block_size}")

    def sigma(self, quantity: str) -> float:
        """Noise standard deviation of a sensed quantity (after ``noise_scale``)."""
        return self.noise_scale * float(self.noise.get(quantity, DEFAULT_NOISE[quantity]))

    def to_dict(self) -> dict[str, object]:
        """The settings, with the effective noise level of every quantity."""
        return {
            "telemetry_rate_hz": self.telemetry_rate_hz,
            "engine_rate_hz": self.engine_rate_hz,
            "pto_rate_hz": self.pto_rate_hz,
            "noise": {q: self.sigma(q) for q in DEFAULT_NOISE},
            "noise_units": {q: ("N·m" if "torque" in q else "rad" if "angle" in q else "rad/s")
                            for q in DEFAULT_NOISE},
            "noise_scale": self.noise_scale,
            "jitter_s": self.jitter_s,
            "drop": self.drop,
            "quantise": self.quantise,
            "background": self.background,
            "source_addresses": dict(self.source_addresses),
            "fine_rate_hz": self.fine_rate_hz,
            "block_size": self.block_size,
        }


def rng_for(seed: int, key: str) -> np.random.Generator:
    """The random generator of one model element: ``default_rng([seed, crc32(key)])``.

    Parameters
    ----------
    seed : int
        The recording's seed (≥ 0).
    key : str
        A stable name (``"jitter:EEC1"``, ``"noise:torque"``...).
    """
    return np.random.default_rng([int(seed), zlib.crc32(key.encode("utf-8"))])


@dataclass(frozen=True)
class SampleTimes:
    """Send times of one periodic message.

    Attributes
    ----------
    nominal_ns : ndarray of int64
        Nominal times of the frames that were kept, ns from the start.
    time_ns : ndarray of int64
        Bus times of those frames (nominal + jitter, whole µs), ns from the start.
    sent : int
        Frames sent before drops.
    index : ndarray of int64
        Number of each kept frame among those sent (0, 1, ...; gaps are drops).
    """

    nominal_ns: np.ndarray
    time_ns: np.ndarray
    sent: int
    index: np.ndarray

    @property
    def dropped(self) -> int:
        """Frames lost."""
        return self.sent - int(self.time_ns.size)


def sample_times(duration: float, rate_hz: float, rng: np.random.Generator, *,
                 jitter_s: float = 0.0, drop: float = 0.0, phase_s: float = 0.0) -> SampleTimes:
    """Send times of a periodic message with timing jitter and dropped frames.

    Parameters
    ----------
    duration : float
        Recording length, s; frames at nominal times in ``[0, duration)``.
    rate_hz : float
        Message rate, Hz.
    rng : numpy.random.Generator
        Source of the jitter and of the drops.
    jitter_s : float
        Each frame is delayed by U[0, jitter_s), s.
    drop : float
        Probability that a frame is lost.
    phase_s : float
        Offset of the first nominal time, s (messages of one ECU are staggered).

    Returns
    -------
    SampleTimes
    """
    n = max(0, int(math.ceil((duration - phase_s) * rate_hz - 1e-9)))
    k = np.arange(n, dtype=np.int64)
    # whole microseconds: k * 1e6 / rate, exact for integer-µs periods
    nominal_us = np.round(phase_s * 1e6 + k * (1e6 / rate_hz)).astype(np.int64)
    jit = rng.uniform(0.0, jitter_s, n) if jitter_s > 0 else np.zeros(n)
    keep = rng.random(n) >= drop if drop > 0 else np.ones(n, dtype=bool)
    time_us = nominal_us + np.floor(jit * 1e6).astype(np.int64)
    return SampleTimes(nominal_us[keep] * 1000, time_us[keep] * 1000, n, k[keep])


def add_noise(values: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """``values`` plus Gaussian noise of standard deviation ``sigma`` (a new array)."""
    v = np.asarray(values, dtype=np.float64)
    if sigma <= 0:
        return v.copy()
    return v + rng.normal(0.0, sigma, v.shape)


def quantise(values: np.ndarray, scale: float, offset: float = 0.0,
             minimum: float | None = None, maximum: float | None = None) -> np.ndarray:
    """Round physical values to a DBC resolution, saturating at the signal's range.

    Parameters
    ----------
    values : ndarray
        Physical values in the signal's unit.
    scale, offset : float
        The DBC scaling: physical = raw·scale + offset.
    minimum, maximum : float, optional
        Range of the signal (physical); values beyond it saturate.

    Returns
    -------
    ndarray
        ``raw·scale + offset`` with ``raw`` the nearest integer.
    """
    raw = np.round((np.asarray(values, dtype=np.float64) - offset) / scale)
    if minimum is not None:
        raw = np.maximum(raw, math.ceil((minimum - offset) / scale - 1e-9))
    if maximum is not None:
        raw = np.minimum(raw, math.floor((maximum - offset) / scale + 1e-9))
    return raw * scale + offset
