"""``ptoid fit RECORDING|signals.parquet --signals MAP [--driveline CONFIG] [--model …]``.

Identifies stiffness, damping and the non-linear elements of the driveline from a recording
(ingested through the channel map) or a saved signal table; prints an lmfit-style report and
writes the result as JSON.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sim.errors import ConfigError

if TYPE_CHECKING:
    import lmfit


def register(subparsers: Any) -> None:
    """Add the ``fit`` sub-command."""
    from pipelines.cli._choices import MODELS  # = ident.models.MODELS (a light module)

    p = subparsers.add_parser(
        "fit", help="identify stiffness, damping, backlash, overrun and slip from a recording",
        description="Fit the non-linear driveline model to a recording: every candidate "
        "element set by equation error (twist drift as a spline, gaps split), inertias and "
        "channel skew from the equations of motion, natural frequency with its 95 %% "
        "interval; exit 1 when the fit failed or is unreliable.")
    from pipelines.cli._inputs import add_inputs

    add_inputs(p, what="CAN/MCAP/MF4 recording or signal table")
    p.add_argument("--signals", metavar="MAP",
                   help="channel map (default: RECORDING.signals.toml beside the recording)")
    from pipelines.cli._timezone import add_timezone_option

    add_timezone_option(p)
    p.add_argument("--driveline", metavar="CONFIG", help="TOML or preset with known inertias")
    p.add_argument("--model", default="auto", choices=["auto", *MODELS])
    p.add_argument("--estimator", default="auto", choices=["auto", "characteristic", "dynamic"])
    p.add_argument("--method", default="least_squares", help="lmfit method of the polish")
    p.add_argument("--fix", action="append", default=[], metavar="NAME=VALUE",
                   help="fix a parameter (SI units), e.g. --fix c=40")
    p.add_argument("--bound", action="append", default=[], metavar="NAME=LO:HI",
                   help="bound a parameter, e.g. --bound k=1000:10000")
    p.add_argument("--json", metavar="FILE", help="write the result as JSON ('-' for stdout)")
    p.add_argument("--no-operating-point", action="store_true",
                   help="skip the non-linear sweep at the operating point")
    p.add_argument("--nan", choices=["split", "raise"], default="split",
                   help="gaps (NaN runs): split the record into segments with their own "
                   "twist offsets (default), or stop with an error naming the first one")
    p.add_argument("--no-skew", action="store_true",
                   help="do not estimate and correct the delay of the speed channels "
                   "against the torque")
    p.add_argument("--no-blend", action="store_true",
                   help="use the speed channels as logged, without blending them with their "
                   "sides' equations of motion above the crossover where the equation is "
                   "the more accurate")
    p.add_argument("--drift-knots", default="auto", metavar="SECONDS",
                   help="knot spacing of the twist-drift spline, s (default auto: from the "
                   "speed sensors' error level; 0: offset and linear drift only)")
    p.add_argument("--torque-calibration", type=float, default=None, metavar="PERCENT",
                   help="relative standard uncertainty of the torque transducers' gain, %% "
                   "(default 0.289 = 0.5/sqrt(3): class 0.5, rectangular); added to the "
                   "intervals of k, c, the slip torque and the inertias (not of the natural "
                   "frequency, which does not depend on it)")
    p.add_argument("--torque-zero", type=float, default=0.0, metavar="NM",
                   help="standard uncertainty of the torque transducer's zero offset, N·m "
                   "(default 0: zeroed before the run); added to the intervals of what a "
                   "torque that never reverses cannot separate from it: a one-way slip "
                   "torque, a hardening spring's k")
    from pipelines.cli._budget import add_budget_option

    add_budget_option(p)
    p.set_defaults(func=run)


def _overrides(fix: list[str], bound: list[str]) -> lmfit.Parameters | None:
    if not fix and not bound:  # lmfit is imported while the recording is read
        return None
    import lmfit

    from ident.models import PARAMETERS

    pars = lmfit.Parameters()
    for item, kind in [(f, "fix") for f in fix] + [(b, "bound") for b in bound]:
        name, sep, val = item.partition("=")
        name = name.strip()
        if not sep or name not in PARAMETERS:
            raise ConfigError(f"expected NAME={'VALUE' if kind == 'fix' else 'LO:HI'} with "
                              f"NAME one of {', '.join(PARAMETERS)}, found {item!r}",
                              field=f"--{kind}")
        try:
            if kind == "fix":
                pars.add(name, value=float(val), vary=False)
            else:
                lo, _, hi = val.partition(":")
                lo_v = float(lo) if lo.strip() else -float("inf")
                hi_v = float(hi) if hi.strip() else float("inf")
                if name in pars:
                    pars[name].set(min=lo_v, max=hi_v)
                else:
                    mid = (lo_v + hi_v) / 2 if abs(lo_v) < 1e300 and abs(hi_v) < 1e300 else 1.0
                    pars.add(name, value=mid, min=lo_v, max=hi_v)
        except ValueError:
            raise ConfigError(f"not a number in {item!r}", field=f"--{kind}") from None
    return pars


def _zero(v: float) -> float:
    if not (v >= 0 and v < float("inf")):
        raise ConfigError(f"must be a standard uncertainty ≥ 0 N·m, found {v:g}",
                          field="--torque-zero")
    return v


def _percent(v: float | None) -> float | None:
    """``--torque-calibration`` as a fraction (None: the fit's default; ident.fit is
    imported while the recording is read)."""
    if v is None:
        return None
    if not 0 <= v < 100:
        raise ConfigError(f"must lie in [0, 100) %, found {v:g}", field="--torque-calibration")
    return v / 100.0


def run(args: argparse.Namespace) -> int:
    """Fit and report."""
    from pipelines.cli._scipy_docs import keep_scipy_docstrings

    keep_scipy_docstrings()  # before lmfit imports scipy.stats (0.5 s)
    from pipelines.analyse import analyse
    from pipelines.config import load_config

    driveline = load_config(args.driveline).driveline if args.driveline else None
    tau: float | str | None = "auto"
    if args.drift_knots != "auto":
        try:
            tau = float(args.drift_knots)
        except ValueError:
            raise ConfigError(f"expected auto or seconds, found {args.drift_knots!r}",
                              field="--drift-knots") from None
        if tau < 0:
            raise ConfigError(f"must be ≥ 0 s, found {tau:g}", field="--drift-knots")
        tau = tau or None
    from pipelines.cli._inputs import channel_map, recording_of
    from pipelines.cli._timezone import with_timezone
    from pipelines.recordings.session import Session

    inp = recording_of(args)
    signals = channel_map(inp, args.signals) if isinstance(inp, Session) else args.signals
    signals = with_timezone(str(inp), signals, args.timezone)
    cal = _percent(args.torque_calibration)
    calibration: dict[str, Any] = {} if cal is None else {"torque_calibration": cal}
    an = analyse(inp, signals, driveline=driveline, model=args.model,
                 fatigue=False, raise_fit_errors=True, estimator=args.estimator,
                 params=_overrides(args.fix, args.bound), method=args.method,
                 operating_point=not args.no_operating_point, nan_policy=args.nan,
                 skew=not args.no_skew, blend_speeds=not args.no_blend, drift_tau=tau,
                 torque_zero=_zero(args.torque_zero), **calibration)
    res = an.fit
    assert res is not None
    print(res.report())
    if args.json:
        text = json.dumps(res.to_dict(), indent=1)
        if args.json == "-":
            print(text)
        else:
            Path(args.json).write_text(text)
    # exit 1 for a fit that failed or is unreliable (a bound hit, an interval over 100 %)
    return 0 if res.success and res.reliable else 1
