"""Tractor-fleet natural-frequency band and the interference (Campbell) diagram.

A machine is driven by many tractors, so its driveline natural frequencies spread over a
band (the paper's section 2: a 2.2 m twin-drum mower, I2 = 34 kg·m², k = 4100 N·m/rad, on
tractors with engine inertias 0.5-2 kg·m² at n_e = 3.52 has f_n = 2.7-4.5 Hz, and
1.9-6.2 Hz when the stiffness also ranges over 2000-8000 N·m/rad).

:func:`fleet_band` evaluates :func:`sim.modal.modal_analysis` on a grid over the tractor's
own engine inertia, its engine/p.t.o. ratio and the referred stiffness of one shaft. The
grid always includes the corners, and for a chain the corners hold the extremes: every
natural frequency rises with any stiffness and falls with any inertia (Rayleigh's
monotonicity theorem for K·φ = ω²·M·φ), so the band of each mode is exact, not sampled.

:func:`campbell` sets the band against excitation orders, each a number of excitation
cycles per revolution of the reference (p.t.o.) shaft: a Hooke's joint at 2, ``n`` blades or
tines on a part turning at ``n_m`` times the p.t.o. at ``n·n_m``, a four-stroke engine of
``z`` cylinders at ``z/2·n_e``. An order line f = order·Ω/2π meets mode i at the p.t.o.
speed Ω = 2π·f_i/order; it lies inside the band (widened by ± margin) over a speed range,
flagged when that range overlaps the operating speeds (a crossing below them is only passed
through while starting up, the paper's conclusion 4).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pandas as pd

from sim.driveline import Driveline
from sim.errors import ConfigError
from sim.modal import TWO_PI, ModalResult, modal_analysis

Range = float | tuple[float, float] | Sequence[float] | None


# -- the band ---------------------------------------------------------------------------------
def _index(names: list[str], key: int | str | None, default: int, what: str) -> int:
    if key is None:
        return default
    if isinstance(key, str):
        if key not in names:
            raise ConfigError(f"unknown {what} {key!r}; the driveline has {names}", field=what)
        return names.index(key)
    if not -len(names) <= key < len(names):
        raise ConfigError(f"{what} index {key} out of range ({len(names)} {what}s)", field=what)
    return key % len(names)


def _values(r: Range, default: float, points: int, field: str, unit: str) -> np.ndarray:
    if r is None:
        return np.array([default])
    if isinstance(r, int | float):
        lo = hi = float(r)
    else:
        vals = [float(v) for v in r]
        if len(vals) == 1:
            lo = hi = vals[0]
        elif len(vals) == 2:
            lo, hi = vals
        else:
            raise ConfigError(f"expected one value or a range [low, high] ({unit}), "
                              f"found {len(vals)} values", field=field)
    if not (lo > 0 and math.isfinite(lo) and math.isfinite(hi)):
        raise ConfigError(f"must be positive and finite ({unit}), found [{lo:g}, {hi:g}]",
                          field=field)
    if hi < lo:
        raise ConfigError(f"range [low, high] must not decrease, found [{lo:g}, {hi:g}]",
                          field=field)
    if hi == lo:
        return np.array([lo])
    return np.linspace(lo, hi, max(points, 2))


def with_stiffness(driveline: Driveline, shaft: int, k: float) -> Driveline:
    """A copy whose shaft ``shaft`` has the referred series stiffness ``k``, N·m/rad.

    All segments are scaled by the same factor, so the series structure (and a Hooke's
    joint's split) is kept; damping is unchanged.
    """
    s = driveline.shafts[shaft]
    factor = k / s.k
    segs = tuple(replace(g, k=g.k * factor) for g in s.segments)
    return driveline.with_shaft(shaft, segments=segs)


@dataclass(frozen=True)
class FleetBand:
    """Natural-frequency band of one machine over a tractor fleet.

    Attributes
    ----------
    low, high : ndarray
        Lowest and highest natural frequency of each mode over the grid, Hz.
    nominal : ModalResult
        Modal analysis of the driveline as given.
    grid : pandas.DataFrame
        One row per grid point: ``engine_inertia`` (own, kg·m²), ``engine_ratio``,
        ``stiffness`` (referred, N·m/rad), ``engine_inertia_referred`` (kg·m²),
        ``f<i>_hz`` and ``nu<i>`` per mode i = 1, 2...
    engine, shaft : str
        Names of the varied inertia and shaft.
    """

    low: np.ndarray
    high: np.ndarray
    nominal: ModalResult
    grid: pd.DataFrame
    engine: str
    shaft: str

    @property
    def n_modes(self) -> int:
        """Number of modes."""
        return int(self.low.size)

    def extreme(self, mode: int, which: str = "low") -> dict[str, float]:
        """Grid parameters at the lowest (``"low"``) or highest frequency of a mode (1-based)."""
        col = self.grid[f"f{mode}_hz"].to_numpy()
        i = int(np.argmin(col) if which == "low" else np.argmax(col))
        return {k: float(self.grid[k].iloc[i])
                for k in ("engine_inertia", "engine_ratio", "stiffness")}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (frequencies in Hz)."""
        return {
            "engine": self.engine,
            "shaft": self.shaft,
            "modes": [
                {"mode": i + 1, "low_hz": float(self.low[i]), "high_hz": float(self.high[i]),
                 "nominal_hz": float(self.nominal.natural_frequencies[i]),
                 "at_low": self.extreme(i + 1, "low"), "at_high": self.extreme(i + 1, "high")}
                for i in range(self.n_modes)
            ],
            "ranges": {k: [float(self.grid[k].min()), float(self.grid[k].max())]
                       for k in ("engine_inertia", "engine_ratio", "stiffness")},
            "grid_points": len(self.grid),
        }

    def to_frame(self) -> pd.DataFrame:
        """The grid (a copy)."""
        return self.grid.copy()


def fleet_band(
    driveline: Driveline,
    *,
    engine_inertia: Range = None,
    engine_ratio: Range = None,
    stiffness: Range = None,
    engine: int | str | None = None,
    shaft: int | str | None = None,
    points: int = 5,
) -> FleetBand:
    """Natural-frequency range of a machine over ranges of tractor parameters.

    Parameters
    ----------
    driveline : Driveline
        The machine with a nominal tractor.
    engine_inertia : float or (low, high), optional
        Own engine inertia I_e of the tractor, kg·m² (default: the driveline's).
    engine_ratio : float or (low, high), optional
        Engine speed over p.t.o. speed n_e, dimensionless (default: the driveline's).
    stiffness : float or (low, high), optional
        Referred series stiffness of ``shaft``, N·m/rad (default: the driveline's).
    engine : int or str, optional
        The tractor's engine inertia (default: the drive inertia).
    shaft : int or str, optional
        The shaft whose stiffness varies (default: the shaft from the engine towards the
        last inertia, i.e. the rear p.t.o. driveline).
    points : int
        Grid points per range, ends included (≥ 2).

    Returns
    -------
    FleetBand
    """
    if not isinstance(points, int) or points < 2:
        raise ConfigError(f"points must be an integer ≥ 2, found {points!r}", field="points")
    inames = [i.name for i in driveline.inertias]
    snames = [s.name for s in driveline.shafts]
    e = _index(inames, engine, driveline.drive, "inertia")
    default_shaft = min(e, len(snames) - 1)
    j = _index(snames, shaft, default_shaft, "shaft")
    eng = driveline.inertias[e]
    ie = _values(engine_inertia, eng.inertia, points, "engine_inertia", "kg·m²")
    ne = _values(engine_ratio, eng.ratio, points, "engine_ratio", "engine / p.t.o. speed")
    ks = _values(stiffness, driveline.shafts[j].k, points, "stiffness", "N·m/rad referred")
    nominal = modal_analysis(driveline)
    nm = nominal.n_modes
    rows: list[list[float]] = []
    for i_e, n_e, k in itertools.product(ie, ne, ks):
        d = with_stiffness(driveline.with_inertia(e, inertia=float(i_e), ratio=float(n_e)),
                           j, float(k))
        r = modal_analysis(d)
        rows.append([i_e, n_e, k, i_e * n_e**2, *r.natural_frequencies, *r.damping_ratios])
    cols = ["engine_inertia", "engine_ratio", "stiffness", "engine_inertia_referred"]
    cols += [f"f{m + 1}_hz" for m in range(nm)] + [f"nu{m + 1}" for m in range(nm)]
    grid = pd.DataFrame(rows, columns=cols)
    f = grid[[f"f{m + 1}_hz" for m in range(nm)]].to_numpy()
    return FleetBand(low=f.min(axis=0), high=f.max(axis=0), nominal=nominal, grid=grid,
                     engine=inames[e], shaft=snames[j])


# -- excitation orders ---------------------------------------------------------------------
@dataclass(frozen=True)
class Order:
    """An excitation order: cycles per revolution of the reference (p.t.o.) shaft.

    Attributes
    ----------
    name : str
        Label, e.g. ``"Hooke's joint 2×"``.
    order : float
        Excitation frequency over p.t.o. rotation frequency, dimensionless.
    kind : str
        ``"hooke"``, ``"blades"``, ``"firing"`` or ``"custom"``.
    """

    name: str
    order: float
    kind: str = "custom"

    def __post_init__(self) -> None:
        if not (self.order > 0 and math.isfinite(self.order)):
            raise ConfigError(f"order must be positive, found {self.order}",
                              field=f"orders ({self.name})")

    def frequency(self, speed: np.ndarray | float) -> np.ndarray:
        """Excitation frequency at p.t.o. speed ``speed`` (rad/s), Hz."""
        return np.asarray(self.order * np.asarray(speed, dtype=float) / TWO_PI)

    def speed_for(self, frequency: np.ndarray | float) -> np.ndarray:
        """P.t.o. speed (rad/s) at which this order excites ``frequency`` (Hz)."""
        return np.asarray(TWO_PI * np.asarray(frequency, dtype=float) / self.order)


def hooke_order() -> Order:
    """A Hooke's joint (single, or a pair not cancelling): twice shaft speed (section 4)."""
    return Order("Hooke's joint 2×", 2.0, "hooke")


def blade_order(n: int, machine_ratio: float) -> Order:
    """``n`` blades or tines per revolution of a part turning at ``machine_ratio``·p.t.o."""
    if not (isinstance(n, int) and n >= 1):
        raise ConfigError(f"number of blades must be a positive integer, found {n!r}",
                          field="orders")
    return Order(f"{n} blades × {machine_ratio:g}", n * machine_ratio, "blades")


def firing_order(cylinders: int, engine_ratio: float, strokes: int = 4) -> Order:
    """Engine firing: ``cylinders/(strokes/2)`` per engine revolution × ``engine_ratio``."""
    if not (isinstance(cylinders, int) and cylinders >= 1) or strokes not in (2, 4):
        raise ConfigError(f"firing needs a positive cylinder count and 2 or 4 strokes, found "
                          f"{cylinders!r} cylinders, {strokes!r} strokes", field="orders")
    per_rev = cylinders / (strokes / 2)
    return Order(f"firing {cylinders} cyl × {engine_ratio:g}", per_rev * engine_ratio, "firing")


def resonance_speeds(modal: ModalResult, order: Order | float = 2.0) -> np.ndarray:
    """P.t.o. speeds (rad/s) at which an order meets each natural frequency: ω_n / order.

    For a Hooke's joint (order 2) this is the paper's resonance at half the natural
    frequency (Fig. 11).
    """
    o = order.order if isinstance(order, Order) else float(order)
    return np.asarray(modal.omega_n / o)


# -- the Campbell diagram --------------------------------------------------------------------
@dataclass(frozen=True)
class Crossing:
    """Where one order line meets one mode's band.

    Attributes
    ----------
    order : str
        Order name.
    order_value : float
        Cycles per p.t.o. revolution.
    mode : int
        Mode number (1-based).
    speed : float
        P.t.o. speed at which the line meets the nominal natural frequency, rad/s.
    speed_low, speed_high : float
        P.t.o. speeds over which the line lies inside the band widened by ± margin, rad/s.
    in_operating_range : bool
        The speed range overlaps the operating speeds.
    below_operating_range : bool
        The speed range lies wholly below the operating speeds (passed only at start-up).
    """

    order: str
    order_value: float
    mode: int
    speed: float
    speed_low: float
    speed_high: float
    in_operating_range: bool
    below_operating_range: bool

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (speeds in rad/s)."""
        return {"order": self.order, "order_value": self.order_value, "mode": self.mode,
                "speed": self.speed, "speed_low": self.speed_low,
                "speed_high": self.speed_high, "in_operating_range": self.in_operating_range,
                "below_operating_range": self.below_operating_range}


@dataclass(frozen=True)
class CampbellResult:
    """Interference diagram: bands against order lines over p.t.o. speed.

    Attributes
    ----------
    band : FleetBand
        The natural-frequency bands.
    orders : tuple of Order
        Excitation orders.
    operating : (float, float)
        Operating p.t.o. speed range, rad/s.
    margin : float
        Relative widening of every band, dimensionless.
    crossings : tuple of Crossing
        Every (order, mode) pair.
    max_speed : float
        Upper end of the diagram, rad/s.
    """

    band: FleetBand
    orders: tuple[Order, ...]
    operating: tuple[float, float]
    margin: float
    crossings: tuple[Crossing, ...]
    max_speed: float

    @property
    def flagged(self) -> tuple[Crossing, ...]:
        """Crossings inside the operating speed range."""
        return tuple(c for c in self.crossings if c.in_operating_range)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (speeds in rad/s, frequencies in Hz)."""
        return {
            "band": self.band.to_dict(),
            "orders": [{"name": o.name, "order": o.order, "kind": o.kind} for o in self.orders],
            "operating": list(self.operating),
            "margin": self.margin,
            "max_speed": self.max_speed,
            "crossings": [c.to_dict() for c in self.crossings],
            "flagged": [c.to_dict() for c in self.flagged],
        }

    def to_frame(self) -> pd.DataFrame:
        """One row per crossing."""
        return pd.DataFrame([c.to_dict() for c in self.crossings])


def campbell(
    band: FleetBand,
    orders: Sequence[Order],
    operating: tuple[float, float] | float,
    *,
    margin: float = 0.1,
    max_speed: float | None = None,
) -> CampbellResult:
    """The interference diagram of a fleet band against excitation orders.

    Parameters
    ----------
    band : FleetBand
        From :func:`fleet_band` (a single driveline gives a band of zero width).
    orders : sequence of Order
        Excitation orders (:func:`hooke_order`, :func:`blade_order`, :func:`firing_order`).
    operating : float or (low, high)
        Operating p.t.o. speed, or range of speeds, rad/s.
    margin : float
        Each band is widened to [low·(1 − margin), high·(1 + margin)] (separation margin,
        dimensionless, 0 ≤ margin < 1).
    max_speed : float, optional
        Upper end of the diagram, rad/s (default 1.25 × the top operating speed).
    """
    if not orders:
        raise ConfigError("no excitation orders given", field="orders")
    if not (0 <= margin < 1):
        raise ConfigError(f"margin must lie in [0, 1), found {margin}", field="margin")
    if isinstance(operating, int | float):
        op = (float(operating), float(operating))
    else:
        op = (float(operating[0]), float(operating[1]))
    if not (op[0] > 0 and op[1] >= op[0] and math.isfinite(op[1])):
        raise ConfigError(f"operating speed range must be positive and increasing, found "
                          f"{op} rad/s", field="operating")
    top = max_speed if max_speed is not None else 1.25 * op[1]
    out: list[Crossing] = []
    for o in orders:
        for m in range(band.n_modes):
            lo = float(o.speed_for(band.low[m] * (1 - margin)))
            hi = float(o.speed_for(band.high[m] * (1 + margin)))
            out.append(Crossing(
                order=o.name, order_value=o.order, mode=m + 1,
                speed=float(o.speed_for(band.nominal.natural_frequencies[m])),
                speed_low=lo, speed_high=hi,
                in_operating_range=hi >= op[0] and lo <= op[1],
                below_operating_range=hi < op[0],
            ))
    return CampbellResult(band=band, orders=tuple(orders), operating=op, margin=margin,
                          crossings=tuple(out), max_speed=float(top))


def parse_orders(text: str, driveline: Driveline, engine: str) -> list[Order]:
    """Excitation orders from a comma-separated text (``ptoid fleet --orders``).

    Items: ``hooke`` (order 2 of the machine shaft), ``blades:N[@RATIO]`` (N per machine
    revolution; default ratio: the machine inertia's), ``firing:Z[@RATIO]`` (Z/2 per engine
    revolution of a four-stroke; default ratio: the ``engine`` inertia's) or a number (an
    order of the reference shaft). Raises :class:`~sim.errors.ConfigError` (field
    ``--orders``) naming the item that does not read.
    """
    names = [i.name for i in driveline.inertias]
    machine_ratio = driveline.inertias[-1].ratio
    engine_ratio = driveline.inertias[names.index(engine)].ratio
    out: list[Order] = []
    for raw in str(text).split(","):
        item = raw.strip().lower()
        if not item:
            continue
        try:
            if item in ("hooke", "hookes", "hooke's"):
                out.append(hooke_order())
                continue
            kind, _, rest = item.partition(":")
            count, _, ratio = rest.partition("@")
            if kind in ("blades", "tines", "blade"):
                out.append(blade_order(int(count), float(ratio) if ratio else machine_ratio))
            elif kind == "firing":
                out.append(firing_order(int(count), float(ratio) if ratio else engine_ratio))
            else:
                out.append(Order(f"order {float(item):g}", float(item)))
        except ValueError:
            raise ConfigError(f"cannot read order {raw.strip()!r}; expected hooke, "
                              "blades:N[@RATIO], firing:Z[@RATIO] or a number",
                              field="--orders") from None
    if not out:
        raise ConfigError("no excitation orders given", field="--orders")
    return out
