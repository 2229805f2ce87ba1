"""Where the jobs run: one ``concurrent.futures.Executor`` for every back end.

- ``local`` (default): a :class:`~concurrent.futures.ProcessPoolExecutor` (``spawn`` start
  method) whose initializer warms each worker (:func:`~pipelines.products.batch.job.warm_worker`);
- ``inline`` (``workers=0``): in this process, one job at a time (debugging);
- ``dask``: ``distributed.Client(address).get_executor()`` on a running cluster
  (``--scheduler tcp://host:8786``) or on a ``LocalCluster`` this process starts
  (``--dask-local N``); every worker, including one that joins later, is warmed by a worker
  plugin.

The batch submits :func:`~pipelines.products.batch.job.run_job` and waits with
:func:`concurrent.futures.as_completed`, whatever the back end.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
from collections.abc import Callable, Iterator
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any

from pipelines.products.batch.files import BatchError
from pipelines.products.batch.job import warm_worker

DASK_MISSING = ("the Dask back end needs dask.distributed, which is not installed: "
                "pip install 'ptoid[dask]' (or pip install 'dask[distributed]')")

#: thread-pool sizes set to 1 in local worker processes (unless already set)
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
               "NUMBA_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")


class InlineExecutor(Executor):
    """Runs each submitted call at once in this process (``--workers 0``)."""

    def __init__(self, initializer: Callable[..., Any] | None = None,
                 initargs: tuple[Any, ...] = ()) -> None:
        self._init = (initializer, initargs)
        self._started = False

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        if not self._started and self._init[0] is not None:
            self._started = True
            self._init[0](*self._init[1])
        f: Future[Any] = Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - delivered through the future
            f.set_exception(exc)
        return f


@dataclass
class Backend:
    """An open executor and what is known about its workers."""

    executor: Executor
    kind: str
    workers: int
    description: str
    warm: list[dict[str, Any]] = field(default_factory=list)


def _watch_parent(parent: int, every_s: float = 0.5) -> None:
    """End this worker process when the batch that started it is gone (``kill -9`` of the
    main process leaves its pool's workers running otherwise): a daemon thread that polls
    the parent's pid."""
    import threading
    import time

    def watch() -> None:
        while True:
            time.sleep(every_s)
            if os.getppid() != parent:
                os._exit(3)

    threading.Thread(target=watch, name="ptoid-parent-watch", daemon=True).start()


def _warm_init(args: tuple[Any, ...], parent: int | None = None) -> None:
    if parent is not None:
        _watch_parent(parent)
    warm_worker(*args)


class _WarmPlugin:
    """Dask worker plugin: warm the worker process when it starts (and when registered)."""

    name = "ptoid-warm"

    def __init__(self, args: tuple[Any, ...]) -> None:
        self.args = args

    def setup(self, worker: Any) -> None:
        warm_worker(*self.args)

    def teardown(self, worker: Any) -> None:
        pass


#: the address schemes of a Dask scheduler (distributed's comms)
SCHEMES = ("tcp", "tls", "inproc", "ucx", "ws", "wss")


def check_scheduler_address(address: str) -> None:
    """A one-line error for an address that is no Dask scheduler's, and a warning for a
    plain ``tcp://`` link to another host: distributed deserialises with pickle, so whoever
    controls the scheduler, or can write on an unencrypted link, can run code in this
    process (use ``tls://`` with certificates across machines, see the README)."""
    import logging
    from urllib.parse import urlsplit

    scheme = address.split("://", 1)[0] if "://" in address else "tcp"
    if scheme not in SCHEMES:
        raise BatchError(f"--scheduler {address}: expected a Dask scheduler address "
                         f"({' | '.join(s + '://host:port' for s in SCHEMES[:2])}, or "
                         f"host:port), found the scheme {scheme!r}")
    host = urlsplit(address if "://" in address else f"tcp://{address}").hostname or ""
    if not host:
        raise BatchError(f"--scheduler {address}: no host in the address; expected e.g. "
                         "tcp://10.0.0.5:8786")
    if scheme == "tcp" and host not in ("localhost", "127.0.0.1", "::1"):
        logging.getLogger("ptoid.batch").warning(
            "--scheduler %s: a plain tcp:// link to another host is unauthenticated and "
            "unencrypted, and Dask runs what arrives on it (pickle): use tls:// on a network "
            "you do not control", address)


def tls_security(scheduler: str | None, tls: tuple[str | None, str | None, str | None]
                 ) -> Any:
    """distributed's ``Security`` for ``--tls-ca/--tls-cert/--tls-key`` (None without them);
    encryption required. One-line errors for a missing file or a scheduler that is not
    ``tls://``."""
    ca, cert, key = tls
    if not any(tls):
        return None
    if not scheduler or not scheduler.startswith("tls://"):
        raise BatchError("--tls-ca/--tls-cert/--tls-key go with --scheduler tls://host:port")
    opts = (("--tls-ca", ca), ("--tls-cert", cert), ("--tls-key", key))
    for opt, f in opts:
        if f is None:
            raise BatchError(f"{opt} is missing: a TLS client needs --tls-ca, --tls-cert and "
                             "--tls-key")
    for opt, f in opts:
        if not os.path.isfile(str(f)):
            raise BatchError(f"{opt} {f}: no such file")
    try:
        from distributed.security import Security
    except ImportError:
        raise BatchError(DASK_MISSING) from None
    return Security(tls_ca_file=ca, tls_client_cert=cert, tls_client_key=key,
                    require_encryption=True)


def _dask_client(scheduler: str | None, dask_local: int | None,
                 tls: tuple[str | None, str | None, str | None] = (None, None, None)
                 ) -> tuple[Any, Any, str]:
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise BatchError(DASK_MISSING) from None
    if scheduler:
        check_scheduler_address(scheduler)
        security = tls_security(scheduler, tls)
        try:
            client = (Client(scheduler, timeout="15s") if security is None else
                      Client(scheduler, timeout="15s", security=security))
        except (OSError, TimeoutError, ValueError) as exc:
            raise BatchError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        return client, None, f"Dask cluster at {scheduler}"
    n = int(dask_local or 1)
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=40)
    return Client(cluster), cluster, f"Dask LocalCluster, {n} worker(s)"


