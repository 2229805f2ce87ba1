"""The corpus cases: element set, file format, length and sensor set-up of each recording.

Physical parameters, load and sensor errors are drawn per case from
``numpy.random.default_rng([CORPUS_SEED, index])`` in :mod:`.generate`; this table fixes only
what a test engineer would choose on purpose. Ranges (referred to the p.t.o. shaft, around
the paper's Table 1: I1 = 13.63, I2 = 34.07 kg·m², k = 4098 N·m/rad, c = 40 N·m·s/rad at
540 rev/min): k 2000-8000 N·m/rad, I1 5-20 kg·m², I2 20-50 kg·m², c 20-80 N·m·s/rad.

``model`` is the element set the fitter should select (its names: ``linear``, ``backlash``,
``overrun``, ``freeplay-overrun``, ``slip``, ``hardening``); ``variant`` says how the truth
was made:

* ``"2dof"`` — two inertias;
* ``"3as2"`` — three inertias fitted as two: front machine I0 on a stiff front shaft
  (k01 ≈ 100·k), engine I1, rear machine I2 on the recorded rear shaft k, c. The
  two-inertia truth is I1_eff = I0 + I1, I2, k, c, and f_n is the lower undamped natural
  frequency of the three-inertia linear model (not the two-inertia formula);
* ``"sprag"`` / ``"memory"`` — overrun clutch with pitch p = 0 (sprag: re-engages as soon
  as the relative speed reverses) or p = ∞ (the paper's form, eqs. 18-21: the whole angle
  the machine ran ahead is remembered); free play + overrun always uses the sprag, because
  with p = ∞ the free play is not identifiable from speeds (it enters only with the twist
  offset, see ``ident/characteristic.py``);
* ``"breakaway"`` — slip clutch whose static breakaway torque is 10 % above the slip
  torque.

``machine`` is the machine-side speed sensor: ``tooth`` (60-tooth wheel, one CAN frame per
tooth at the irregular tooth instants), ``tooth500`` (the same wheel, latest value sent at a
fixed 500 Hz), ``isobus`` (ISOBUS rear p.t.o. speed, PGN 0xFE43). ``drive`` is ``governor``
(T_e = T0 − g·(ω1 − ω̄)) or ``constant``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

#: master seed of the corpus (every case seeds its own Generator from [CORPUS_SEED, index])
CORPUS_SEED = 20260609


@dataclass(frozen=True)
class Case:
    name: str
    model: str
    variant: str
    fmt: str              # blf | asc | log | mcap
    duration: float       # s
    eec1_hz: float        # engine speed message rate
    machine: str          # tooth | tooth500 | isobus
    machine_hz: float     # isobus rate (ignored for the tooth wheel)
    torque_hz: float      # torque telemetry rate
    drive: str = "governor"
    gaps: int = 0         # long logger gaps (0.05-2 s)
    bus2: bool = False    # torque telemetry on a second CAN channel

    @property
    def in_model(self) -> bool:
        """The truth lies in the fitter's model family (three inertias do not)."""
        return self.variant != "3as2"

    def to_dict(self) -> dict:
        return asdict(self)


def _c(*a, **kw) -> Case:
    return Case(*a, **kw)


