"""Layout of the compiled kernel's shaft parameter rows: the element flags and the columns.

Kept apart from :mod:`sim.kernel` (which compiles with numba) so that encoding and checking
a driveline (:func:`sim.model.compile_model`, run by every configuration load) does not
import numba: ``ptoid modal`` answers without it.
"""

from __future__ import annotations

# flags of a shaft (column 0 of the shaft parameter array)
F_BACKLASH = 1
F_FREEPLAY = 2
F_OVERRUN = 4
F_SLIP = 8
F_HARD = 16
F_HOOKE = 32
F_PAPER = 64
# shaft parameter columns
P_FLAGS, P_K, P_C, P_GAP, P_PITCH, P_TS, P_TB, P_K1 = 0, 1, 2, 3, 4, 5, 6, 7
P_R, P_PHASE, P_KA, P_CA, P_KB, P_CB = 8, 9, 10, 11, 12, 13
N_PARAM = 14
#: the pitch of an overrun clutch without re-engagement memory (p = ∞) in the rows
INF_PITCH = 1e300