@contextlib.contextmanager
def open_backend(*, workers: int | None = None, scheduler: str | None = None,
                 dask_local: int | None = None, warm_args: tuple[Any, ...] = (),
                 max_workers_needed: int | None = None,
                 tls: tuple[str | None, str | None, str | None] = (None, None, None)
                 ) -> Iterator[Backend]:
    """Open the executor of a batch and close it on exit (workers are not left behind)."""
    if scheduler and dask_local:
        raise BatchError("give either --scheduler ADDRESS or --dask-local N, not both")
    if any(tls) and not scheduler:
        raise BatchError("--tls-ca/--tls-cert/--tls-key go with --scheduler tls://host:port")
    if scheduler or dask_local:
        client, cluster, desc = _dask_client(scheduler, dask_local, tls)
        try:
            try:
                client.register_plugin(_WarmPlugin(warm_args), name=_WarmPlugin.name)
            except (AttributeError, TypeError):  # older distributed
                client.run(warm_worker, *warm_args)
            from pipelines.products.batch.job import warm_info

            warm = list(client.run(warm_info).values())
            n = len(client.scheduler_info().get("workers", {}))
            yield Backend(client.get_executor(pure=False), "dask", n, desc, warm)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
        return
    if workers == 0:
        yield Backend(InlineExecutor(_warm_init, (warm_args,)), "inline", 1,
                      "in this process")
        return
    n = workers or os.cpu_count() or 1
    if max_workers_needed is not None:
        n = max(1, min(n, max_workers_needed))
    ctx = mp.get_context(os.environ.get("PTOID_MP_START", "spawn"))
    # one BLAS/OpenMP/numba thread per worker process (as Dask does): n processes on n
    # cores, not n × cores threads fighting for them; the user's own settings win
    saved = {k: os.environ.get(k) for k in THREAD_VARS}
    for k in THREAD_VARS:
        os.environ.setdefault(k, "1")
    ex = ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=_warm_init,
                             initargs=(warm_args, os.getpid()))
    try:
        yield Backend(ex, "local", n, f"local process pool, {n} worker(s)")
    finally:
        ex.shutdown(wait=True, cancel_futures=True)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
