"""Jump resonance of the hardening spring (section 6): sweeping up and down differ."""

from __future__ import annotations

import numpy as np

from sim import paper


def test_sweep_up_and_down_jump_at_different_frequencies() -> None:
    f = np.linspace(2.5, 7.0, 46)  # 0.1 Hz steps
    res = paper.jump_resonance(f)
    hard = res[f"hardening k1 = {paper.JUMP_K1:g} N·m/rad²"]
    up = hard[hard.direction == "up"].twist_amp.to_numpy()
    down = hard[hard.direction == "down"].twist_amp.to_numpy()
    lin = res["linear"].twist_amp.to_numpy()
    # the jumps are where the amplitude changes by more than a factor 2.5 between two steps
    # (arrays in ascending frequency): the up sweep falls off the upper branch after i_up,
    # the down sweep climbs onto it at i_down
    i_up = int(np.argmax(up[:-1] / up[1:]))
    i_down = int(np.argmax(down[:-1] / down[1:]))
    assert up[i_up] / up[i_up + 1] > 2.5 and down[i_down] / down[i_down + 1] > 2.5
    f_jump_up, f_jump_down = f[i_up], f[i_down]
    assert f_jump_up - f_jump_down >= 0.5  # a bistable band of at least five steps
    band = slice(i_down + 1, i_up + 1)
    assert np.all(up[band] > 3 * down[band])  # two different steady states in the band
    # outside the band both sweeps find the same steady state (0.5 %: settling residue)
    np.testing.assert_allclose(up[: i_down + 1], down[: i_down + 1], rtol=5e-3)
    np.testing.assert_allclose(up[i_up + 2:], down[i_up + 2:], rtol=5e-3)
    # the hardening spring raises the resonance above the linear one (3.27 Hz)
    assert f_jump_up > 1.5 * f[int(np.argmax(lin))]
