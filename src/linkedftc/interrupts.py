"""Ctrl-C at the moments where it must wait: a pair of renames, a fork, the cleanup of a sweep.

A Ctrl-C is a ``KeyboardInterrupt`` that Python raises wherever the main thread happens to be.
Between two steps that must happen together (two renames that swap folders, the fork of a
worker and its first line, which makes it ignore SIGINT) it would leave a half-done state, or
a traceback printed by a child or by an at-fork hook; :func:`deferred_interrupts` holds the
signals back for such a block, and they arrive right after it.
"""

from __future__ import annotations

import contextlib
import signal
import threading

#: The signals that end a run from outside: Ctrl-C and a polite kill.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def deferred_interrupts(signals: tuple = STOP_SIGNALS):
    """``signals`` wait until the block is done (main thread, POSIX; elsewhere nothing is held)."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, set(signals))
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def unblock_stop_signals() -> None:
    """In a child forked inside :func:`deferred_interrupts`: let the stop signals in again."""
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, set(STOP_SIGNALS))


class FirstInterrupt:
    """Ctrl-C raises KeyboardInterrupt once; a second one while the caller cleans up is ignored,
    so the cleanup (stopping workers, writing sweep.json) always completes."""

    def __enter__(self):
        self.old = None
        if threading.current_thread() is threading.main_thread():
            self.old = signal.signal(signal.SIGINT, self._handler)
        return self

    @staticmethod
    def _handler(signum, frame):
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        raise KeyboardInterrupt

    def __exit__(self, *exc):
        if self.old is not None:
            signal.signal(signal.SIGINT, self.old)
