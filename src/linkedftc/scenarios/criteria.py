"""[verdict]: the criteria a run's fault-tolerance verdict is judged by (issue 17, items 1-2).

Every scenario has them; the table only changes the defaults:

    [verdict]
    settle = 2.0         # s after each failure before identification is judged
    share = 0.9          # identified: the true law is in force >= this share of the window after settle
    admissible = false   # true: a law that drives only working motors counts as identified too
    error_settle = 10.0  # s after each failure (and after t = 0) before compensation is judged
    max_error = 0.2      # m, compensated: |tracked point - reference| <= this after error_settle
    fail_on_slip = true  # a window whose wheels would have slipped ([slip]) fails the verdict
    fail_on_saturation = false   # a window with a motor at its limit ([limits]) fails the verdict

Why these defaults (docs/choices.md, "The verdict": ``python benchmarks/verdict_results.py``,
every window of every shipped scenario):

* ``settle = 2`` s: the waiting time the window metrics have always used; every run whose
  monitor identifies holds the true law >= 98.9 % of every window from 2 s after the failure.
* ``share = 0.9``: those runs hold the true law >= 98.9 %; the paper's instantaneous monitor
  under the paper's noise holds it 22-38 % (the gap between its costs is a sixth of their spread): any
  share in between separates them, 0.9 leaves room for a few short excursions.
* ``admissible = false``: an admissible law (sigma_k <= sigma, Theorem 1) commands no dead motor,
  but in a healthy window every law of the bank is admissible, so counting them would call a
  monitor that never identifies anything "identified"; the verdict asks whether the monitor
  found the true pattern.  A scenario where the pattern cannot be observed may declare it.
* ``error_settle = 10`` s: the tracking error needs longer than the identification to come
  back: 2 s after a failure it is still up to 1.2 m (circle's double failure) and 0.9 m in the
  first window (the 1 m initial offset); 10 s after, at most 0.15 m in every window of every
  shipped run that does not diverge (paper-hardware's first, with 5 N m motors).
* ``max_error = 0.2`` m: above that 0.15 m; a run that loses the path is metres off (5.3 m in
  circle-limits before it jackknifes).  The error is the Euclidean distance of the tracked point
  to its reference, the same in the law's own error coordinates (25) (a rotation of it).
* slip invalidates the model the run was computed with, so it fails by default; saturation is
  how a limited motor works (the allocation handles it), so it is a flag only by default.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from .tables import Table

#: The keys of [verdict], in the order of the file.
KEYS = ("settle", "share", "admissible", "error_settle", "max_error", "fail_on_slip", "fail_on_saturation")


@dataclass(frozen=True)
class Criteria:
    """The thresholds of the verdict (see the module's docstring for the defaults' reasons)."""

    settle: float = 2.0        # s
    share: float = 0.9         # of the window after settle
    admissible: bool = False
    error_settle: float = 10.0  # s
    max_error: float = 0.2     # m
    fail_on_slip: bool = True
    fail_on_saturation: bool = False

    def to_dict(self) -> dict[str, Any]:
        """The [verdict] table as a dict of every criterion."""
        return asdict(self)


DEFAULTS = Criteria()


def read_criteria(t: Table) -> Criteria:
    """[verdict]: each key left out takes its default; shares in (0, 1], times and errors > 0."""
    d = DEFAULTS
    share = t.number("share", d.share, gt=0, example=d.share)
    if share > 1:
        raise t.fail("share", f"a share of the window: must be in (0, 1]; e.g. share = {d.share}", share)
    return Criteria(settle=t.number("settle", d.settle, ge=0, example=d.settle, unit="s"), share=share,
                    admissible=t.boolean("admissible", d.admissible),
                    error_settle=t.number("error_settle", d.error_settle, ge=0, example=d.error_settle, unit="s"),
                    max_error=t.number("max_error", d.max_error, gt=0, example=d.max_error, unit="m"),
                    fail_on_slip=t.boolean("fail_on_slip", d.fail_on_slip),
                    fail_on_saturation=t.boolean("fail_on_saturation", d.fail_on_saturation))


__all__ = ["Criteria", "DEFAULTS", "KEYS", "read_criteria"]
