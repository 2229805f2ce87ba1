"""Names, units and candidate element sets of the identification (MODEL.md section 3).

Every estimator works with lmfit ``Parameters`` named as below, in SI units, referred to the
reference (p.t.o.) shaft, so that results, reports and the driveline TOML speak one language.

A candidate model is an object (:class:`Candidate`), as an lmfit ``Model`` is: it owns its
element parameters with names, units and bounds, how its start values and global (grid)
stage treat it, its identifiability checks of the structure, its compiled law and its
``to_elements()``. The estimators ask the candidate, never its name. :data:`MODELS` maps
the names to the objects; a candidate is added by writing one subclass and listing it there
(a law the compiled kernels do not have also needs its code in :mod:`ident.laws`).

The module imports only the standard library at load: the CLI builds its choices from
:data:`MODELS` at once. numpy, lmfit and :mod:`sim.elements` are imported where a method
needs them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, ClassVar

if TYPE_CHECKING:
    import lmfit
    import numpy as np

    from sim.elements import Element

#: parameter name → (unit, description)
PARAMETERS: dict[str, tuple[str, str]] = {
    "k": ("N·m/rad", "shaft stiffness"),
    "c": ("N·m·s/rad", "shaft damping"),
    "backlash": ("rad", "backlash γ0, half-width of the dead band (total play 2·γ0)"),
    "freeplay": ("rad", "free play before the spring engages"),
    "overrun": ("", "overrun clutch present (1) or not (0)"),
    "slip_torque": ("N·m", "slip torque of the overload clutch"),
    "breakaway_torque": ("N·m", "breakaway torque of the overload clutch"),
    "k1": ("N·m/rad²", "hardening coefficient (tangent stiffness k + k1·|y|)"),
    "torque_offset": ("N·m", "zero offset of the torque transducer (seen where the shaft "
                      "carries no torque: an open backlash, an overrunning clutch)"),
    "I1": ("kg·m²", "referred drive-side (tractor) inertia"),
    "I2": ("kg·m²", "referred machine-side inertia"),
    "twist_offset": ("rad", "static deflection: twist at t = 0 not seen by speed integration"),
    "twist_drift": ("rad/s", "drift of the integrated twist (speed-sensor mismatch)"),
    "twist_scale": ("", "relative scale error of the drive-side speed sensor"),
    "pitch": ("rad", "ratchet tooth pitch of the overrun clutch (0 sprag, inf memory)"),
}


def unit_of(name: str) -> str:
    """Unit of a parameter (empty for dimensionless or unknown names)."""
    return PARAMETERS.get(name, ("", ""))[0]


class Candidate:
    """One candidate element set of the shaft (MODEL.md section 3), in series with k and c.

    Class attributes say what the element set is; the methods are what the estimators
    (:mod:`ident.characteristic`, :mod:`ident.char_start`, :mod:`ident.dynamic`,
    :mod:`ident.output_error`, :mod:`ident.fit`) ask of it.

    Attributes
    ----------
    name : str
        The name users give (``--model``), a key of :data:`MODELS`.
    description : str
        One line for messages and reports.
    element_parameters : tuple of str
        The physical parameters the elements add to ``k`` and ``c`` (SI, referred), each a
        key of :data:`PARAMETERS`; the first is the one a dynamic fit varies with k and c.
    law_code : int
        The torque law's code in the compiled kernels (:mod:`ident.laws`).
    gap : str or None
        The threshold parameter of a dead band (``"backlash"``, ``"freeplay"``): the global
        stage grids it.
    two_sided : bool
        The dead band acts on both flanks (backlash: contact at ±γ0); a one-sided gap is
        the free play before an overrun clutch.
    overrun : bool
        A one-way (overrun) clutch: the shaft carries only positive torque, the clutch has
        a tooth pitch (``pitch``) and an engagement memory.
    slip : bool
        An overload slip clutch (stuck segments with their own twist offsets).
    hardening : bool
        A hardening spring (``k1``).
    simplicity : int
        Rank in the tie rule of the model selection (lower is simpler, preferred on a tie).
    cost : int
        Rough relative cost of a fit: the parallel candidates start costliest first.
    reduces_to : str or None
        The simpler candidate this one becomes with its first element parameter at zero.
    refit_when_worse : bool
        A fit worse than the simpler candidate's is a local minimum: it is refitted from
        that solution (a smooth law that contains the simpler one), the element parameter
        starting at ``nested_start·k``.
    fold_when_zero : bool
        A fit whose element parameter is indistinguishable from zero, and that fits better
        than the simpler candidate's own, becomes that candidate's fit.
    element_kinds : tuple of str
        The kinds of :mod:`sim.elements` the candidate models (the element keys of a
        synthetic recording's truth file, :mod:`pipelines.synthetic.truth`).
    truth_keys : dict
        Where each element parameter's true value sits in a truth file: name →
        (element kind, keys tried in order).
    """

    name: ClassVar[str]
    description: ClassVar[str]
    element_parameters: ClassVar[tuple[str, ...]] = ()
    law_code: ClassVar[int]
    gap: ClassVar[str | None] = None
    two_sided: ClassVar[bool] = False
    overrun: ClassVar[bool] = False
    slip: ClassVar[bool] = False
    hardening: ClassVar[bool] = False
    simplicity: ClassVar[int]
    cost: ClassVar[int] = 0
    reduces_to: ClassVar[str | None] = None
    refit_when_worse: ClassVar[bool] = False
    nested_start: ClassVar[float] = 0.0
    fold_when_zero: ClassVar[bool] = False
    element_kinds: ClassVar[tuple[str, ...]] = ()
    truth_keys: ClassVar[Mapping[str, tuple[str, tuple[str, ...]]]] = {}
    #: element-parameter values of the placeholder elements (set per evaluation)
    placeholders: ClassVar[Mapping[str, float]] = {}

    # ---- what the element set is ----------------------------------------------------------
    @property
    def opens(self) -> bool:
        """Whether the shaft can carry no torque (an open backlash, an overrunning clutch):
        the transducer's zero offset is seen there, the law has a threshold to anneal and
        the engaged share is reported."""
        return self.two_sided or self.overrun

    @property
    def has_threshold(self) -> bool:
        """Whether the law switches (a contact, a clutch): short shooting segments."""
        return self.opens or self.gap is not None or self.slip

    @property
    def plain(self) -> bool:
        """The plain shaft: no element at all."""
        return not (self.element_parameters or self.overrun)

    def __repr__(self) -> str:
        return f"<candidate {self.name!r}: {self.description}>"

    # ---- parameters -----------------------------------------------------------------------
    def add_parameters(self, p: lmfit.Parameters) -> None:
        """Add the element parameters, the torque offset, the clutch flag and pitch to
        ``p`` (after ``k`` and ``c``), with their bounds and start placeholders."""
        self.add_element_parameters(p)
        if self.opens:
            # where the shaft opens the true torque is zero: the transducer's zero offset
            # is seen there, and left out it would bend the law (k, the gap) to carry it
            p.add("torque_offset", value=0.0)
        p.add("overrun", value=1.0 if self.overrun else 0.0, vary=False)
        if self.overrun:
            p.add("pitch", value=math.inf, min=0.0, vary=False)

    def add_element_parameters(self, p: lmfit.Parameters) -> None:
        """Add the element parameters (default: each ≥ 0, starting at 0)."""
        for name in self.element_parameters:
            p.add(name, value=0.0, min=0.0)

    # ---- start values and the global stage ------------------------------------------------
    def loaded(self, torque: np.ndarray, threshold: float) -> np.ndarray:
        """The samples in contact (the spring carries the torque), where the start
        regression of k and c runs: every sample of a law without a threshold."""
        import numpy as np

        if self.two_sided:
            return np.abs(torque) > threshold
        if self.opens:
            return torque > threshold
        return np.ones(torque.size, dtype=bool)

    def grid_gaps(self, gaps: np.ndarray) -> np.ndarray:
        """The gaps the global stage tries: a dead band may also be closed (0)."""
        import numpy as np

        return np.concatenate(([0.0], gaps)) if self.gap is not None else gaps

    def initial_twist(self, u: np.ndarray, torque: np.ndarray,
                      values: Mapping[str, float]) -> np.ndarray:
        """The twist at the measured ``torque`` given the spring's deflection ``u``, rad
        (the static law inverted at the start of each shooting segment)."""
        return u

    # ---- identifiability ------------------------------------------------------------------
    def check_structure(self, torque: np.ndarray, threshold: float, params: lmfit.Parameters,
                        pitch: float) -> dict[str, str]:
        """The element parameters the record cannot identify, each with why (before the
        fit; a speed-integrated twist, ``params`` the model's parameters)."""
        return {}

    def check_memory(self, params: lmfit.Parameters, var_names: list[str], pitch: float,
                     travel: float, resolution: float) -> dict[str, str]:
        """The element parameters the fit could not identify because of the overrun
        clutch's engagement memory (after a fit with a finite ``pitch``, rad): ``travel``
        is how far the engagement moved, rad, ``resolution`` the smallest move the record
        resolves, rad."""
        return {}

    # ---- the law and the driveline --------------------------------------------------------
    def to_elements(self, values: Mapping[str, float], pitch: float | None = None
                    ) -> tuple[Element, ...]:
        """The :mod:`sim.elements` of fitted ``values`` (SI, referred); ``pitch`` of the
        overrun clutch, rad (``None``: the clutch's default, the paper's memory)."""
        return ()

    def placeholder_elements(self, pitch: float | None = None) -> tuple[Element, ...]:
        """The elements with placeholder values (the output-error kernel sets them per
        evaluation)."""
        return self.to_elements(self.placeholders, pitch)


class Linear(Candidate):
    """The plain shaft: linear spring and damper."""

    name = "linear"
    description = "linear spring and damper"
    law_code = 0
    simplicity = 0


class BacklashShaft(Candidate):
    """A shaft with backlash: a dead band of half-width γ0 on both flanks."""

    name = "backlash"
    description = "backlash (a dead band on both flanks)"
    element_parameters = ("backlash",)
    law_code = 1
    gap = "backlash"
    two_sided = True
    simplicity = 3
    cost = 1
    placeholders = {"backlash": 0.01}
    element_kinds = ("backlash",)
    truth_keys = {"backlash": ("backlash", ("gap_referred", "gap"))}

    def initial_twist(self, u: np.ndarray, torque: np.ndarray,
                      values: Mapping[str, float]) -> np.ndarray:
        import numpy as np

        return np.where(np.abs(torque) > 0, u + values["backlash"] * np.sign(torque), 0.0)

    def check_structure(self, torque: np.ndarray, threshold: float, params: lmfit.Parameters,
                        pitch: float) -> dict[str, str]:
        import numpy as np

        npos = int(np.count_nonzero(torque > threshold))
        nneg = int(np.count_nonzero(torque < -threshold))
        if min(npos, nneg) >= max(20, torque.size // 1000):
            return {}
        return {"backlash": (
            "unidentifiable: the torque never reverses, so the dead band is never crossed "
            f"({npos} samples above +{threshold:.3g} N·m, {nneg} below −{threshold:.3g} "
            "N·m); backlash and twist_offset are not separable")}

    def to_elements(self, values: Mapping[str, float], pitch: float | None = None
                    ) -> tuple[Element, ...]:
        from sim.elements import Backlash

        return (Backlash(float(values["backlash"])),)


class OverrunShaft(Candidate):
    """A shaft behind an overrun (one-way) clutch."""

    name = "overrun"
    description = "overrun clutch"
    law_code = 2
    overrun = True
    simplicity = 1
    cost = 5
    element_kinds = ("overrun",)

    def initial_twist(self, u: np.ndarray, torque: np.ndarray,
                      values: Mapping[str, float]) -> np.ndarray:
        import numpy as np

        return np.where(torque > 0, u, 0.0)

    def to_elements(self, values: Mapping[str, float], pitch: float | None = None
                    ) -> tuple[Element, ...]:
        from sim.elements import Overrun

        return (Overrun() if pitch is None else Overrun(pitch),)


class FreeplayOverrun(Candidate):
    """Free play in series with an overrun clutch (the paper's p.t.o. shaft)."""

    name = "freeplay-overrun"
    description = "free play and an overrun clutch"
    element_parameters = ("freeplay",)
    law_code = 3
    gap = "freeplay"
    overrun = True
    simplicity = 4
    cost = 3
    reduces_to = "overrun"
    fold_when_zero = True
    placeholders = {"freeplay": 0.01}
    element_kinds = ("freeplay", "overrun")
    truth_keys = {"freeplay": ("freeplay", ("gap_referred", "gap"))}

    def initial_twist(self, u: np.ndarray, torque: np.ndarray,
                      values: Mapping[str, float]) -> np.ndarray:
        import numpy as np

        return np.where(torque > 0, u + values["freeplay"], 0.0)

    def check_structure(self, torque: np.ndarray, threshold: float, params: lmfit.Parameters,
                        pitch: float) -> dict[str, str]:
        if not (params["twist_offset"].vary and params["freeplay"].vary and pitch != 0.0):
            return {}
        return {"freeplay": (
            "unidentifiable: with a speed-integrated twist and an overrun clutch of pitch "
            f"{pitch:g} rad the free play and the twist offset enter only as twist_offset − "
            "freeplay; record the angles or fix twist_offset (the static deflection) to "
            "separate them (a sprag, pitch 0, separates them by its resets); the engagement "
            "twist of the integrated twist is in extra['engagement_twist']")}

    def check_memory(self, params: lmfit.Parameters, var_names: list[str], pitch: float,
                     travel: float, resolution: float) -> dict[str, str]:
        # a sprag separates the free play from the offset by its resets: it needs one
        if not (pitch == 0.0 and params["twist_offset"].vary and "freeplay" in var_names
                and travel <= resolution):
            return {}
        return {"freeplay": (
            "unidentifiable: the sprag never re-engaged after an overrun in this record "
            "(the engagement did not move), so with a speed-integrated twist the free "
            "play and the twist offset enter only as twist_offset − freeplay; record the "
            "angles or fix twist_offset")}

    def to_elements(self, values: Mapping[str, float], pitch: float | None = None
                    ) -> tuple[Element, ...]:
        from sim.elements import FreePlay, Overrun

        return (FreePlay(float(values["freeplay"])),
                Overrun() if pitch is None else Overrun(pitch))


class Slip(Candidate):
    """A shaft with an overload slip clutch (stick-slip at the slip torque)."""

    name = "slip"
    description = "overload slip clutch"
    element_parameters = ("slip_torque",)
    law_code = 4
    slip = True
    simplicity = 5
    cost = 4
    placeholders = {"slip_torque": 1e6}
    element_kinds = ("slip",)
    truth_keys = {"slip_torque": ("slip", ("torque_referred", "torque")),
                  "breakaway_torque": ("slip", ("breakaway_referred", "breakaway"))}

    def add_element_parameters(self, p: lmfit.Parameters) -> None:
        # the breakaway torque is tied to the slip torque unless the record shows it
        p.add("slip_torque", value=1.0, min=0.0)
        p.add("breakaway_torque", value=1.0, min=0.0, vary=False)

    def initial_twist(self, u: np.ndarray, torque: np.ndarray,
                      values: Mapping[str, float]) -> np.ndarray:
        import numpy as np

        ts = values["slip_torque"] / values["k"]
        return np.clip(u, -ts, ts)

    def to_elements(self, values: Mapping[str, float], pitch: float | None = None
                    ) -> tuple[Element, ...]:
        from sim.elements import SlipClutch

        ts = float(values["slip_torque"])
        tb = values.get("breakaway_torque")
        return (SlipClutch(ts, None if tb is None else max(float(tb), ts)),)


class HardeningSpring(Candidate):
    """A hardening spring: tangent stiffness k + k1·|y|.

    Softening is not in the model set, so k1 ≥ 0: on linear data k1 sits at its bound and
    the linear model wins by BIC.
    """

    name = "hardening"
    description = "hardening spring"
    element_parameters = ("k1",)
    law_code = 5
    hardening = True
    simplicity = 2
    cost = 2
    reduces_to = "linear"
    refit_when_worse = True
    nested_start = 1e-3
    placeholders = {"k1": 1.0}
    element_kinds = ("hardening",)
    truth_keys = {"k1": ("hardening", ("k1_referred", "k1"))}

    def to_elements(self, values: Mapping[str, float], pitch: float | None = None
                    ) -> tuple[Element, ...]:
        from sim.elements import Hardening

        return (Hardening(float(values["k1"])),)


#: the candidate models (element sets) by name, in the order ``model="auto"`` fits them
MODELS: dict[str, Candidate] = {m.name: m for m in (
    Linear(), BacklashShaft(), OverrunShaft(), FreeplayOverrun(), Slip(), HardeningSpring())}


def candidate(model: str | Candidate) -> Candidate:
    """The candidate of a name (or the candidate itself).

    Raises
    ------
    KeyError
        An unknown name; the message lists the known ones.
    """
    if isinstance(model, Candidate):
        return model
    try:
        return MODELS[model]
    except KeyError:
        raise KeyError(f"unknown model {model!r}; expected one of {', '.join(MODELS)}") from None


def candidate_for(kinds: Iterable[str]) -> Candidate:
    """The candidate that models a set of simulator element kinds (a truth file's element
    keys): the one that covers most of them, on a tie the more complex; :data:`MODELS`'s
    plain shaft when none does. Kinds no candidate models are ignored (see
    :data:`MODELLED_KINDS`)."""
    have = set(kinds)
    fits = [m for m in MODELS.values() if set(m.element_kinds) <= have]
    return max(fits, key=lambda m: (len(m.element_kinds), m.simplicity))


#: every simulator element kind some candidate models
MODELLED_KINDS: frozenset[str] = frozenset(k for m in MODELS.values() for k in m.element_kinds)
