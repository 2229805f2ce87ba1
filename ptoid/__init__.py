"""ptoid: torsional dynamics of tractor and machine p.t.o. drivelines — the public facade.

One import for the everyday jobs (SI units throughout)::

    from ptoid import simulate, read_recording, ingest, fit, rainflow, analyse, report

* :func:`simulate` — run the non-linear driveline model (:func:`sim.simulate.simulate`);
* :func:`load_config` — a driveline TOML or preset (:func:`pipelines.config.load_config`);
* :func:`read_recording` — the signal table of a recording, through its channel map or the
  sidecar ``RECORDING.signals.toml`` (:func:`pipelines.recordings.ingest.read_signal_table`);
* :func:`ingest` — the same with its ingest report (:func:`pipelines.recordings.ingest.ingest`);
* :func:`fit` — identify stiffness, damping, the non-linear elements, the inertias and the
  natural frequency (:func:`ident.fit.fit`);
* :func:`rainflow` — fatigue cycle counting (:func:`ident.fatigue.rainflow`);
* :func:`analyse` — recording → table → fit → cycles in one call, with the project's
  defaults (:func:`pipelines.analyse.analyse`);
* :func:`report` — the HTML report folder of a recording
  (:func:`pipelines.products.report.make_report`);
* :func:`modal_analysis` — natural frequencies and mode shapes (:func:`sim.modal.modal_analysis`).

The names load their modules on first use, so ``import ptoid`` is instant. The code lives
in the project's three layers, ``sim`` ← ``ident`` ← ``pipelines``.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from pipelines.version import version

__version__ = version()

#: public name → (module, attribute)
_NAMES: dict[str, tuple[str, str]] = {
    "simulate": ("sim.simulate", "simulate"),
    "load_config": ("pipelines.config", "load_config"),
    "read_recording": ("pipelines.recordings.ingest", "read_signal_table"),
    "ingest": ("pipelines.recordings.ingest", "ingest"),
    "fit": ("ident.fit", "fit"),
    "rainflow": ("ident.fatigue", "rainflow"),
    "analyse": ("pipelines.analyse", "analyse"),
    "report": ("pipelines.products.report", "make_report"),
    "modal_analysis": ("sim.modal", "modal_analysis"),
    "FitResult": ("ident.result", "FitResult"),
    "Analysis": ("pipelines.analyse", "Analysis"),
}

__all__ = ["Analysis", "FitResult", "__version__", "analyse", "fit", "ingest", "load_config",
           "modal_analysis", "rainflow", "read_recording", "report", "simulate"]

if TYPE_CHECKING:
    from ident.fatigue import rainflow
    from ident.fit import fit
    from ident.result import FitResult
    from pipelines.analyse import Analysis, analyse
    from pipelines.config import load_config
    from pipelines.products.report import make_report as report
    from pipelines.recordings.ingest import ingest
    from pipelines.recordings.ingest import read_signal_table as read_recording
    from sim.modal import modal_analysis
    from sim.simulate import simulate


def __getattr__(name: str) -> Any:
    try:
        module, attr = _NAMES[name]
    except KeyError:
        raise AttributeError(f"module 'ptoid' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