CASES: tuple[Case, ...] = (
    # linear shaft
    _c("linear-01", "linear", "2dof", "blf", 30, 100, "tooth", 0, 1000),
    _c("linear-02", "linear", "2dof", "asc", 20, 200, "isobus", 100, 1000),
    _c("linear-03", "linear", "2dof", "log", 45, 100, "tooth500", 0, 1000, drive="constant"),
    _c("linear-04", "linear", "2dof", "mcap", 30, 100, "isobus", 50, 500),
    _c("linear-05", "linear", "2dof", "blf", 60, 200, "tooth", 0, 1000, bus2=True),
    _c("linear-06", "linear", "2dof", "log", 120, 100, "isobus", 100, 500, gaps=2),
    _c("linear-07-long", "linear", "2dof", "blf", 600, 100, "tooth500", 0, 500, gaps=4),
    _c("linear-08", "linear", "2dof", "asc", 40, 100, "tooth", 0, 1000, drive="constant"),
    # three inertias fitted as two (linear)
    _c("three-as-two-01", "linear", "3as2", "blf", 40, 100, "tooth", 0, 1000),
    _c("three-as-two-02", "linear", "3as2", "asc", 30, 200, "isobus", 100, 1000),
    _c("three-as-two-03", "linear", "3as2", "log", 60, 100, "tooth500", 0, 500),
    _c("three-as-two-04", "linear", "3as2", "mcap", 45, 100, "tooth", 0, 1000),
    # backlash
    _c("backlash-01", "backlash", "2dof", "blf", 30, 100, "tooth", 0, 1000),
    _c("backlash-02", "backlash", "2dof", "asc", 20, 200, "isobus", 100, 1000, bus2=True),
    _c("backlash-03", "backlash", "2dof", "log", 45, 100, "tooth500", 0, 1000),
    _c("backlash-04", "backlash", "2dof", "blf", 60, 100, "isobus", 50, 500),
    _c("backlash-05", "backlash", "2dof", "asc", 75, 100, "tooth", 0, 1000, gaps=2),
    # overrun clutch: sprag (p = 0) and the paper's memory (p = ∞)
    _c("overrun-01", "overrun", "sprag", "log", 30, 100, "tooth", 0, 1000),
    _c("overrun-02", "overrun", "sprag", "blf", 40, 200, "isobus", 100, 1000),
    _c("overrun-03", "overrun", "sprag", "asc", 25, 100, "tooth500", 0, 1000),
    _c("overrun-04", "overrun", "sprag", "mcap", 40, 100, "isobus", 100, 500),
    _c("overrun-05-memory", "overrun", "memory", "blf", 30, 100, "tooth", 0, 1000),
    _c("overrun-06-memory", "overrun", "memory", "log", 45, 100, "isobus", 50, 1000),
    # free play + overrun (sprag)
    _c("freeplay-overrun-01", "freeplay-overrun", "sprag", "asc", 30, 100, "tooth", 0, 1000),
    _c("freeplay-overrun-02", "freeplay-overrun", "sprag", "blf", 45, 200, "isobus", 100,
       1000),
    _c("freeplay-overrun-03", "freeplay-overrun", "sprag", "log", 20, 100, "tooth500", 0,
       1000),
    _c("freeplay-overrun-04", "freeplay-overrun", "sprag", "asc", 45, 100, "tooth", 0, 500),
    # physical slip clutch
    _c("slip-01", "slip", "2dof", "blf", 30, 100, "tooth", 0, 1000),
    _c("slip-02", "slip", "2dof", "log", 45, 100, "isobus", 100, 1000),
    _c("slip-03", "slip", "breakaway", "asc", 40, 200, "tooth500", 0, 1000),
    _c("slip-04", "slip", "2dof", "blf", 60, 100, "isobus", 50, 500, bus2=True),
    # hardening spring
    _c("hardening-01", "hardening", "2dof", "log", 30, 100, "tooth", 0, 1000),
    _c("hardening-02", "hardening", "2dof", "blf", 20, 200, "isobus", 100, 1000),
    _c("hardening-03", "hardening", "2dof", "asc", 45, 100, "tooth500", 0, 1000),
    _c("hardening-04", "hardening", "2dof", "mcap", 30, 100, "tooth", 0, 1000),
    _c("hardening-05", "hardening", "2dof", "blf", 90, 100, "isobus", 100, 500, gaps=2),
)

#: parameters of each element set that the truth varies (besides I1, I2)
MODEL_PARAMETERS: dict[str, tuple[str, ...]] = {
    "linear": ("k", "c"),
    "backlash": ("k", "c", "backlash"),
    "overrun": ("k", "c"),
    "freeplay-overrun": ("k", "c", "freeplay"),
    "slip": ("k", "c", "slip_torque"),
    "hardening": ("k", "c", "k1"),
}


def by_name(name: str) -> Case:
    for c in CASES:
        if c.name == name:
            return c
    raise KeyError(name)
