"""pipelines.overlap: the recording is read in a forked child while the fit's modules import;
a child that fails leaves the reading (and its error) to the parent."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="fork: Linux")


def _run(body: str, env: dict[str, str] | None = None) -> str:
    """``body`` in a fresh interpreter (lmfit not imported yet, as in ``ptoid fit``)."""
    import os

    code = textwrap.dedent("""
        import os, sys
        import numpy as np
        from pipelines.overlap import read_while_importing, FIT_MODULES
        assert "lmfit" not in sys.modules
        PARENT = os.getpid()
    """) + textwrap.dedent(body)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, **(env or {})}, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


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
