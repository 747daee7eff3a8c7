"""The command line's parser class: an option that takes one value refuses to be given twice.

argparse keeps the last of a repeated option (``simulate paper --dt 1e-3 --dt 2e-3`` runs with
``dt = 2e-3``) without a word, so a value the user typed is silently not used.
:class:`OnceParser` refuses that with one line naming the option (exit 2), for every
subcommand: :func:`linkedftc.cli.build_parser` builds the top parser with it and argparse builds
each subparser with the class of its parent.  Options meant to repeat (``action="append"``, such
as ``--set KEY=VALUE``; ``"count"``) are left as they are; which actions take one value is the
registry :data:`SINGLE_VALUED`.
"""

from __future__ import annotations

import argparse
from typing import Any

from ..errors import UsageError

#: argparse's names of the actions that keep one value (None: argparse's default, "store").
SINGLE_VALUED = (None, "store", "store_const", "store_true", "store_false")
#: Where, in a namespace being parsed, the options already given are remembered (removed after).
_GIVEN = "_options_given"


def _once(action_class: type[argparse.Action]) -> type[argparse.Action]:
    """``action_class`` refusing a second occurrence of its option (positionals are left alone)."""

    class Once(action_class):  # type: ignore[valid-type, misc]  # a subclass of the registered class
        def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                     option_string: str | None = None) -> None:
            if self.option_strings:
                given = namespace.__dict__.setdefault(_GIVEN, {})
                if self in given:
                    first, now = given[self], option_string or self.option_strings[0]
                    said = f"{now} (also given as {first})" if first != now else now
                    raise UsageError(f"{said} given twice: only one value would be used; give it once (options "
                                     "that add up, such as --set, may repeat)")
                given[self] = option_string or self.option_strings[0]
            super().__call__(parser, namespace, values, option_string)

    Once.__name__ = Once.__qualname__ = f"Once{action_class.__name__}"
    return Once


class OnceParser(argparse.ArgumentParser):
    """An :class:`argparse.ArgumentParser` whose single-valued options (:data:`SINGLE_VALUED`)
    raise :class:`~linkedftc.errors.UsageError` when given twice; its subparsers are of this class too."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        for name in SINGLE_VALUED:
            self.register("action", name, _once(self._registry_get("action", name)))

    def parse_known_args(  # type: ignore[override]  # argparse's overloads, in one signature
            self, args: Any = None, namespace: argparse.Namespace | None = None,
    ) -> tuple[argparse.Namespace, list[str]]:
        """As argparse's, less the record of the options given."""
        parsed, extras = super().parse_known_args(args, namespace)
        parsed.__dict__.pop(_GIVEN, None)
        return parsed, extras
