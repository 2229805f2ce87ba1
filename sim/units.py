"""Unit conversions at the edges (SI inside: rad/s for speeds)."""

from __future__ import annotations

import math

#: rev/min → rad/s (multiply a speed in rev/min by this)
RPM_TO_RAD_S = 2.0 * math.pi / 60.0
#: rad/s → rev/min (multiply a speed in rad/s by this)
RAD_S_TO_RPM = 60.0 / (2.0 * math.pi)
