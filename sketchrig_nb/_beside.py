"""Work started on a helper thread while the caller goes on: :func:`beside`.

The artist prior's eq. 2 alone solve (:func:`.posing.artist.artist_pose`)
reads nothing of the priced solves before it, and its inner loops are
compiled with ``nogil=True``: it runs on the second core beside them. The
helper is one thread a process, made on first use (again in a forked
child, where the parent's thread does not exist). A job the helper has not
started when its value is asked for is run by the caller instead, so
callers never wait in a queue (several threads posing at once share the
helper) and no job waits on another: the value is the same number
wherever it is computed, only the time differs.
"""
from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor

__all__ = ["beside", "Beside"]

_helper: ThreadPoolExecutor | None = None
_helper_lock = threading.Lock()


def _forget_helper():
    """In a forked child: the parent's helper thread is not there, so make a new one when asked."""
    global _helper, _helper_lock
    _helper, _helper_lock = None, threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_helper)


def _executor() -> ThreadPoolExecutor:
    """This process's one helper thread."""
    global _helper
    with _helper_lock:
        if _helper is None:
            _helper = ThreadPoolExecutor(max_workers=1, thread_name_prefix="sketchrig-beside")
        return _helper


class Beside:
    """A job ``compute(stop)`` under way on the helper thread, or kept for later (:func:`beside`).

    ``stop`` is a :class:`threading.Event` the job may poll: it is set by
    :meth:`drop`, when the value is no longer wanted.
    """

    def __init__(self, compute, on_helper: bool):
        self._compute, self._stop, self._future = compute, threading.Event(), None
        if on_helper:
            try:
                self._future = _executor().submit(compute, self._stop)
            except RuntimeError:            # the interpreter is shutting down: no new threads, run it here
                self._future = None

    def result(self):
        """The job's value: computed here if the helper has not started it (or was not asked), else waited for."""
        if self._future is None or self._future.cancel():
            return self._compute(self._stop)
        return self._future.result()

    def drop(self) -> None:
        """The value is not wanted: a job not started never runs, one under way is asked to stop."""
        if self._future is not None and not self._future.cancel():
            self._stop.set()


def beside(compute, on_helper: bool = True) -> Beside:
    """Start ``compute(stop)`` on the helper thread; ask the returned :class:`Beside` for its value.

    ``compute`` must be a function of its arguments alone (it may run on
    either thread) and safe to run beside the caller's own work. With
    ``on_helper`` False it is only kept, and runs in the caller when its
    value is asked for (never, if it is dropped first): for work not known
    to be safe on two threads at once.
    """
    return Beside(compute, on_helper)
