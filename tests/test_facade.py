"""``import ptoid``: the public facade (issue 10 item 4) — instant, versioned, and every name
is the library's own object."""

from __future__ import annotations

import importlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

HEAVY = ("numpy", "pandas", "scipy", "lmfit", "numba", "cantools", "can", "mcap",
         "matplotlib", "pyarrow", "dask", "distributed", "asammdf")


def test_import_ptoid_is_instant_and_versioned() -> None:
    code = ("import json, sys, ptoid\n"
            f"heavy = {HEAVY!r}\n"
            "print(json.dumps([ptoid.__version__,\n"
            "    sorted({m.split('.')[0] for m in sys.modules} & set(heavy))]))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    ver, loaded = json.loads(proc.stdout.strip().splitlines()[-1])
    assert loaded == []
    from importlib.metadata import version

    assert ver == version("ptoid")
    script = Path(sys.executable).with_name("ptoid")
    if script.exists():
        out = subprocess.run([str(script), "--version"], capture_output=True, text=True,
                             timeout=120, check=False).stdout.strip()
        assert out == f"ptoid {ver}"


def test_every_public_name_is_the_library_object() -> None:
    import ptoid

    for name, (module, attr) in ptoid._NAMES.items():
        assert getattr(ptoid, name) is getattr(importlib.import_module(module), attr), name
    assert set(ptoid.__all__) == {"__version__", *ptoid._NAMES}
    from ptoid import analyse, fit, ingest, rainflow, read_recording, report, simulate

    assert fit.__module__ == "ident.fit" and analyse.__module__ == "pipelines.analyse"
    assert callable(rainflow) and callable(simulate) and callable(report)
    assert callable(ingest) and callable(read_recording)
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        ptoid.nope  # noqa: B018


def test_the_facade_runs_the_job() -> None:
    """The README's quick start: a committed recording through analyse()."""
    from ptoid import analyse

    rec = Path(__file__).resolve().parents[1] / "data" / "synthetic" / "linear.blf"
    an = analyse(rec)
    assert an.fit is not None and an.fit.model == "linear"
    assert an.fatigue is not None and an.fatigue.summary["total_count"] > 0
    truth = json.loads(Path(str(rec) + ".truth.json").read_text())
    k = truth["driveline"]["two_inertia"]["k"]
    assert an.fit.parameters["k"].value == pytest.approx(k, rel=0.01)
