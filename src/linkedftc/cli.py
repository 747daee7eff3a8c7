"""The ``linkedftc`` command line: each subcommand is a thin adapter in ``commands/``.

Errors meant for the user (:class:`~linkedftc.errors.LinkedFTCError`) print one line and
exit with their code (2 for usage errors); argparse usage errors also exit 2.  A Ctrl-C at
any moment — while NumPy and CasADi load, while the loop compiles, while results are
written — prints ``linkedftc <command>: interrupted`` and exits 130; SIGTERM and SIGHUP are
handled the same way (``linkedftc <command>: stopped by SIGTERM``, exit 143; SIGHUP 129); so this module imports
nothing heavy at its top and :func:`main` loads the commands inside its guard.  An OS error
that a command meets on the user's disk (no space, read-only, no permission, a file where a
folder should be) prints the path and the fix; any other exception is a bug and keeps its
traceback.  A reader of stderr that goes away (``linkedftc ... 2>&1 | head -1``) does not
stop the run: the rest of the messages are dropped, the results are still written.
"""

from __future__ import annotations

import contextlib
import errno
import os
import sys
from typing import TYPE_CHECKING

from . import __version__
from .errors import LinkedFTCError
from .interrupts import (
    ignore_stop_signals,
    interrupted,
    raise_if_interrupted,
    stop_exit_code,
    stop_line,
    watching_interrupts,
)

if TYPE_CHECKING:
    import argparse

#: subcommand -> module in linkedftc.commands (each has ``HELP``, ``setup_arguments``, ``run``).
COMMANDS = {
    "derive": "derive",
    "verify": "verify",
    "scenarios": "scenarios",
    "simulate": "simulate",
    "sweep": "sweep",
    "report": "report",
    "models": "models",
    "feasibility": "feasibility",
    "animate": "animate",
    "export": "export",
    "diagnose": "diagnose",
    "compare": "compare",
}

#: errno -> (exit code, the fix) of the OS errors a command may meet on the user's disk.
#: 2: the path the user chose cannot be written; 1: the machine ran out of something.
OS_ERROR_FIXES = {
    errno.ENOSPC: (1, "free some space or write to another disk"),
    errno.EDQUOT: (1, "free some space or write to another disk"),
    errno.EROFS: (2, "write to a folder on a writable disk"),
    errno.EACCES: (2, "write to a folder you own or fix its permissions"),
    errno.EPERM: (2, "write to a folder you own or fix its permissions"),
    errno.ENOTDIR: (2, "a part of that path is a file, not a folder; choose another path"),
    errno.EEXIST: (2, "a file of that name is in the way; choose another path"),
    errno.EISDIR: (2, "that is a folder, not a file; choose another path"),
    errno.ENAMETOOLONG: (2, "choose a shorter path"),
}


