"""Fatigue damage of shaft torque: S-N (Wöhler) curves, Palmgren-Miner, mean-stress, DEL.

S-N curve
---------
``N(S) = n_knee · (S / s_knee) ** (-k1)`` for ``S >= s_knee``; below the knee the slope is
``k2`` (``None``: same as ``k1``, a single-linear Basquin curve; ``inf``: horizontal, a fatigue
limit at the knee) down to ``s_cutoff``, below which a cycle does no damage (tri-linear).
``quantity`` says whether S is the torque **range** or **amplitude** (N·m); cycles are
converted accordingly (amplitude = range / 2). No default is assumed.

Miner rules (``miner=``)
------------------------
``None`` uses the curve as stated. ``"original"``: cycles below the knee do no damage.
``"elementary"``: the upper branch (``k1``) is extended below the knee, no cut-off.
``"haibach"``: below the knee the slope is ``2·k1 − 1``, no cut-off.
Damage ``D = Σ nᵢ / N(Sᵢ)``.

Mean-stress correction (on ranges S and means Sm, N·m)
-----------------------------------------------------
Goodman ``S / (1 − Sm/Su)``, Gerber ``S / (1 − (Sm/Su)²)``, Smith-Watson-Topper
``sqrt(2·Smax·S)`` with ``Smax = Sm + S/2`` (``Smax <= 0``: no damage). ``Su`` is the
ultimate torque, N·m. ``symmetric=True`` uses ``|Sm|`` (torsion: the sign of the mean torque
does not matter).

Damage-equivalent load
----------------------
``L_eq = (Σ nᵢ Sᵢ^m / n_eq) ** (1/m)`` with torque ranges Sᵢ (N·m), Wöhler exponent m and
equivalent count ``n_eq`` (e.g. the duration in s for a 1 Hz equivalent load).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import pandas as pd

from .matrix import bin_index
from .result import Cycles

MINER_RULES = (None, "original", "elementary", "haibach")
#: what each Miner rule puts below the knee
_RULE = {"original": "no damage below the knee", "elementary": "the slope k1 on, no cut-off",
         "haibach": "the slope 2·k1 − 1, no cut-off"}
MEAN_STRESS = ("goodman", "gerber", "swt")


@dataclass(frozen=True)
class SNCurve:
    """S-N (Wöhler) curve of a shaft in torque (N·m); see the module docstring.

    Parameters
    ----------
    quantity : {"range", "amplitude"}
        Whether S is the torque range or the torque amplitude.
    s_knee : float
        Torque (range or amplitude per ``quantity``) at the knee, N·m.
    n_knee : float
        Cycles to failure at the knee.
    k1 : float
        Slope (Wöhler exponent) above the knee.
    k2 : float or None
        Slope below the knee; None: same as ``k1``; ``inf``: fatigue limit at the knee.
    s_cutoff : float or None
        Below this torque (N·m, same quantity) cycles do no damage.
    name : str
        Label for reports.
    """

    quantity: str
    s_knee: float
    n_knee: float
    k1: float
    k2: float | None = None
    s_cutoff: float | None = None
    name: str = ""

    def __post_init__(self) -> None:
        if self.quantity not in ("range", "amplitude"):
            raise ValueError(
                f"S-N curve quantity must be 'range' or 'amplitude'; got {self.quantity!r}"
            )
        for f in ("s_knee", "n_knee", "k1"):
            v = getattr(self, f)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"S-N curve {f} must be a finite number > 0; got {v!r}")
        if self.k2 is not None and not self.k2 > 0:
            raise ValueError(f"S-N curve k2 must be > 0 (or inf, or omitted); got {self.k2!r}")
        if self.s_cutoff is not None and not 0 <= self.s_cutoff <= self.s_knee:
            raise ValueError(
                f"S-N curve s_cutoff must lie in [0, s_knee={self.s_knee}] N·m; "
                f"got {self.s_cutoff!r}"
            )

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], source: str = "S-N curve") -> SNCurve:
        """Build from a mapping (e.g. the ``[sn_curve]`` table of a TOML file).

        Raises ``ValueError`` naming ``source`` and the offending or unknown key.
        """
        known = {"quantity", "s_knee", "n_knee", "k1", "k2", "s_cutoff", "name"}
        extra = set(d) - known
        if extra:
            raise ValueError(f"{source}: unknown key(s) {sorted(extra)}; expected {sorted(known)}")
        missing = {"quantity", "s_knee", "n_knee", "k1"} - set(d)
        if missing:
            raise ValueError(f"{source}: missing key(s) {sorted(missing)}")
        def num(key: str) -> float | None:
            return None if d.get(key) is None else float(d[key])

        try:
            return cls(quantity=str(d["quantity"]), s_knee=float(d["s_knee"]),
                       n_knee=float(d["n_knee"]), k1=float(d["k1"]), k2=num("k2"),
                       s_cutoff=num("s_cutoff"), name=str(d.get("name", "")))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{source}: {exc}") from None

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python form."""
        return asdict(self)

    def cycles_to_failure(self, s: Any, miner: str | None = None) -> np.ndarray:
        """Cycles to failure N at torque ``s`` (N·m, the curve's ``quantity``); inf = no damage."""
        if miner not in MINER_RULES:
            raise ValueError(f"miner must be one of {MINER_RULES}; got {miner!r}")
        if miner is not None and (self.k2 is not None or self.s_cutoff is not None):
            given = ", ".join(f"{n} = {v:g}" for n, v in (("k2", self.k2),
                                                           ("s_cutoff", self.s_cutoff))
                              if v is not None)
            raise ValueError(
                f"miner = {miner!r} replaces the curve below the knee ({_RULE[miner]}), so "
                f"the curve's {given} would be ignored: remove {given.split(' =')[0]} from "
                "the curve, or omit miner to use the curve as stated")
        s = np.asarray(s, dtype=float)
        k2 = self.k2 if self.k2 is not None else self.k1
        cutoff = self.s_cutoff or 0.0
        if miner == "original":
            k2, cutoff = math.inf, 0.0
        elif miner == "elementary":
            k2, cutoff = self.k1, 0.0
        elif miner == "haibach":
            k2, cutoff = 2.0 * self.k1 - 1.0, 0.0
        ratio = np.where(s > 0, s / self.s_knee, 1.0)
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            upper = self.n_knee * ratio ** (-self.k1)
            lower = np.full_like(s, math.inf) if math.isinf(k2) else self.n_knee * ratio ** (-k2)
        n = np.where(s >= self.s_knee, upper, lower)
        return np.where((s <= 0) | (s < cutoff), math.inf, n)


