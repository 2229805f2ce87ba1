"""ident._parallel: the candidates' map on forked processes or threads, and the fit it
serves: the same numbers whichever way the candidates ran."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import numpy as np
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


@pytest.mark.skipif(not LINUX, reason="the fork path is Linux only")
def test_fit_is_the_same_forked_or_threaded(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every candidate's BIC and the selected fit's parameters agree to the last bit."""
    import ident
    from pipelines.ingest import ingest

    rec = REPO / "data" / "synthetic" / "backlash.blf"
    table = ingest(rec, Path(str(rec) + ".signals.toml")).table
    if not can_fork():
        pytest.skip("this test process runs other threads: the fork path is not taken")
    forked = ident.fit(table)
    monkeypatch.setenv("PTOID_FORK", "0")
    threaded = ident.fit(table)
    assert forked.model == threaded.model == "backlash"
    for name, p in forked.parameters.items():
        q = threaded.parameters[name]
        assert (p.value == q.value) or (np.isnan(p.value) and np.isnan(q.value)), name
    bic_f = {c["model"]: c.get("bic") for c in forked.candidates}
    bic_t = {c["model"]: c.get("bic") for c in threaded.candidates}
    assert bic_f == bic_t and len(bic_f) == 6


def _can_fork_in_worker() -> bool:
    return can_fork()


def test_no_fork_inside_a_multiprocessing_worker() -> None:
    """A batch/dask/Pool worker already shares out the cores: it maps on threads."""
    import multiprocessing as mp

    with mp.get_context("spawn").Pool(1) as pool:
        assert pool.apply(_can_fork_in_worker) is False
