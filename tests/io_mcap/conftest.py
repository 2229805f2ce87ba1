"""Shared recordings for the MCAP tests: seeded sample arrays on a 1 kHz clock."""

from __future__ import annotations

import numpy as np
import pytest

#: 2023-11-14T22:13:20Z in ns: a Unix-epoch start, as real loggers write.
T0 = 1_700_000_000_000_000_000


@pytest.fixture
def samples() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time ns, torque N·m, speed rad/s): 3,000 samples at 1 kHz with 1 µs jitter."""
    rng = np.random.default_rng(20240501)
    n = 3000
    t = T0 + np.arange(n, dtype=np.int64) * 1_000_000 + rng.integers(0, 1000, n)
    torque = 400.0 + 50.0 * rng.standard_normal(n)
    speed = 57.0 + rng.standard_normal(n)
    return t, torque, speed
