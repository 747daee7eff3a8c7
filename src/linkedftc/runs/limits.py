"""The limits a run or a sweep keeps to, as the user may set them in the environment.

A limit (``LINKEDFTC_MAX_RUN_GB``, ``LINKEDFTC_MAX_RUN_STEPS``, ``LINKEDFTC_MAX_SWEEP_GB``,
``LINKEDFTC_DASK_LOST_AFTER``) is read by :func:`env_number`: unset, its default; a number in
its range, that number; anything else (text, nan, inf, out of range) is one usage error line
naming the variable, its value and what to give.  :func:`bytes_text` writes the memory that a
limit is about (powers of 1024: a limit in GiB).
"""

from __future__ import annotations

import math
import os

from ..errors import UsageError


def env_number(name: str, default: float, fix: str, *, at_least: float | None = None) -> float:
    """The number in the environment variable ``name``, or ``default`` when it is unset; it must be
    finite and above 0 (or, with ``at_least``, at least that), else :class:`~linkedftc.errors.UsageError`
    ``"NAME = 'text': fix"``."""
    text = os.environ.get(name)
    if text is None:
        return default
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    fits = value >= at_least if at_least is not None else value > 0
    if not (fits and math.isfinite(value)):
        raise UsageError(f"{name} = {text!r}: {fix}")
    return value


def bytes_text(n: float) -> str:
    """A memory size ``n`` in bytes as text, to 3 digits (B, KiB, MiB, ... PiB: powers of 1024)."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}"
        n /= 1024
    raise AssertionError  # pragma: no cover
