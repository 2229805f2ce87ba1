"""ident._parallel: the candidates' map on forked processes or threads, and the fit it
serves: the same numbers whichever way the candidates ran."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest

from ident import _parallel
from ident._parallel import can_fork, parallel_map

REPO = Path(__file__).resolve().parents[2]
LINUX = os.uname().sysname == "Linux" if hasattr(os, "uname") else False


def test_results_in_order_from_a_closure() -> None:
    offset = 1000  # a closure: forked children inherit it, nothing is pickled on the way in

    def f(x: int) -> tuple[int, int]:
        return x * x + offset, os.getpid()

    out = parallel_map(f, list(range(7)), 2)
    assert [v for v, _ in out] == [x * x + offset for x in range(7)]
    pids = sorted({p for _, p in out})
    if can_fork():
        assert os.getpid() not in pids and 1 <= len(pids) <= 2  # two workers, not us
    else:
        assert pids == [os.getpid()]


def test_an_exception_in_a_worker_is_raised() -> None:
    def f(x: int) -> int:
        if x == 3:
            raise ValueError("candidate 3 failed")
        return x

    with pytest.raises(ValueError, match="candidate 3 failed"):
        parallel_map(f, [1, 2, 3, 4], 2)


def test_no_fork_from_a_thread_or_when_switched_off(monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[bool] = []
    t = threading.Thread(target=lambda: seen.append(can_fork()))
    t.start()
    t.join()
    assert seen == [False]  # another thread runs (the main one): threads, not a fork
    monkeypatch.setenv("PTOID_FORK", "0")
    assert not can_fork()
    out = parallel_map(lambda x: (x, os.getpid()), [1, 2, 3], 2)
    assert [p for _, p in out] == [os.getpid()] * 3


def test_single_worker_runs_inline() -> None:
    out = parallel_map(lambda x: os.getpid(), [1, 2], 1)
    assert out == [os.getpid(), os.getpid()]
    assert _parallel._TASK is None


_SAME = """
import json, os, sys
from pathlib import Path
import ident
from ident._parallel import can_fork
from pipelines.recordings.ingest import ingest
rec = Path(sys.argv[1])
table = ingest(rec, Path(str(rec) + ".signals.toml")).table
out = {"can_fork": can_fork()}
for label, flag in (("forked", "1"), ("threaded", "0")):
    os.environ["PTOID_FORK"] = flag
    r = ident.fit(table)
    out[label] = {"model": r.model,
                  "params": {n: repr(p.value) for n, p in r.parameters.items()},
                  "bic": {c["model"]: repr(c.get("bic")) for c in r.candidates}}
print(json.dumps(out))
"""


@pytest.mark.skipif(not LINUX, reason="the fork path is Linux only")
def test_fit_is_the_same_forked_or_threaded() -> None:
    """Every candidate's BIC and the selected fit's parameters agree to the last bit (in a
    fresh interpreter: the test process itself runs other threads and would not fork)."""
    import json
    import subprocess
    import sys

    rec = REPO / "data" / "synthetic" / "backlash.blf"
    proc = subprocess.run([sys.executable, "-c", _SAME, str(rec)], capture_output=True,
                          text=True, timeout=600, check=False, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    d = json.loads(proc.stdout.strip().splitlines()[-1])
    assert d["can_fork"] is True
    assert d["forked"]["model"] == "backlash"
    assert d["forked"] == d["threaded"]
    assert len(d["forked"]["bic"]) == 6


def _can_fork_in_worker() -> bool:
    return can_fork()


def test_no_fork_inside_a_multiprocessing_worker() -> None:
    """A batch/dask/Pool worker already shares out the cores: it maps on threads."""
    import multiprocessing as mp

    with mp.get_context("spawn").Pool(1) as pool:
        assert pool.apply(_can_fork_in_worker) is False
