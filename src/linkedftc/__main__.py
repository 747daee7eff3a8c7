"""``python -m linkedftc``: the command line, with a Ctrl-C caught from the first import on."""

import sys

try:
    from .cli import console_main
except KeyboardInterrupt:  # Ctrl-C while Python loads the command line itself
    print("linkedftc: interrupted", file=sys.stderr)
    sys.exit(130)

sys.exit(console_main())
