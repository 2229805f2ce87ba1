"""pipelines.overlap: the recording is read in a forked child while the fit's modules import;
a child that fails leaves the reading (and its error) to the parent."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest
from _fresh import fresh_python

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="fork: Linux")


PRELUDE = """
    import os, sys
    import numpy as np
    from pipelines.overlap import read_while_importing, FIT_MODULES
    assert "lmfit" not in sys.modules
    PARENT = os.getpid()
"""


def _run(body: str, env: dict[str, str] | None = None) -> str:
    """``body`` in a fresh interpreter (lmfit not imported yet, as in ``ptoid fit``)."""
    return fresh_python(textwrap.dedent(PRELUDE) + textwrap.dedent(body), env)


def test_read_in_a_child_while_the_fit_modules_import():
    out = _run("""
        def read():
            return os.getpid(), np.arange(2_000_000, dtype=float)
        pid, x = read_while_importing(read)
        assert pid != PARENT, "read in the parent"
        assert x.shape == (2_000_000,) and x[-1] == 1_999_999.0
        assert all(m in sys.modules for m in FIT_MODULES) and "lmfit" in sys.modules
        print("ok")
    """)
    assert out == "ok"


def test_a_failing_child_leaves_the_error_to_the_parent():
    out = _run("""
        from sim.errors import ConfigError
        def read():
            raise ConfigError(f"bad map read by {os.getpid() == PARENT}", field="--signals")
        try:
            read_while_importing(read)
        except ConfigError as exc:
            print(exc)
    """)
    assert "bad map read by True" in out and "--signals" in out


def test_a_result_that_does_not_pickle_is_read_again_here():
    out = _run("""
        def read():
            return (os.getpid(), lambda: 0)
        pid, _ = read_while_importing(read)
        print(pid == PARENT)
    """)
    assert out == "True"


@pytest.mark.parametrize("env", [{"PTOID_OVERLAP": "0"}, {"PTOID_FORK": "0"}])
def test_switched_off_reads_here(env):
    out = _run("""
        pid = read_while_importing(os.getpid)
        print(pid == PARENT, "lmfit" in sys.modules)
    """, env)
    assert out == "True True"


def test_ptoid_fit_says_the_same_with_and_without_the_overlap(tmp_path):
    """End to end: a channel map naming a signal the DBC lacks, and a good fit, give the
    same exit code and output either way (the overlapped child's error is re-raised by the
    parent's own read)."""
    import os
    import shutil
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    rec = tmp_path / "backlash.blf"
    shutil.copy(root / "data" / "synthetic" / "backlash.blf", rec)
    text = (root / "data" / "synthetic" / "backlash.blf.signals.toml").read_text()
    dbc = (root / "data" / "dbc" / "ptoid_synthetic.dbc").as_posix()
    text = text.replace('"../dbc/ptoid_synthetic.dbc"', f'"{dbc}"')
    good = tmp_path / "good.toml"
    good.write_text(text)
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("PtoTorque.ShaftTorque", "PtoTorque.NoSuchSignal"))
    ptoid = str(Path(sys.executable).parent / "ptoid")
    for toml in (bad, good):
        outs = []
        for flag in ("0", "1"):
            p = subprocess.run([ptoid, "fit", str(rec), "--signals", str(toml),
                                "--json", str(tmp_path / f"{toml.stem}{flag}.json")],
                               capture_output=True, text=True, timeout=300,
                               env={**os.environ, "PTOID_OVERLAP": flag})
            outs.append((p.returncode, p.stdout, p.stderr))
        assert outs[0] == outs[1], (toml.name, outs)
    assert outs[0][0] in (0, 1) and "NoSuchSignal" not in outs[0][2]
    rc_bad = subprocess.run([ptoid, "fit", str(rec), "--signals", str(bad)],
                            capture_output=True, text=True, timeout=300)
    assert rc_bad.returncode == 2 and "NoSuchSignal" in rc_bad.stderr
    assert "Traceback" not in rc_bad.stderr
    # the good fit was read by the forked child
    v = subprocess.run([ptoid, "-vv", "fit", str(rec), "--signals", str(good)],
                       capture_output=True, text=True, timeout=300)
    assert "read in a forked child" in v.stderr and ": ok" in v.stderr, v.stderr[-2000:]
    import json

    same = [json.loads((tmp_path / f"good{f}.json").read_text()) for f in "01"]
    for d in same:
        d.pop("timing_s")
    assert same[0] == same[1]
