"""Ctrl-C, SIGTERM and SIGHUP at the moments where they must wait: a pair of renames, a fork,
the cleanup of a sweep.

Every stop signal is handled like Ctrl-C: SIGTERM (a polite kill, a job scheduler's stop) and
SIGHUP (the terminal closed) raise ``KeyboardInterrupt`` too, so that the same cleanup runs
(locks released, staged folders removed); :func:`stop_signal` says which one arrived, and the
command line exits 128 + its number (130, 143, 129) with one line (:func:`stop_line`).  A stop
signal that the process inherited as ignored (``nohup`` ignores SIGHUP) stays ignored.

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
import subprocess
import threading

#: The signals that end a run from outside: Ctrl-C, a polite kill, a terminal that closed.
STOP_SIGNALS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n))

#: How the one line of the command line names each stop signal ("linkedftc simulate: interrupted").
STOP_WORDS = {signal.SIGINT: "interrupted",
              **{getattr(signal, n): f"stopped by {n}" for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n)}}


_seen = 0  # the first stop signal that arrived while watching_interrupts() was active (0: none)


def _remember(signum: int) -> None:
    global _seen
    if not _seen:
        _seen = signum


def _remember_and_raise(signum, frame):
    _remember(signum)
    raise KeyboardInterrupt


def _install(handler) -> dict:
    """``handler`` for every stop signal not inherited as ignored; the handlers it replaced."""
    old = {}
    for sig in STOP_SIGNALS:
        if sig != signal.SIGINT and signal.getsignal(sig) == signal.SIG_IGN:
            continue  # nohup, or a parent that wants it ignored: keep ignoring it
        old[sig] = signal.signal(sig, handler)
    return old


def _restore(old: dict) -> None:
    for sig, handler in old.items():  # None: a handler installed from C, which Python cannot put back
        signal.signal(sig, signal.SIG_DFL if handler is None else handler)


@contextlib.contextmanager
def watching_interrupts():
    """Every stop signal raises KeyboardInterrupt, as Ctrl-C does, and is remembered (main thread only)."""
    global _seen
    _seen = 0
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = _install(_remember_and_raise)
    try:
        yield
    finally:
        _restore(old)


def interrupted() -> bool:
    """Whether a stop signal arrived while :func:`watching_interrupts` was active (even one that
    third-party code turned into another exception: NumPy's import raises ImportError for it)."""
    return bool(_seen)


def stop_signal() -> int:
    """The stop signal that arrived first (SIGINT for a KeyboardInterrupt that no handler saw)."""
    return _seen or signal.SIGINT


def stop_exit_code() -> int:
    """The exit code of a program ended by :func:`stop_signal`: 128 + its number (130, 143, 129)."""
    return 128 + int(stop_signal())


def stop_line(who: str) -> str:
    """The one line a stopped command prints: ``linkedftc simulate: interrupted`` for Ctrl-C,
    ``linkedftc simulate: stopped by SIGTERM`` for SIGTERM, ..."""
    return f"{who}: {STOP_WORDS.get(stop_signal(), 'interrupted')}"


def raise_if_interrupted() -> None:
    """Raise KeyboardInterrupt if a stop signal arrived and was swallowed on its way (see above)."""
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


def ignore_stop_signals() -> None:
    """From now on every stop signal is ignored (a program that is about to exit with its code)."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)


class FirstInterrupt:
    """The first stop signal (Ctrl-C, SIGTERM, SIGHUP) raises KeyboardInterrupt once; any further
    one while the caller cleans up is ignored, so the cleanup (stopping workers, writing
    sweep.json) always completes."""

    def __enter__(self):
        self.old = {}
        if threading.current_thread() is threading.main_thread():
            self.old = _install(self._handler)
        return self

    def _handler(self, signum, frame):
        _remember(signum)
        for sig in self.old:
            signal.signal(sig, signal.SIG_IGN)
        raise KeyboardInterrupt

    def __exit__(self, *exc):
        _restore(self.old)


#: How long a child given SIGTERM on a stop has to clean up before it is killed.
CHILD_GRACE_S = 5.0


def run_child(cmd, **kwargs) -> subprocess.CompletedProcess:
    """:func:`subprocess.run` that, when a stop signal (or any exception) arrives while ``cmd``
    runs, gives the child SIGTERM and :data:`CHILD_GRACE_S` to clean up before it is killed
    (``subprocess.run`` kills at once: a C compiler's driver dies and its cc1 and as go on, leaving
    their temporary files behind)."""
    if kwargs.pop("capture_output", False):
        kwargs.update(stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    with subprocess.Popen(cmd, **kwargs) as proc:
        try:
            out, err = proc.communicate()
        except BaseException:
            proc.terminate()
            try:
                proc.wait(timeout=CHILD_GRACE_S)
            except subprocess.TimeoutExpired:
                proc.kill()
            raise
        return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)
