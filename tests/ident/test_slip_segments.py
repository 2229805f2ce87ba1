"""The slip-plateau finder of :mod:`ident.slip_segments` on torques of known composition."""

from __future__ import annotations

import numpy as np
import pytest

from ident.slip_segments import plateau_level


@pytest.mark.parametrize(("sd", "share", "spread"),
                         [(90.0, 0.008, 2.5), (100.0, 0.006, 2.0), (90.0, 0.01, 2.5),
                          (80.0, 0.008, 2.0)])
def test_a_rare_plateau_is_found_above_a_smooth_random_load(sd, share, spread):
    # a broad random load (mean 460 N·m) that a clutch with a breakaway torque lets reach
    # 680 N·m, and a slip plateau at 630 N·m holding under 1 % of the samples (a breakaway
    # clutch slips rarely and briefly), with 1.4 N·m noise. The median of |T| (≈ 460) is
    # the lower edge of the searched half: it must not look like a density spike (it did,
    # against a baseline padded with zeros, and the slip clutch was taken for linear)
    rng = np.random.default_rng(7)
    n = 40_000
    sigma = 1.4
    bulk = rng.normal(460.0, sd, size=int(n * (1 - share)))
    bulk = bulk[bulk < 680.0]
    plateau = 630.0 + rng.normal(0.0, spread, size=int(n * share))
    torque = rng.permutation(np.concatenate((bulk + rng.normal(0.0, sigma, bulk.size),
                                             plateau)))
    assert abs(plateau_level(torque, sigma) - 630.0) < 2.0 * sigma


def test_the_level_is_symmetric_in_the_sign_of_the_torque():
    rng = np.random.default_rng(8)
    t = np.concatenate((rng.normal(0.0, 200.0, 20_000).clip(-500, 500),
                        500.0 + rng.normal(0.0, 1.0, 500), -500.0 + rng.normal(0.0, 1.0, 500)))
    assert plateau_level(t, 1.0) == pytest.approx(plateau_level(-t, 1.0))
    assert abs(plateau_level(t, 1.0) - 500.0) < 2.0
