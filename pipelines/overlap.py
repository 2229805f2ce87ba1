"""Reading a recording while the fit's modules import.

A fresh ``ptoid fit`` spends about as long importing what the fit needs (lmfit with scipy's
optimize, stats and signal; numba and the compiled laws: about 2 s on 2 cores) as reading a
10-minute recording (about 0.8 s). The two do not depend on each other, but a thread cannot
overlap them: both are Python under the GIL. :func:`read_while_importing` forks a child that
reads the recording and returns the signal table and its ingest report by pickle, while this
process imports :data:`FIT_MODULES` and initialises numba's CPU target.

The fork is used only where :func:`ident._parallel.can_fork` allows it (Linux, no other
threads, not inside a multiprocessing worker, ``PTOID_FORK`` not ``0``; ``PTOID_OVERLAP=0``
turns off this fork alone) and only when the fit's
modules are not imported yet (a first fit in a fresh process: the CLI). A child that fails
for any reason (a bad file, a result that does not pickle, killed) is not trusted with the
error message: the recording is then read again in this process, which raises the error
itself, exactly as without the fork.
"""

from __future__ import annotations

import importlib
import logging
import os
import sys
from collections.abc import Callable
from typing import Any, TypeVar, cast

T = TypeVar("T")

LOG = logging.getLogger("ptoid.overlap")

#: what a fit imports beyond ``pipelines.analyse``: lmfit (scipy.optimize, scipy.stats),
#: the characteristic fit and its laws (numba), the modal analysis of the result
FIT_MODULES: tuple[str, ...] = (
    "ident.fit", "ident.characteristic", "ident.char_start", "ident.eiv", "ident.laws",
    "ident.noise", "ident.slip_segments", "ident.spectral", "sim.frequency", "sim.modal",
    "sim.simulate")


def fit_modules_loaded() -> bool:
    """Whether the fit's heaviest import (lmfit) is already done in this process."""
    return "lmfit" in sys.modules


def import_fit_modules() -> None:
    """Import :data:`FIT_MODULES` (no effect for those already imported) and initialise
    numba's CPU target.

    The target's registries are otherwise filled by the first compiled law that the fit
    loads from numba's on-disk cache (about 0.3 s of a fresh process), after the reading.
    """
    for name in FIT_MODULES:
        importlib.import_module(name)
    try:
        from numba.core.registry import cpu_target

        cpu_target.target_context.refresh()
        cpu_target.typing_context.refresh()
    except Exception:  # noqa: BLE001 (numba's internals moved: the first load does it)
        LOG.debug("numba's CPU target not initialised ahead", exc_info=True)


def read_while_importing(read: Callable[[], T]) -> T:
    """``read()``, run in a forked child while this process imports :data:`FIT_MODULES`.

    Parameters
    ----------
    read : callable
        Reads the recording; its result must pickle (a signal table and its report).

    Returns
    -------
    The result of ``read()``. Where a fork is not used (see the module docstring), ``read``
    runs here, after the imports; where the child fails, ``read`` runs again here, so that
    its error is raised by this process.
    """
    from ident._parallel import can_fork

    if fit_modules_loaded() or not can_fork() or os.environ.get("PTOID_OVERLAP") == "0":
        import_fit_modules()
        return read()
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    recv, send = ctx.Pipe(duplex=False)
    sys.stdout.flush()
    sys.stderr.flush()
    child = ctx.Process(target=_child, args=(read, send), daemon=True)
    child.start()
    send.close()
    got: tuple[bool, Any] = (False, None)  # (read, its result)
    try:
        import_fit_modules()
        try:
            got = recv.recv()
        except (EOFError, OSError):  # the child died without an answer
            got = (False, None)
    finally:
        recv.close()
        child.join()
    ok, value = got
    LOG.debug("read in a forked child (pid %d) while the fit's modules imported: %s",
              child.pid, "ok" if ok else "failed, read again here")
    return cast(T, value) if ok else read()


def _child(read: Callable[[], Any], send: Any) -> None:
    try:
        value = read()
    except BaseException:  # the parent reads again and raises it
        send.send((False, None))
    else:
        try:
            send.send((True, value))
        except Exception:  # does not pickle: the parent reads again
            send.send((False, None))
    finally:
        send.close()
        sys.stdout.flush()
        sys.stderr.flush()
    os._exit(0)