def mean_stress_correction(
    s_range: Any, s_mean: Any, method: str, ultimate: float | None = None,
    symmetric: bool = False,
) -> np.ndarray:
    """Equivalent zero-mean torque range (N·m) for ranges and means (N·m).

    Parameters
    ----------
    s_range, s_mean : array_like
        Torque ranges and means, N·m.
    method : {"goodman", "gerber", "swt"}
        Correction (see module docstring).
    ultimate : float
        Ultimate torque Su, N·m (Goodman, Gerber).
    symmetric : bool
        Use ``|mean|`` (torsion).
    """
    s = np.asarray(s_range, dtype=float)
    sm = np.asarray(s_mean, dtype=float)
    if symmetric:
        sm = np.abs(sm)
    if method in ("goodman", "gerber"):
        if ultimate is None or not ultimate > 0:
            raise ValueError(f"{method} correction needs the ultimate torque > 0 N·m")
        if bool(np.any(np.abs(sm) >= ultimate)):
            raise ValueError(
                f"a cycle's mean torque reaches the ultimate torque {ultimate:g} N·m: "
                "the static strength is exceeded, a fatigue correction does not apply"
            )
        q = sm / ultimate
        return s / (1.0 - q) if method == "goodman" else s / (1.0 - q * q)
    if method == "swt":
        smax = sm + 0.5 * s
        return np.sqrt(2.0 * np.clip(smax, 0.0, None) * s)
    raise ValueError(f"mean-stress method must be one of {MEAN_STRESS}; got {method!r}")