def build_parser() -> argparse.ArgumentParser:
    """The command line's parser: one subcommand per entry of COMMANDS (importing the commands); a
    single-valued option given twice is refused (:class:`~linkedftc.commands.parsing.OnceParser`)."""
    import importlib

    from .commands.parsing import OnceParser

    parser = OnceParser(
        prog="linkedftc",
        description="Fault-tolerant control of two linked 2WD robots (Ma et al., AMCS 2017).",
    )
    parser.add_argument("--version", action="version", version=f"linkedftc {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, module in COMMANDS.items():
        mod = importlib.import_module(f"linkedftc.commands.{module}")
        p = sub.add_parser(name, help=mod.HELP, description=mod.__doc__)
        mod.setup_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


#: What writing to stderr raises once its reader has gone: a closed pipe, a terminal that hung up.
_READER_GONE = (errno.EPIPE, errno.EIO)


class _ForgivingStderr:
    """``sys.stderr`` while a command runs: once its reader has gone (BrokenPipeError, or EIO
    from a terminal that hung up), the remaining messages are dropped instead of aborting the
    run before its results are written, or its cleanup after a SIGHUP."""

    def __init__(self, stream):
        self._stream, self.broken = stream, False

    def _gone(self) -> None:
        self.broken = True
        try:  # the interpreter's final flush of the real stderr then goes nowhere, silently
            os.dup2(os.open(os.devnull, os.O_WRONLY), self._stream.fileno())
        except (OSError, ValueError, AttributeError):
            pass

    def write(self, text: str) -> int:
        if not self.broken:
            try:
                return self._stream.write(text)
            except OSError as exc:
                if exc.errno not in _READER_GONE:
                    raise
                self._gone()
        return len(text)

    def flush(self) -> None:
        if not self.broken:
            try:
                self._stream.flush()
            except OSError as exc:
                if exc.errno not in _READER_GONE:
                    raise
                self._gone()

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _command_of(argv: list[str]) -> str:
    """``linkedftc <command>`` for messages, read from argv before (or without) argparse."""
    words = [a for a in argv if not a.startswith("-")]
    return f"linkedftc {words[0]}" if words and words[0] in COMMANDS else "linkedftc"


def _redeliver_interrupts(unraisable) -> None:
    """``sys.unraisablehook`` while a command runs: a Ctrl-C that lands in a finalizer or a
    weakref callback (matplotlib has many) cannot propagate, so Python would print it as
    "Exception ignored in ..." and carry on; it is raised again as SIGINT instead, so that it
    ends the command like any Ctrl-C: one line, exit 130.  Raised from inside the hook it would
    be unraisable again, so another thread raises it: it reaches the main thread after the hook
    returned (the new thread needs the GIL, which the hook's thread keeps for its switch
    interval, 5 ms, far longer than the hook takes)."""
    if unraisable.exc_type is not None and issubclass(unraisable.exc_type, KeyboardInterrupt):
        import _thread

        _thread.start_new_thread(_thread.interrupt_main, ())  # as a SIGINT arriving just after
        return
    sys.__unraisablehook__(unraisable)


def _interrupt_inside(exc: BaseException) -> bool:
    """Whether a KeyboardInterrupt is in the chain of ``exc`` (CasADi's SWIG layer, hit by a
    Ctrl-C, raises SystemError "returned a result with an exception set" on top of it)."""
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__  # type: ignore[assignment]  # the loop stops at None
    return False


def os_error_line(exc: OSError, who: str, args) -> tuple[int, str] | None:
    """(exit code, one line) for an OS error on the user's disk; None for any other (a bug)."""
    if exc.errno not in OS_ERROR_FIXES:
        return None
    code, fix = OS_ERROR_FIXES[exc.errno]
    if args is not None and hasattr(args, "out"):
        fix += " (--out DIR)"
    where = f"{exc.filename}: " if exc.filename else ""
    return code, f"{who}: error: {where}{exc.strerror or os.strerror(exc.errno)}; {fix}"


@contextlib.contextmanager
def _command_guards():
    """While a command runs: a stderr that forgives a reader who left, interrupts redelivered
    from finalizers, and every Ctrl-C remembered (:mod:`linkedftc.interrupts`)."""
    real_stderr, real_hook = sys.stderr, sys.unraisablehook
    sys.stderr, sys.unraisablehook = _ForgivingStderr(real_stderr), _redeliver_interrupts
    try:
        with watching_interrupts():
            yield
    finally:
        sys.stderr, sys.unraisablehook = real_stderr, real_hook


def _say(line: str) -> None:
    """The last line of a stopped command; a terminal that hung up (SIGHUP) cannot take it."""
    try:
        print(line, file=sys.stderr)
        sys.stderr.flush()
    except OSError:
        pass


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (default sys.argv[1:]); the exit code. A user's mistake is one line and exit 2,
    never a traceback."""
    argv = sys.argv[1:] if argv is None else list(argv)
    who, args = _command_of(argv), None
    with _command_guards():
        try:
            parser = build_parser()  # imports the commands, and with them NumPy and CasADi
            raise_if_interrupted()  # a Ctrl-C that an import swallowed ends the program here
            args = parser.parse_args(argv)
            who = f"linkedftc {args.command}"
            code = int(args._run(args) or 0)
            if code == 0:  # a command that stopped on the Ctrl-C itself (sweep) has said so
                raise_if_interrupted()  # one swallowed on its way: the program still says it stopped
            return code
        except LinkedFTCError as exc:
            print(f"{who}: error: {exc}", file=sys.stderr)
            return exc.exit_code
        except KeyboardInterrupt:
            _say(stop_line(who))
            return stop_exit_code()
        except BrokenPipeError:  # e.g. `linkedftc verify | head`: the reader left; nothing to report
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 0
        except Exception as exc:
            # Ctrl-C inside a C extension surfaces as, e.g., SystemError (CasADi) or ImportError
            # (NumPy's import of its C part): after a Ctrl-C, any error is that Ctrl-C.
            if _interrupt_inside(exc) or interrupted():
                _say(stop_line(who))
                return stop_exit_code()
            known = os_error_line(exc, who, args) if isinstance(exc, OSError) else None
            if known is None:
                raise
            print(known[1], file=sys.stderr)
            return known[0]


def console_main() -> int:
    """The program (``linkedftc``, ``python -m linkedftc``): :func:`main`, after which every stop
    signal is ignored, so that one arriving while the interpreter shuts down prints no traceback
    and does not change the exit code."""
    code = main()
    ignore_stop_signals()
    # A KeyboardInterrupt that ended code run by exec/eval of a string (namedtuple and
    # dataclasses build their methods so) sets CPython's "unhandled Ctrl-C" flag even when it is
    # caught later, and under ``python -m`` the interpreter then kills itself with SIGINT
    # instead of exiting with ``code``.  Every exec of a string clears that flag first.
    exec("pass")  # noqa: S102
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(console_main())
