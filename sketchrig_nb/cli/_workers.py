"""``sketchrig animate --workers N``: a process pool whose workers end with the command, however it ends.

A pool's workers outlive a parent that is killed (SIGKILL runs no handler
and no ``atexit``): without help they go on posing for minutes. Two guards,
set up in each worker before it takes any work (:func:`_bind_to_parent`):

- on Linux, the kernel's parent-death signal (``prctl(PR_SET_PDEATHSIG,
  SIGKILL)``): the worker is killed the moment the process that forked it
  ends;
- everywhere, a watcher thread that polls the parent's pid and ends the
  worker when the parent is gone (``os.getppid()`` changes when a child is
  re-parented), for systems without ``prctl``.
"""
from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import os
import signal
import sys
import threading

__all__ = ["_pool"]

#: ``PR_SET_PDEATHSIG`` from <linux/prctl.h>.
PR_SET_PDEATHSIG = 1
#: Seconds between the watcher thread's checks of the parent (systems without prctl).
WATCH_INTERVAL = 0.5


def _set_parent_death_signal() -> bool:
    """Ask Linux to SIGKILL this process when its parent ends; False where that is not available."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch_parent(parent: int) -> None:
    """End this process once its parent ``parent`` is gone (it is then re-parented)."""
    stop = threading.Event()
    while not stop.wait(WATCH_INTERVAL):
        if os.getppid() != parent:
            os._exit(1)


def _bind_to_parent(parent: int) -> None:
    """Pool initializer: make this worker end with ``parent`` (module docstring).

    Parameters
    ----------
    parent : int
        The pid of the process that made the pool.
    """
    armed = _set_parent_death_signal()
    # The parent may have died between the fork and prctl: then the signal never comes.
    if os.getppid() != parent:
        os._exit(1)
    if not armed:
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True, name="parent-watch").start()


@contextlib.contextmanager
def _pool(workers: int):
    """A :class:`~concurrent.futures.ProcessPoolExecutor` of ``workers`` bound to us, or None for 1.

    Parameters
    ----------
    workers : int
        Processes; 1 poses in this process (yields None).

    Yields
    ------
    concurrent.futures.ProcessPoolExecutor or None
    """
    if workers <= 1:
        yield None
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    # Forked by this process's main thread (the parent-death signal follows the forking thread),
    # so each worker's parent is us; "spawn" where there is no fork.
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    executor = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context(method),
                                   initializer=_bind_to_parent, initargs=(os.getpid(),))
    try:
        yield executor
    finally:
        executor.shutdown(wait=True, cancel_futures=True)
