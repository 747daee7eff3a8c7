"""Import the SymPy derivation only for the subcommands that need it."""

from __future__ import annotations

import importlib

from ..errors import UsageError


def import_derivation(module: str):
    try:
        return importlib.import_module(f"derivation.{module}")
    except ModuleNotFoundError as exc:
        if exc.name in ("sympy", "derivation"):
            raise UsageError(
                f"this command needs the derivation ({exc.name} is not importable): "
                "install it with `pip install -e '.[derive]'` from the checkout (or run `make generate`)"
            ) from None
        raise