@dataclass(frozen=True)
class Damage:
    """Palmgren-Miner damage of counted cycles.

    Attributes
    ----------
    total : float
        Damage sum D (failure at D = 1).
    per_cycle : ndarray
        Damage of each cycle record (count included).
    end_index : ndarray
        Sample index at which each cycle is booked (its end turning point).
    end_time : ndarray or None
        The same as time, s.
    curve : SNCurve
    miner : str or None
    mean_stress : str or None
    """

    total: float
    per_cycle: np.ndarray
    end_index: np.ndarray
    end_time: np.ndarray | None
    curve: SNCurve
    miner: str | None = None
    mean_stress: str | None = None

    def accumulated(self) -> pd.DataFrame:
        """Damage accumulated over time: cumulative D at each cycle's end, in time order."""
        order = np.argsort(self.end_index, kind="stable")
        cols: dict[str, Any] = {"index": self.end_index[order]}
        if self.end_time is not None:
            cols["time"] = self.end_time[order]
        cols["damage"] = np.cumsum(self.per_cycle[order])
        return pd.DataFrame(cols)

    def to_dict(self) -> dict[str, Any]:
        """Summary in plain Python."""
        return {"total": self.total, "miner": self.miner, "mean_stress": self.mean_stress,
                "curve": self.curve.to_dict(), "n_cycles": int(self.per_cycle.shape[0])}

    def to_frame(self) -> pd.DataFrame:
        """One row per cycle record: end index (and time), damage."""
        cols: dict[str, Any] = {"end_index": self.end_index}
        if self.end_time is not None:
            cols["end_time"] = self.end_time
        cols["damage"] = self.per_cycle
        return pd.DataFrame(cols)


def miner_damage(
    cycles: Cycles, curve: SNCurve, *, miner: str | None = None,
    mean_stress: str | None = None, ultimate: float | None = None, symmetric: bool = False,
) -> Damage:
    """Palmgren-Miner damage of rainflow cycles of shaft torque.

    Parameters
    ----------
    cycles : Cycles
        Counted cycles (ranges in N·m).
    curve : SNCurve
        The S-N curve; its ``quantity`` decides range or amplitude.
    miner : {None, "original", "elementary", "haibach"}
        Miner rule (None: the curve as stated).
    mean_stress : {None, "goodman", "gerber", "swt"}
        Mean-stress correction applied to the ranges first.
    ultimate : float, optional
        Ultimate torque, N·m (Goodman, Gerber).
    symmetric : bool
        Mean-stress correction on ``|mean|``.
    """
    s = cycles.range
    if mean_stress is not None:
        s = mean_stress_correction(s, cycles.mean, mean_stress, ultimate, symmetric)
    if curve.quantity == "amplitude":
        s = 0.5 * s
    per = cycles.count / curve.cycles_to_failure(s, miner)
    end = np.maximum(cycles.start_index, cycles.end_index)
    end_t = None
    if cycles.start_time is not None and cycles.end_time is not None:
        end_t = np.maximum(cycles.start_time, cycles.end_time)
    return Damage(float(per.sum()), per, end, end_t, curve, miner, mean_stress)


def damage_equivalent_load(
    cycles: Cycles | Any, m: float | Sequence[float], n_eq: float = 1.0, *,
    counts: Any = None, bins: int | None = None,
) -> np.ndarray | float:
    """Damage-equivalent torque range L_eq (N·m) for Wöhler exponent(s) ``m``.

    Parameters
    ----------
    cycles : Cycles or array_like
        Cycles, or torque ranges (N·m) with ``counts``.
    m : float or sequence of float
        Wöhler exponent(s).
    n_eq : float
        Equivalent number of cycles (e.g. duration in s for the 1 Hz DEL).
    counts : array_like, optional
        Counts of the ranges when ``cycles`` is an array.
    bins : int, optional
        Bin the ranges first into ``bins`` right-closed bins from 0 to the largest range and
        use each bin's count-weighted mean range (the OpenFAST/wetb ``eq_load`` convention).

    Returns
    -------
    float or ndarray
        ``(Σ nᵢ Sᵢ^m / n_eq) ** (1/m)``; an array when ``m`` is a sequence.
    """
    if isinstance(cycles, Cycles):
        s, n = cycles.range, cycles.count
    else:
        s = np.asarray(cycles, dtype=float)
        n = np.ones_like(s) if counts is None else np.asarray(counts, dtype=float)
    if not n_eq > 0:
        raise ValueError(f"n_eq must be > 0; got {n_eq}")
    if bins is not None and s.size:
        edges = np.linspace(0.0, float(s.max()), int(bins) + 1)
        idx = bin_index(s, edges, "range")
        nb = np.bincount(idx, weights=n, minlength=int(bins))
        sb = np.bincount(idx, weights=n * s, minlength=int(bins))
        n = nb[nb > 0]
        s = sb[nb > 0] / n
    ms = np.atleast_1d(np.asarray(m, dtype=float))
    out = np.array([(np.sum(n * s**mi) / n_eq) ** (1.0 / mi) for mi in ms])
    return float(out[0]) if np.ndim(m) == 0 else out
