"""Import the SymPy derivation (``linkedftc.derivation``) only for the subcommands that need it.

The wheel installs it with the runtime; only SymPy is optional (the ``derive`` extra), so a
missing SymPy is a one-line hint that works for a wheel install and a checkout alike.
"""

from __future__ import annotations

import importlib

from ..errors import UsageError

INSTALL_HINT = "pip install 'linkedftc[derive]' (in a checkout: make venv)"


def import_derivation(module: str):
    try:
        return importlib.import_module(f"linkedftc.derivation.{module}")
    except ValueError as exc:  # a model description refused while derivation/description/model.py is read
        if type(exc).__name__ != "DescriptionError":
            raise
        raise UsageError(f"derivation/description/model.py: {exc}") from None
    except ModuleNotFoundError as exc:
        if exc.name in ("sympy", "mpmath") or (exc.name or "").startswith("linkedftc.derivation"):
            raise UsageError(
                f"this command needs the derivation, but {exc.name} is not importable; install it with "
                f"{INSTALL_HINT}"
            ) from None
        raise
