"""The ``linkedftc`` command line: each subcommand is a thin adapter in ``commands/``.

Errors meant for the user (:class:`~linkedftc.errors.LinkedFTCError`) print one line and
exit with their code (2 for usage errors); argparse usage errors also exit 2.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from . import __version__
from .errors import LinkedFTCError

#: subcommand -> module in linkedftc.commands (each has ``HELP``, ``setup_arguments``, ``run``).
COMMANDS = {
    "derive": "derive",
    "verify": "verify",
    "scenarios": "scenarios",
    "simulate": "simulate",
    "sweep": "sweep",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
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


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except LinkedFTCError as exc:
        print(f"linkedftc {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"linkedftc {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `linkedftc verify | head`: the reader left; nothing to report
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
