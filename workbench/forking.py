"""Forked child processes for work that splits into independent parts (a study's robots, a
report's figure sections): the children inherit the parent's memory (arrays, imported modules),
only their results travel back (pickled).

A process forks only when it is safe and useful: there are several cores, no other Python
thread runs (forking a threaded process can copy a held lock), ``fork`` exists and the process
is not itself a pool worker (daemonic processes may not have children).
"""

from __future__ import annotations

import contextlib
import gc
import os


def cores() -> int:
    """Cores this process may run on."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def workers(n_tasks: int, env: str, cap: int = 4) -> int:
    """Processes for ``n_tasks`` independent tasks: the environment variable ``env`` when set
    (1: in this process; at most 16), else one per core up to ``cap``; never more than tasks."""
    value = os.environ.get(env, "").strip()
    if value:
        try:
            n = max(1, min(int(value), 16))
        except ValueError:
            n = 1
    else:
        n = max(1, min(cores(), cap))
    return max(1, min(n, n_tasks))


def can_fork() -> bool:
    """True when this process may fork workers (see the module docstring)."""
    import multiprocessing
    import threading

    return ("fork" in multiprocessing.get_all_start_methods()
            and threading.active_count() == 1
            and not multiprocessing.current_process().daemon)


@contextlib.contextmanager
def shared_heap():
    """Around the forking of workers: the parent's objects move to the collector's permanent
    generation (``gc.freeze``), so that the workers' collections neither walk them (the bulk
    of a collection's time in a process holding scipy and Pinocchio) nor write
    to their pages (copy-on-write); they return to the collector afterwards."""
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


def worker_init() -> None:
    """In a forked worker: SIGINT is the parent's to honour (it cancels at its next check and
    ends the workers); SIGTERM ends the worker; the worker dies with its parent (Linux
    ``PR_SET_PDEATHSIG``); the collector runs on every 50,000 new objects instead of 700
    (the analyses and the figures make many small objects; memory stays bounded)."""
    import signal

    gc.set_threshold(50_000, 20, 20)   # a short-lived worker: young collections 70x rarer
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):
        pass
