"""The default hysteresis gate of a counted channel: from its noise floor and resolution.

Rainflow counting of a measured torque counts every reversal, and sensor noise reverses
at almost every sample: a 20 s, 1 kHz record with 2 N·m of noise on 60 load cycles gives
3 600 "cycles". A gate (the hysteresis of the turning-point filter: a reversal counts only
once the signal has come back by more than the gate) removes them, as nCode and pyLife
users set one. Here it is measured from the record, never assumed:

* the noise SD σ from the second and third differences (:func:`ident.noise.noise_scale`,
  :func:`ident.noise.noise_scale3`; robust MADs, the lower of the two: on a record sampled
  slowly for its content the differences carry signal, and the third carry less of it);
* the channel's resolution q, the step of the grid its values sit on
  (:func:`ident.noise.quantisation_step`; 0 for values interpolated onto a time grid).

The gate is ``max(NOISE_GATE_K·σ, 2·q)``: the difference of two noise samples has SD √2·σ,
so a 6·σ gate is 4.2 of its SDs (a noise reversal passes it as a 4.2-SD event, a few in
100 000), while the load cycles of a driveline (tens to hundreds of N·m) are not touched;
2·q removes the flicker of a value between two quantisation steps. The gate never exceeds
:data:`MAX_GATE_SHARE` of the channel's full range (a record too slow for its content would
otherwise read its own cycles as noise); the result says which rule set it.
``hysteresis=0`` counts exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ident.noise import noise_scale, noise_scale3, quantisation_step

#: the gate in noise standard deviations
NOISE_GATE_K = 6.0
#: the gate in quantisation steps
STEP_GATE_K = 2.0
#: the largest gate, as a share of the channel's full range (max − min)
MAX_GATE_SHARE = 0.05


@dataclass(frozen=True)
class Gate:
    """A hysteresis gate and where it came from.

    Attributes
    ----------
    hysteresis : float
        The gate, in the channel's unit (N·m for torque).
    noise_sd : float
        The channel's measured white-noise SD, same unit.
    resolution : float
        The channel's measured quantisation step, same unit (0: none found).
    k : float
        The gate in noise SDs (:data:`NOISE_GATE_K`).
    span : float
        The channel's full range (max − min), same unit; the gate is at most
        :data:`MAX_GATE_SHARE` of it.
    """

    hysteresis: float
    noise_sd: float
    resolution: float
    k: float = NOISE_GATE_K
    span: float = np.inf

    @property
    def rule(self) -> str:
        """Which rule set the gate: ``"noise"``, ``"resolution"``, ``"range"`` or
        ``"none"``."""
        if self.hysteresis == 0.0:
            return "none"
        cand = {"noise": self.k * self.noise_sd, "resolution": STEP_GATE_K * self.resolution}
        if self.hysteresis < max(cand.values()):
            return "range"
        return max(cand, key=lambda n: cand[n])

    def describe(self, unit: str = "N·m") -> str:
        """One line for a console or a report: the gate and how it was measured."""
        if self.hysteresis == 0.0:
            return ("no hysteresis gate: the record shows neither noise nor a quantisation "
                    "step (every reversal is counted)")
        why = {"noise": f"{self.k:g} × the noise SD {self.noise_sd:.3g} {unit} measured from "
                        "the record",
               "resolution": f"{STEP_GATE_K:g} × the resolution {self.resolution:.3g} {unit} "
                             "of the channel",
               "range": f"capped at {100 * MAX_GATE_SHARE:g} % of the channel's range "
                        f"{self.span:.4g} {unit}: {self.k:g} × the noise SD measured "
                        f"({self.noise_sd:.3g} {unit}) would be more, the record is sampled "
                        "too slowly for its content to show its noise floor"}[self.rule]
        return (f"hysteresis gate {self.hysteresis:.3g} {unit} ({why}; reversals smaller "
                "than the gate are sensor noise, not load cycles; hysteresis 0 counts "
                "every reversal)")

    def to_dict(self) -> dict[str, float | str | None]:
        """JSON-ready: ``hysteresis``, ``noise_sd``, ``resolution``, ``k``, ``rule``."""
        return {"hysteresis": self.hysteresis, "noise_sd": self.noise_sd,
                "resolution": self.resolution, "k": self.k,
                "span": self.span if np.isfinite(self.span) else None, "rule": self.rule,
                "definition": f"min(max({self.k:g}·noise SD, {STEP_GATE_K:g}·resolution), "
                              f"{MAX_GATE_SHARE:g}·range)"}


def noise_gate(x: np.ndarray, k: float = NOISE_GATE_K) -> Gate:
    """The default hysteresis gate of a channel (see the module doc), same unit as ``x``.

    Parameters
    ----------
    x : ndarray
        The channel's samples (NaN allowed: they are left out of the estimates; runs of
        finite samples are measured together, the differences across a NaN run dropped).
    k : float
        The gate in noise SDs.
    """
    v = np.asarray(x, dtype=float)
    fin = np.isfinite(v)
    if not fin.any():
        return Gate(0.0, 0.0, 0.0, float(k), 0.0)
    sds = [noise_scale(v), noise_scale3(v)]  # NaN differences are left out
    sd = min(sds)
    q = quantisation_step(v)
    span = float(np.max(v[fin]) - np.min(v[fin]))
    gate = min(max(k * sd, STEP_GATE_K * q), MAX_GATE_SHARE * span)
    return Gate(float(gate), float(sd), float(q), float(k), span)
