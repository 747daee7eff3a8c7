"""User-facing errors: each names the problem and the fix; the CLI prints one line."""


class LinkedFTCError(Exception):
    """Base of all errors meant for the user (the CLI prints them without a traceback)."""

    exit_code = 1


class UsageError(LinkedFTCError):
    """Bad command-line or scenario input."""

    exit_code = 2


class GeneratedFilesError(LinkedFTCError):
    """generated/ is missing, corrupt, stale or from another CasADi version."""

    exit_code = 2
