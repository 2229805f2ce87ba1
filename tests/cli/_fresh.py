"""A fresh interpreter for the tests of what a ``ptoid`` process imports and does first."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap


def fresh_python(code: str, env: dict[str, str] | None = None, timeout: float = 120.0) -> str:
    """Run ``code`` (dedented) with this interpreter in a new process, ``env`` added to the
    environment; its stripped standard output (the process must succeed)."""
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                         text=True, env={**os.environ, **(env or {})}, timeout=timeout)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()
