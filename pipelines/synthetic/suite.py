"""The identification acceptance suite: 20 seeded synthetic recordings, every element set.

Each case is a Table 1-like two-inertia driveline (referred values) with one element set,
excited by a harmonic load near resonance plus band-limited random load, recorded through the
whole chain (simulate → BLF or MCAP with sensor noise, quantisation, jitter and dropped
frames). Used by ``tests/ident_suite`` and ``benchmarks/bench_suite.py``; the truth is in
each case's ``truth`` dict (names of :mod:`ident.models`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pipelines.synthetic.recording import make_recording
from pipelines.synthetic.writers import write_recording
from sim.config import DrivelineConfig, config_from_dict

I1, I2 = 13.63, 34.07  # kg·m², Table 1 referred
K, C = 4098.0, 40.0


@dataclass(frozen=True)
class SuiteCase:
    """One acceptance case.

    Attributes
    ----------
    name : str
        Case name (also the file stem).
    model : str
        The true element set (a key of :data:`ident.models.MODELS`).
    shaft : dict
        Driveline-TOML shaft entries (elements) besides k and c.
    k, c : float
        Referred stiffness and damping.
    mean, amplitude, rms : float
        Mean torque, harmonic load amplitude and random load RMS, N·m.
    frequency : float
        Harmonic load frequency, Hz.
    fmt : str
        ``"blf"`` or ``"mcap"``.
    truth : dict
        True parameter values to compare with the fit.
    """

    name: str
    model: str
    shaft: dict[str, Any]
    k: float
    c: float
    mean: float
    amplitude: float
    rms: float
    frequency: float
    fmt: str
    truth: dict[str, float] = field(default_factory=dict)


def _fn(k: float) -> float:
    return math.sqrt(k * (I1 + I2) / (I1 * I2)) / (2 * math.pi)


def _case(i: int, name: str, model: str, shaft: dict[str, Any], k: float = K, c: float = C,
          mean: float = 500.0, amplitude: float = 150.0, rms: float = 60.0,
          fr: float = 0.9, truth: dict[str, float] | None = None) -> SuiteCase:
    t = {"k": k, "c": c, **(truth or {})}
    # free play is only observable with absolute angles (the speed-integrated twist leaves
    # its offset free): those cases are MCAP recordings, which carry both angles
    fmt = "mcap" if model == "freeplay-overrun" or i % 2 == 0 else "blf"
    return SuiteCase(f"{i:02d}-{name}", model, shaft, k, c, mean, amplitude, rms,
                     round(fr * _fn(k), 3), fmt, t)


CASES: tuple[SuiteCase, ...] = (
    _case(1, "linear-soft", "linear", {}, k=3000.0),
    _case(2, "linear-table1", "linear", {}),
    _case(3, "linear-stiff", "linear", {}, k=6000.0, c=60.0),
    _case(4, "linear-damped", "linear", {}, c=80.0),
    _case(5, "backlash-10mrad", "backlash", {"backlash": {"gap": 0.01}}, mean=100.0,
          amplitude=250.0, truth={"backlash": 0.01}),
    _case(6, "backlash-20mrad", "backlash", {"backlash": {"gap": 0.02}}, mean=100.0,
          amplitude=250.0, truth={"backlash": 0.02}),
    _case(7, "backlash-30mrad", "backlash", {"backlash": {"gap": 0.03}}, mean=150.0,
          amplitude=300.0, k=5000.0, truth={"backlash": 0.03}),
    _case(8, "backlash-50mrad", "backlash", {"backlash": {"gap": 0.05}}, mean=100.0,
          amplitude=250.0, truth={"backlash": 0.05}),
    _case(9, "overrun-memory", "overrun", {"overrun": {"pitch": "inf"}}, mean=150.0,
          amplitude=250.0),
    _case(10, "overrun-ratchet", "overrun", {"overrun": {"pitch_deg": 15.0}}, mean=150.0,
          amplitude=250.0),
    _case(11, "overrun-sprag", "overrun", {"overrun": {"pitch": 0.0}}, mean=150.0,
          amplitude=250.0, k=5000.0),
    _case(12, "freeplay-20mrad", "freeplay-overrun",
          {"freeplay": {"gap": 0.02}, "overrun": {"pitch": "inf"}}, mean=150.0,
          amplitude=250.0, truth={"freeplay": 0.02}),
    _case(13, "freeplay-50mrad", "freeplay-overrun",
          {"freeplay": {"gap": 0.05}, "overrun": {"pitch": "inf"}}, mean=150.0,
          amplitude=250.0, truth={"freeplay": 0.05}),
    _case(14, "freeplay-sprag", "freeplay-overrun",
          {"freeplay": {"gap": 0.03}, "overrun": {"pitch": 0.0}}, mean=150.0,
          amplitude=250.0, truth={"freeplay": 0.03}),
    _case(15, "slip-500", "slip", {"slip": {"torque": 500.0}}, mean=300.0, amplitude=200.0,
          truth={"slip_torque": 500.0}),
    _case(16, "slip-650", "slip", {"slip": {"torque": 650.0, "breakaway": 750.0}},
          mean=500.0, amplitude=250.0, truth={"slip_torque": 650.0}),
    _case(17, "slip-800", "slip", {"slip": {"torque": 800.0}}, mean=600.0, amplitude=250.0,
          k=5000.0, truth={"slip_torque": 800.0}),
    _case(18, "hardening-50k", "hardening", {"hardening": {"k1": 5e4}}, mean=0.0,
          amplitude=300.0, rms=80.0, truth={"k1": 5e4}),
    _case(19, "hardening-100k", "hardening", {"hardening": {"k1": 1e5}}, mean=0.0,
          amplitude=300.0, rms=80.0, truth={"k1": 1e5}),
    _case(20, "hardening-200k", "hardening", {"hardening": {"k1": 2e5}}, mean=200.0,
          amplitude=300.0, rms=80.0, truth={"k1": 2e5}),
)


def case_config(case: SuiteCase, seed: int) -> DrivelineConfig:
    """The driveline file of a case (referred values, ratio 1) with its excitation."""
    data = {
        "name": case.name, "speed_rpm": 540.0, "drive": "tractor", "measured_shaft": "pto",
        "inertia": [{"name": "tractor", "inertia": I1}, {"name": "machine", "inertia": I2}],
        "shaft": [{"name": "pto", "k": case.k, "c": case.c, **case.shaft}],
        "excitation": [
            {"type": "constant", "role": "drive", "target": "tractor", "torque": case.mean},
            {"type": "harmonic", "role": "load", "target": "machine", "mean": case.mean,
             "amplitude": case.amplitude, "frequency": case.frequency},
            {"type": "random", "role": "load", "target": "machine", "mean": 0.0,
             "rms": case.rms, "f_lo": 0.5, "f_hi": 15.0, "seed": seed},
        ],
    }
    return config_from_dict(data, source=f"suite:{case.name}")


def write_case(case: SuiteCase, folder: str | Path, *, duration: float = 10.0,
               seed: int | None = None) -> Path:
    """Record one case into ``folder`` (with its truth and channel-map sidecars)."""
    s = int(case.name[:2]) if seed is None else seed
    rec = make_recording(case_config(case, s), duration, seed=s, name=case.name)
    out = Path(folder) / f"{case.name}.{case.fmt}"
    write_recording(rec, out)
    return out
