"""Subcommands of the ``linkedftc`` command line (see :mod:`linkedftc.cli`)."""
