"""Ctrl-C at the moments where it must wait: a pair of renames, a fork, the cleanup of a sweep.

A Ctrl-C is a ``KeyboardInterrupt`` that Python raises wherever the main thread happens to be.
Between two steps that must happen together (two renames that swap folders, the fork of a
worker and its first line, which makes it ignore SIGINT) it would leave a half-done state, or
a traceback printed by a child or by an at-fork hook; :func:`deferred_interrupts` holds the
signals back for such a block, and they arrive right after it.

A Ctrl-C can also be lost: raised inside third-party code that swallows it (NumPy imports
``numpy.random`` lazily, and a KeyboardInterrupt raised inside that import's C part is cleared
there), the program would run on and exit 0.  :func:`watching_interrupts` remembers every
SIGINT the main thread receives, and :func:`raise_if_interrupted` raises it again at the
points where the program must not go on past one: after the imports, between chunks of the
time loop, before results are moved into place, before the exit code is returned.
"""

from __future__ import annotations

import contextlib
import signal
import threading

#: The signals that end a run from outside: Ctrl-C and a polite kill.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


_seen = False  # a SIGINT arrived while watching_interrupts() was active


def _remember_and_raise(signum, frame):
    global _seen
    _seen = True
    raise KeyboardInterrupt


@contextlib.contextmanager
def watching_interrupts():
    """Ctrl-C raises KeyboardInterrupt as usual and is also remembered (main thread only)."""
    global _seen
    _seen = False
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, _remember_and_raise)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def interrupted() -> bool:
    """Whether a Ctrl-C arrived while :func:`watching_interrupts` was active (even one that third-
    party code turned into another exception: NumPy's import raises ImportError for it)."""
    return _seen


def raise_if_interrupted() -> None:
    """Raise KeyboardInterrupt if a Ctrl-C arrived and was swallowed on its way (see above)."""
    if _seen:
        raise KeyboardInterrupt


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
        global _seen
        _seen = True
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        raise KeyboardInterrupt

    def __exit__(self, *exc):
        if self.old is not None:
            signal.signal(signal.SIGINT, self.old)
