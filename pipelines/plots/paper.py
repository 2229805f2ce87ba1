"""Regenerate the paper's Figs. 5, 8, 11 and 13 as PNG files (``make figures``)."""

from __future__ import annotations

from pathlib import Path

from pipelines.plots.sweep import plot_sweeps
from sim import paper


def crolla_figures(out_dir: str | Path) -> list[Path]:
    """Compute and plot the four figures into ``out_dir``; returns the PNG paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [
        plot_sweeps(paper.fig5(), out / "fig5_overrun_freeplay.png",
                    title="Fig. 5: overrun and free play (Table 1, 540 rev/min)",
                    ylabel="machine speed variation φ' (rad/s)"),
        plot_sweeps(paper.fig8(), out / "fig8_backlash.png",
                    title="Fig. 8: backlash (Table 1, ν = 0.15)",
                    ylabel="machine speed variation φ' (rad/s)"),
    ]
    f11 = paper.fig11()
    paths.append(plot_sweeps(f11, out / "fig11_hooke_speed.png", column="speed_amp_machine",
                             x="speed_rpm", xlabel="p.t.o. shaft speed (rev/min)",
                             ylabel="machine speed variation (rad/s)", logx=False, logy=False,
                             title="Fig. 11: single Hooke's joint, 20°, ν = 0.25"))
    paths.append(plot_sweeps(f11, out / "fig11_hooke_torque.png", column="torque_amp_pto",
                             x="speed_rpm", xlabel="p.t.o. shaft speed (rev/min)",
                             ylabel="shaft torque variation (N·m)", logx=False, logy=False,
                             title="Fig. 11: single Hooke's joint, 20°, ν = 0.25"))
    f13 = paper.fig13()
    frame = f13["front and rear machines"]
    paths.append(plot_sweeps({"front shaft": frame.rename(columns={"torque_amp_front": "t"}),
                              "rear shaft": frame.rename(columns={"torque_amp_rear": "t"})},
                             out / "fig13_front_rear.png", column="t",
                             ylabel="shaft torque variation (N·m)",
                             title="Fig. 13: front and rear machines (three inertias)"))
    paths.append(plot_sweeps(paper.jump_resonance(), out / "jump_resonance.png",
                             column="twist_amp", ylabel="twist amplitude (rad)", logx=False,
                             logy=False, xlabel="disturbing frequency Ω (Hz)",
                             title="Section 6: jump resonance of a hardening spring"))
    return paths
