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


def _record(y, torque, rate, segment=None):
    from ident.twist import TwistRecord

    n = y.size
    t = np.arange(n) / rate
    return TwistRecord(time=t, torque=torque, twist=y, twist_rate=np.gradient(y, t),
                       segment=np.zeros(n, dtype=np.int64) if segment is None else segment,
                       source="speeds", rate=rate)


def test_the_local_jump_sees_a_slip_and_not_the_wander_between_stretches():
    # stuck law T = k·(y − s) + c·ẏ. A true slip (at 5 s) moves the twist by 5 mrad within
    # its 20 ms run while the torque is flat; a torque peak touching the plateau (at 12 s)
    # moves nothing there, but the twist error wanders by 3 mrad over the 6 s after it,
    # which whole stretches' offsets would read as a jump. The local jump of the offset
    # (T − c·ẏ)/k − y is −5 mrad for the first (the twist ran on by the slip) and about 0
    # for the second (a 3 mrad/6 s wander moves at most 0.02 mrad in 40 ms)
    from ident.slip_segments import LOCAL_S, _local_jumps

    rate, k, c = 1000.0, 5000.0, 30.0
    n = 20_000
    t = np.arange(n) / rate
    base = 0.08 + 0.01 * np.sin(2 * np.pi * 0.7 * t)
    slip = np.clip((t - 5.0) / 0.02, 0.0, 1.0) * 0.005   # the accumulated slip s(t)
    wander = np.clip((t - 12.02) / 6.0, 0.0, 1.0) * 0.003
    y = base + slip + wander                    # the measured twist
    torque = k * base + c * np.gradient(base, t)   # the stuck law k·(y − s) + c·(ẏ − ṡ)
    rec = _record(y, torque, rate)
    runs = [(5000, 5020), (12000, 12020), (12030, 12040)]   # the last two: a burst
    got = _local_jumps(rec, runs, k, c, 0.0, 0.0)
    assert got[0] == pytest.approx(-0.005, abs=2e-4)
    assert np.isnan(got[1]) and np.isnan(got[2])        # within LOCAL_S of each other
    got = _local_jumps(rec, runs[:2], k, c, 0.0, 0.0)
    assert abs(got[1]) < 5e-5                           # the wander: 0.02 mrad
    n_loc = int(round(LOCAL_S * rate))
    # a NaN-segment boundary within LOCAL_S of a run: not measurable
    seg = np.zeros(n, dtype=np.int64)
    seg[12020 + n_loc // 2:] = 1
    got = _local_jumps(_record(y, torque, rate, seg), runs[:2], k, c, 0.0, 0.0)
    assert np.isfinite(got[0]) and np.isnan(got[1])
