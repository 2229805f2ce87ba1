"""The lumped driveline: a chain of N inertias joined by N-1 shafts (MODEL.md sections 1-5).

Components are described with their own physical values and their speed ratio ``n``
(ω_part = n·ω_ref); the package refers them to the reference shaft (the p.t.o. shaft):
inertia, stiffness and damping scale with n² (eqs. 3-4), angles with 1/n and torques with n.
Series shaft segments combine as 1/k = Σ 1/k_i and 1/c = Σ 1/c_i (eqs. 5-6).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from sim.elements import (
    Backlash,
    Element,
    Form,
    FreePlay,
    Hardening,
    HookesJoint,
    Overrun,
    SlipClutch,
)


@dataclass(frozen=True)
class Inertia:
    """A rotating mass.

    Parameters
    ----------
    name : str
        Name used in result columns (``angle_<name>``, ``speed_<name>``).
    inertia : float
        Own moment of inertia, kg·m².
    ratio : float
        Own speed over the reference shaft speed (n in eqs. 3-4), dimensionless.
    """

    name: str
    inertia: float
    ratio: float = 1.0

    @property
    def referred(self) -> float:
        """Inertia referred to the reference shaft, I·n², kg·m²."""
        return self.inertia * self.ratio**2


@dataclass(frozen=True)
class Segment:
    """One elastic segment of a shaft (a stub shaft, a crankshaft, a telescopic p.t.o. shaft).

    Parameters
    ----------
    k : float
        Own torsional stiffness, N·m/rad.
    c : float
        Own viscous damping, N·m·s/rad.
    ratio : float
        Own speed over the reference shaft speed, dimensionless.
    """

    k: float
    c: float = 0.0
    ratio: float = 1.0

    @property
    def k_referred(self) -> float:
        """Stiffness referred to the reference shaft, k·n², N·m/rad."""
        return self.k * self.ratio**2

    @property
    def c_referred(self) -> float:
        """Damping referred to the reference shaft, c·n², N·m·s/rad."""
        return self.c * self.ratio**2


def series(values: list[float]) -> float:
    """Series combination 1/x = Σ 1/x_i (eqs. 5-6); any zero value gives zero."""
    if any(v == 0.0 for v in values):
        return 0.0
    return 1.0 / sum(1.0 / v for v in values)


@dataclass(frozen=True)
class Shaft:
    """A shaft between two neighbouring inertias, with its non-linear elements.

    Parameters
    ----------
    name : str
        Name used in result columns (``torque_<name>``, ``twist_<name>``...).
    segments : tuple of Segment
        Series segments; their referred stiffness and damping combine by eqs. 5-6.
    elements : tuple of Element
        Non-linear elements in the shaft (at most one of each type; backlash excludes
        free play and overrun).
    form : {"physical", "paper"}
        Torque-law form: the project's physical forms or the paper's literal ones.
    ratio : float
        Speed ratio at which the element values (gaps, slip torques, ratchet pitch) are
        given, dimensionless; ``1`` means on the reference shaft.
    hooke : HookesJoint or None
        A Hooke's joint (or pair) inside the shaft, splitting the segments around a
        massless node.
    """

    name: str
    segments: tuple[Segment, ...]
    elements: tuple[Element, ...] = ()
    form: Form = "physical"
    ratio: float = 1.0
    hooke: HookesJoint | None = None

    # -- referred linear properties -------------------------------------------------------
    @property
    def k(self) -> float:
        """Series stiffness referred to the reference shaft, N·m/rad."""
        return series([s.k_referred for s in self.segments])

    @property
    def c(self) -> float:
        """Series damping referred to the reference shaft, N·m·s/rad (eq. 6)."""
        return series([s.c_referred for s in self.segments])

    def hooke_sides(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """Referred (k, c) of the parts before and after the Hooke's joint."""
        if self.hooke is None:
            raise ValueError(f"shaft {self.name!r} has no Hooke's joint")
        n = len(self.segments)
        split = self.hooke.split if self.hooke.split is not None else max(1, n // 2)
        before, after = self.segments[:split], self.segments[split:]
        return (
            (series([s.k_referred for s in before]), series([s.c_referred for s in before])),
            (series([s.k_referred for s in after]), series([s.c_referred for s in after])),
        )

    # -- elements ---------------------------------------------------------------------------
    def element(self, kind: type) -> Element | None:
        """The element of the given type in this shaft, or ``None``."""
        for e in self.elements:
            if isinstance(e, kind):
                return e
        return None

    @property
    def backlash(self) -> Backlash | None:
        """The backlash element, if any (values as given, not referred)."""
        e = self.element(Backlash)
        return e if isinstance(e, Backlash) else None

    @property
    def freeplay(self) -> FreePlay | None:
        """The free-play element, if any."""
        e = self.element(FreePlay)
        return e if isinstance(e, FreePlay) else None

    @property
    def overrun(self) -> Overrun | None:
        """The overrun clutch, if any."""
        e = self.element(Overrun)
        return e if isinstance(e, Overrun) else None

    @property
    def slip(self) -> SlipClutch | None:
        """The slip clutch, if any."""
        e = self.element(SlipClutch)
        return e if isinstance(e, SlipClutch) else None

    @property
    def hardening(self) -> Hardening | None:
        """The hardening spring, if any."""
        e = self.element(Hardening)
        return e if isinstance(e, Hardening) else None

    @property
    def is_linear(self) -> bool:
        """True when the shaft has no non-linear element and no Hooke's joint."""
        return not self.elements and self.hooke is None

    # -- referral of element values ---------------------------------------------------------
    @property
    def gap_referred(self) -> float:
        """Backlash or free-play gap referred to the reference shaft, rad (γ/n)."""
        e = self.backlash or self.freeplay
        return 0.0 if e is None else e.gap / self.ratio

    @property
    def pitch_referred(self) -> float:
        """Ratchet pitch referred to the reference shaft, rad."""
        e = self.overrun
        return math.inf if e is None else e.pitch / self.ratio

    @property
    def slip_torque_referred(self) -> tuple[float, float]:
        """(slip, breakaway) torque referred to the reference shaft, N·m (T·n)."""
        e = self.slip
        if e is None:
            return (math.inf, math.inf)
        return (e.torque * self.ratio, e.breakaway_torque * self.ratio)

    @property
    def k1_referred(self) -> float:
        """Hardening coefficient referred to the reference shaft, N·m/rad² (k1·n³)."""
        e = self.hardening
        return 0.0 if e is None else e.k1 * self.ratio**3

    def spring_torque(self, y: float | np.ndarray) -> np.ndarray:
        """Static (ẏ = 0, no slip, no ratchet offset) elastic torque at twist y, N·m.

        Parameters
        ----------
        y : float or ndarray
            Twist referred to the reference shaft, rad.
        """
        y = np.asarray(y, dtype=float)
        g = self.gap_referred
        k, k1 = self.k, self.k1_referred
        paper = self.form == "paper"
        if self.backlash is not None and self.overrun is None:
            contact = np.abs(y) > g
            u = y if paper else y - g * np.sign(y)
        elif self.overrun is not None or self.freeplay is not None:
            contact = y > g
            u = y if paper else y - g
        else:
            contact = np.ones_like(y, dtype=bool)
            u = y
        if paper:
            t = (k + k1 * u) * u
        else:
            t = k * u + 0.5 * k1 * u * np.abs(u)
        return np.where(contact, t, 0.0)

    def static_twist(self, torque: float) -> float:
        """Twist that carries a steady torque (static deflection β, eq. 12), rad."""
        from scipy.optimize import brentq

        if torque == 0.0:
            return 0.0
        k = self.k
        if k <= 0:
            raise ValueError(f"shaft {self.name!r}: stiffness must be positive")
        if self.is_linear or (self.hardening is None and self.gap_referred == 0.0):
            return torque / k
        lo, hi = -1.0, 1.0
        f = float(self.spring_torque(hi)) - torque
        while f < 0:
            hi *= 2.0
            f = float(self.spring_torque(hi)) - torque
        g = float(self.spring_torque(lo)) - torque
        while g > 0:
            lo *= 2.0
            g = float(self.spring_torque(lo)) - torque
            if lo < -1e6:
                raise ValueError(
                    f"shaft {self.name!r} cannot carry a steady torque of {torque} N·m "
                    "(an overrun clutch transmits positive torque only)"
                )
        return float(brentq(lambda v: float(self.spring_torque(v)) - torque, lo, hi, xtol=1e-14))

    def tangent_stiffness(self, y: float = 0.0) -> float:
        """Small-signal stiffness in contact at twist y (elements linearised), N·m/rad."""
        k = self.k
        k1 = self.k1_referred
        if k1 == 0.0:
            return k
        g = self.gap_referred
        u = abs(y) - g if (self.backlash or self.freeplay) and self.form != "paper" else abs(y)
        u = max(u, 0.0)
        if self.form == "paper":
            return k + 2.0 * k1 * y
        return k + k1 * u


@dataclass(frozen=True)
class Driveline:
    """A chain of inertias joined by shafts, referred to one reference shaft.

    Parameters
    ----------
    inertias : tuple of Inertia
        N ≥ 2 inertias in chain order.
    shafts : tuple of Shaft
        N - 1 shafts; shaft j joins inertias j and j + 1; its twist is θ_j - θ_{j+1}.
    name : str
        Name of the driveline (a preset name or the file's).
    speed : float
        Mean reference-shaft (p.t.o.) speed, rad/s.
    drive : int
        Index of the driving inertia (the tractor engine), where the drive torque acts.
    measured_shaft : int
        Index of the shaft whose torque and end speeds are the measured channels
        ``torque``, ``speed_in``, ``speed_out``.
    """

    inertias: tuple[Inertia, ...]
    shafts: tuple[Shaft, ...]
    name: str = "driveline"
    speed: float = 540.0 * 2.0 * math.pi / 60.0
    drive: int = 0
    measured_shaft: int = field(default=-1)

    def __post_init__(self) -> None:
        if len(self.inertias) < 2:
            raise ValueError("a driveline needs at least two inertias")
        if len(self.shafts) != len(self.inertias) - 1:
            raise ValueError(
                f"a driveline of {len(self.inertias)} inertias needs "
                f"{len(self.inertias) - 1} shafts, found {len(self.shafts)}"
            )
        if self.measured_shaft < 0:
            object.__setattr__(self, "measured_shaft", len(self.shafts) + self.measured_shaft)

    @property
    def n(self) -> int:
        """Number of inertias."""
        return len(self.inertias)

    @property
    def inertia_vector(self) -> np.ndarray:
        """Referred inertias, kg·m²."""
        return np.array([i.referred for i in self.inertias])

    def shaft_sign(self, j: int) -> float:
        """+1 when positive twist of shaft j means the tractor drives through it, else −1."""
        return 1.0 if self.drive <= j else -1.0

    def matrices(self, operating_twist: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
        """Linear (small-signal) mass, damping and stiffness matrices M, C, K.

        Non-linear elements are linearised in contact: gaps closed, clutches engaged and
        stuck, the hardening spring at its tangent stiffness at ``operating_twist``; a
        Hooke's joint is replaced by its mean (q = 1) series stiffness.

        Parameters
        ----------
        operating_twist : ndarray, optional
            Twist of each shaft at the operating point, rad (default zero).

        Returns
        -------
        M, C, K : ndarray
            N×N matrices in kg·m², N·m·s/rad and N·m/rad.
        """
        n = self.n
        m = np.diag(self.inertia_vector)
        c = np.zeros((n, n))
        k = np.zeros((n, n))
        for j, s in enumerate(self.shafts):
            y0 = 0.0 if operating_twist is None else float(operating_twist[j])
            kj = s.tangent_stiffness(y0)
            cj = s.c
            for mat, v in ((k, kj), (c, cj)):
                mat[j, j] += v
                mat[j + 1, j + 1] += v
                mat[j, j + 1] -= v
                mat[j + 1, j] -= v
        return m, c, k

    def with_shaft(self, j: int, **changes: object) -> Driveline:
        """A copy with shaft j changed (``dataclasses.replace`` on the shaft)."""
        shafts = list(self.shafts)
        shafts[j] = replace(shafts[j], **changes)  # type: ignore[arg-type]
        return replace(self, shafts=tuple(shafts))

    def with_inertia(self, i: int, **changes: object) -> Driveline:
        """A copy with inertia i changed."""
        inertias = list(self.inertias)
        inertias[i] = replace(inertias[i], **changes)  # type: ignore[arg-type]
        return replace(self, inertias=tuple(inertias))


def two_inertia(
    i1: float,
    i2: float,
    k: float,
    c: float = 0.0,
    elements: tuple[Element, ...] = (),
    form: Form = "physical",
    speed: float = 540.0 * 2.0 * math.pi / 60.0,
    hooke: HookesJoint | None = None,
    name: str = "two-inertia",
) -> Driveline:
    """A two-inertia driveline already referred to the reference shaft (Fig. 1).

    Parameters
    ----------
    i1, i2 : float
        Referred tractor and machine inertias, kg·m².
    k : float
        Referred shaft stiffness, N·m/rad.
    c : float
        Referred shaft damping, N·m·s/rad.
    elements : tuple of Element
        Non-linear elements of the shaft.
    form : {"physical", "paper"}
        Torque-law form.
    speed : float
        Mean p.t.o. speed, rad/s.
    hooke : HookesJoint, optional
        A Hooke's joint in the middle of the shaft (the shaft is split in two segments of
        stiffness 2k and damping 2c so that the series values stay k and c).
    name : str
        Driveline name.
    """
    if hooke is None:
        segs: tuple[Segment, ...] = (Segment(k, c),)
    else:
        segs = (Segment(2 * k, 2 * c), Segment(2 * k, 2 * c))
    return Driveline(
        inertias=(Inertia("tractor", i1), Inertia("machine", i2)),
        shafts=(Shaft("pto", segs, tuple(elements), form=form, hooke=hooke),),
        name=name,
        speed=speed,
    )
