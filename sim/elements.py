"""Shaft elements: the non-linear torque laws of MODEL.md section 3 and the Hooke's joint.

All values are referred to the reference shaft (see :mod:`sim.driveline`) once a
:class:`~sim.driveline.Shaft` has been built; the ``ratio`` of a shaft says at which speed
ratio the element values below were given, and :meth:`Shaft.referred` converts them.

Two forms exist for every element (``form`` on the shaft):

``"physical"`` (default)
    The physically consistent forms adopted by the project: gaps engage without a torque
    jump, contacts never pull (Modelica ``ElastoBacklash`` rule), the slip clutch
    accumulates slip, the hardening spring is symmetric.
``"paper"``
    Crolla (1978)'s literal forms (eqs. 18-28), needed to reproduce the paper's figures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

Form = Literal["physical", "paper"]


@dataclass(frozen=True)
class Backlash:
    """Symmetric dead band (eqs. 26-27, Fig. 7).

    Parameters
    ----------
    gap : float
        Half-width γ0 of the dead band, rad (total play is ``2 * gap``).
    """

    gap: float

    @property
    def total_play(self) -> float:
        """Total play 2·γ0, rad."""
        return 2.0 * self.gap


@dataclass(frozen=True)
class FreePlay:
    """One-sided free play before the spring engages (eqs. 22-23; used with an overrun clutch).

    Parameters
    ----------
    gap : float
        Angle γ0 the drive side turns before the spring engages, rad.
    """

    gap: float


@dataclass(frozen=True)
class Overrun:
    """One-way (overrun) clutch in series with the shaft spring (eqs. 18-21, Figs. 2-3).

    Parameters
    ----------
    pitch : float
        Ratchet tooth pitch p, rad. ``math.inf`` (default) is the paper's literal form, which
        remembers the whole angle the machine ran ahead; ``0`` is a sprag/roller freewheel that
        re-engages as soon as the relative speed reverses; a finite ``p`` is a pawl ratchet
        that re-engages at the next tooth.
    """

    pitch: float = math.inf


@dataclass(frozen=True)
class SlipClutch:
    """Overload slip (friction) clutch in series with the shaft spring (eqs. 24-25, Fig. 6).

    Parameters
    ----------
    torque : float
        Slip torque T_s, N·m (dynamic friction torque while slipping).
    breakaway : float or None
        Static breakaway torque, N·m, at least ``torque``; ``None`` means equal to ``torque``.
    """

    torque: float
    breakaway: float | None = None

    @property
    def breakaway_torque(self) -> float:
        """Torque at which a sticking clutch starts to slip, N·m."""
        return self.torque if self.breakaway is None else self.breakaway


@dataclass(frozen=True)
class Hardening:
    """Hardening spring (eq. 28).

    Parameters
    ----------
    k1 : float
        Stiffness growth, N·m/rad². Physical form: tangent stiffness ``k + k1*|y|``,
        i.e. ``T = k*y + k1*y*|y|/2``; paper form: ``T = (k + k1*y)*y``.
    """

    k1: float


Arrangement = Literal["single", "in-phase", "out-of-phase"]


@dataclass(frozen=True)
class HookesJoint:
    """A Hooke's (universal) joint, or a pair of them, inside a shaft (MODEL.md section 4).

    The joint (or pair) maps the input angle to the output angle through
    ``tan(θ_out - φ) = R·tan(θ_in - φ)`` with ``R = cos δ1`` (single),
    ``R = cos δ1 / cos δ2`` (pair, intermediate-shaft yokes in phase) or
    ``R = cos δ1·cos δ2`` (pair, yokes 90° out of phase). The joint is massless and
    lossless: ``T_in = q·T_out`` with ``q = dθ_out/dθ_in``.

    Parameters
    ----------
    angle : float
        Bend angle δ1 of the (first) joint, rad.
    arrangement : {"single", "in-phase", "out-of-phase"}
        Single joint or pair and the phasing of the intermediate-shaft yokes.
    angle2 : float
        Bend angle δ2 of the second joint of a pair, rad (ignored for a single joint).
    phase : float
        Angle of the input yoke at θ_in = 0, rad.
    split : int
        Number of the shaft's segments that lie before the joint (the rest lie after it);
        ``None`` means half of them (one before and one after for a two-segment shaft).
    """

    angle: float
    arrangement: Arrangement = "single"
    angle2: float = 0.0
    phase: float = 0.0
    split: int | None = None

    @property
    def ratio_parameter(self) -> float:
        """The kinematic parameter R of ``tan θ_out = R·tan θ_in``."""
        c1 = math.cos(self.angle)
        if self.arrangement == "single":
            return c1
        c2 = math.cos(self.angle2)
        if self.arrangement == "in-phase":
            return c1 / c2
        return c1 * c2

    def output_angle(self, theta_in: float) -> float:
        """Exact output angle (continuous, unwrapped) for an input angle, rad."""
        r = self.ratio_parameter
        a = theta_in - self.phase
        s, c = math.sin(a), math.cos(a)
        return theta_in + math.atan2((r - 1.0) * s * c, c * c + r * s * s)

    def speed_ratio(self, theta_in: float) -> float:
        """Instantaneous speed ratio q = ω_out/ω_in at an input angle."""
        r = self.ratio_parameter
        a = theta_in - self.phase
        s, c = math.sin(a), math.cos(a)
        return r / (c * c + r * r * s * s)


Element = Backlash | FreePlay | Overrun | SlipClutch | Hardening
