"""Execution engines of a sweep: local worker processes, or an existing Dask cluster.

Both run the same task function, :func:`workbench.design.sweep.run_batch`, on batches of variants
and give the same rows (the table is sorted by variant index afterwards, so completion order
does not matter). What travels:

* the base study as plain data (:func:`workbench.design.sweep.base_payload`, about 2 kB
  pickled): Dask broadcasts it once with ``scatter(broadcast=True)`` and every task refers to
  that one future; the local pool (kept warm across sweeps) sends it with each task;
* per task: the batch (variant indices and parameter values, tens of bytes per variant) out,
  the rows (the scalars, about 1.5 kB per variant for workspace + maps + dynamics) back.

Robot files named by the study are read by the workers from the same paths (bundled robots come
with the package; a cluster needs the workbench installed on its workers and a shared file
system for robot files given by path and for ``keep_results``).

The local pool uses the ``spawn`` start method (no fork of a process that may hold Qt or
threads) and single-threaded BLAS in the workers (OMP/OPENBLAS/MKL_NUM_THREADS=1, as Dask's
nanny sets by default): one process per core is the parallelism.
"""

from __future__ import annotations

import contextlib
import os
import time
from typing import Callable, Iterator

_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                "NUMBA_NUM_THREADS")

#: set in each local worker by the pool's initializer
_BASE = None


def _watch_parent(ppid: int) -> None:
    while True:
        time.sleep(1.0)
        if os.getppid() != ppid:   # the parent died (SIGKILL): do not linger as an orphan
            os._exit(1)


def _init_worker(base) -> None:
    """Keep the base study; leave Ctrl-C and SIGTERM to the parent (it kills the workers, so
    that the pool never respawns workers while it is being torn down); end with the parent."""
    import signal
    import threading

    global _BASE
    _BASE = base
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    threading.Thread(target=_watch_parent, args=(os.getppid(),), daemon=True).start()


def _local_task(item):
    from workbench.design.sweep import run_batch

    k, batch = item
    return (k, *run_batch(_BASE, batch))


def _local_task_with_base(item):
    from workbench.design.sweep import run_batch

    base, k, batch = item
    return (k, *run_batch(base, batch))


def _dask_task(base, k, batch):
    from workbench.design.sweep import run_batch

    return (k, *run_batch(base, batch))


def _noop(x):
    return x


@contextlib.contextmanager
def _single_threaded_env():
    """Children spawned inside see one BLAS thread each; the parent's environment is restored."""
    old = {k: os.environ.get(k) for k in _THREAD_VARS}
    try:
        for k in _THREAD_VARS:
            os.environ[k] = "1"
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class LocalEngine:
    """A pool of ``workers`` spawned processes (no set-up).

    The pool outlives one sweep: :meth:`start` keeps warm workers (their imports done) and only
    records the new base study, which then travels with each task (about 2 kB pickled, against
    seconds of work per task); :meth:`close` ends the workers.
    """

    kind = "local"

    def __init__(self, workers: int = 0):
        self.workers = int(workers) if workers and workers > 0 else (os.cpu_count() or 1)
        self.pool = None
        self.base = None
        self.startup_s = 0.0

    def start(self, base) -> None:
        import multiprocessing as mp

        self.base = base
        if self.pool is not None:
            self.startup_s = 0.0
            return
        t0 = time.perf_counter()
        ctx = mp.get_context("spawn")
        with _single_threaded_env():
            self.pool = ctx.Pool(self.workers, initializer=_init_worker, initargs=(None,))
        # wait until every worker has started
        self.pool.map(_noop, range(self.workers), chunksize=1)
        self.startup_s = time.perf_counter() - t0

    def probe(self, n: int = 10) -> float:
        """Round trip of a trivial task (submit, run, result), s: the per-task overhead."""
        t0 = time.perf_counter()
        for i in range(n):
            self.pool.apply(_noop, ((self.base, i, [(0, {"x": 0.0})]),))
        return (time.perf_counter() - t0) / n

    def run(self, batches: list, cancel: Callable[[], bool] | None = None) -> Iterator[tuple]:
        """Yield ``(batch index, rows, wall s and CPU s in the worker)`` as tasks finish."""
        import multiprocessing as mp

        it = self.pool.imap_unordered(_local_task_with_base,
                                      [(self.base, k, b) for k, b in enumerate(batches)],
                                      chunksize=1)
        left = len(batches)
        while left:
            if cancel is not None and cancel():
                self.terminate()
                from workbench.errors import Cancelled

                raise Cancelled("sweep cancelled")
            try:
                out = it.next(timeout=0.2)
            except mp.TimeoutError:
                continue
            left -= 1
            yield out

    def terminate(self) -> None:
        if self.pool is not None:
            for p in list(getattr(self.pool, "_pool", [])):   # the worker processes
                if p.exitcode is None:
                    p.kill()
            self.pool.terminate()
            self.pool.join()
            self.pool = None

    def close(self) -> None:
        if self.pool is not None:
            self.pool.close()
            self.pool.join()
            self.pool = None


class DaskEngine:
    """Tasks on an existing Dask distributed cluster (``Client(address)``) or a given client."""

    kind = "dask"

    def __init__(self, address: str | None = None, client=None):
        from distributed import Client

        self._own = client is None
        t0 = time.perf_counter()
        self.client = client if client is not None else Client(address, set_as_default=False)
        self.address = address or getattr(client.scheduler, "address", "")
        self.workers = max(1, len(self.client.scheduler_info().get("workers", {})))
        self.base_f = None
        self.startup_s = time.perf_counter() - t0

    def start(self, base) -> None:
        self.workers = max(1, len(self.client.scheduler_info().get("workers", {})))
        # a list: a scattered dict would become one future per key
        self.base_f = self.client.scatter([base], broadcast=True, hash=False)[0]

    def probe(self, n: int = 10) -> float:
        t0 = time.perf_counter()
        for i in range(n):
            self.client.submit(_noop, (i, [(0, {"x": 0.0})]), pure=False).result()
        return (time.perf_counter() - t0) / n

    def run(self, batches: list, cancel: Callable[[], bool] | None = None) -> Iterator[tuple]:
        from distributed import as_completed

        futs = [self.client.submit(_dask_task, self.base_f, k, b, pure=False, retries=0)
                for k, b in enumerate(batches)]
        ac = as_completed(futs, loop=self.client.loop)
        left = len(futs)
        try:
            while left:
                if cancel is not None and cancel():
                    from workbench.errors import Cancelled

                    raise Cancelled("sweep cancelled")
                if not ac.has_ready():
                    time.sleep(0.05)
                    continue
                for f in ac.next_batch(block=False):
                    left -= 1
                    yield f.result()
        finally:
            if left:
                self.client.cancel([f for f in futs if not f.done()])

    def close(self) -> None:
        if self._own:
            self.client.close()


def open_engine(scheduler: str = "", workers: int = 0):
    """A Dask engine when a scheduler address is given, else a local pool."""
    if scheduler:
        return DaskEngine(scheduler)
    return LocalEngine(workers)
