"""Each tracking law's own error coordinates, and when the error re-converges after a failure.

What Fig. 5, the animation's error trace and ``linkedftc compare`` draw, from a run in memory
(:class:`~linkedftc.outputs.result.SimulationResult`) or read back from its folder
(:class:`~linkedftc.outputs.run_reader.RunRecord`) alike, as each law describes its error in the
manifest (``kinematic_laws[].error``: where it comes from, whether it has a heading error):

==========  ===========================================  =====================================
law         its error coordinates                        where
==========  ===========================================  =====================================
paper       x - x_d, y - y_d, theta_2 - theta_d          (25)
flat        x - x_d, y - y_d, theta_N - theta_d          flat_law.py (P_N on its path)
lookahead   x_l - x_d, y_l - y_d of y = P1 + ell h(th1)  lookahead_law.py: e_dot = -kappa0 e
==========  ===========================================  =====================================

The look-ahead law has no heading error: on its path robot 1 turns off the reference's heading
(theta1 - theta_d swings +-0.18 rad every period of the figure eight in ``offset-hitch``), which
is geometry, not error.  Every law also has the distance |e| of its tracked point to the
reference, which the verdict judges (outputs/verdict.py).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import GeneratedFilesError
from ..model.generated import DEFAULT_MODEL, model_chain
from ..model.laws import Law

#: Moving mean [s] of |e| before the re-convergence test (the sensor noise is averaged out).
SMOOTH_S = 1.0
#: The level |e| re-converges to: the largest smoothed |e| in this many seconds before the
#: failure, times LEVEL_MARGIN, plus LEVEL_FLOOR (m).
BEFORE_S, LEVEL_MARGIN, LEVEL_FLOOR = 10.0, 1.1, 1e-3


@dataclass(frozen=True)
class LawErrors:
    """How a law's error is written: the equation it comes from and whether it has a heading error."""

    cite: str
    heading: bool


def _law(run) -> Law | None:
    """The law of a result (its loop's) or of a run folder's record (its model's, as the manifest
    describes it now); None where the record's model is not here."""
    st = getattr(run, "structure", None)
    if st is not None:
        return st.tracking_law
    sc = run.scenario
    name = (sc.get("controller") or {}).get("kinematic")
    try:
        chain = model_chain(str(sc.get("model", DEFAULT_MODEL)))
        return chain.law(name) if name in chain.law_names or (name is None and chain.laws) else None
    except GeneratedFilesError:
        return None


def law_errors(run) -> LawErrors:
    """How the law of ``run`` writes its error (the manifest's ``error`` of the law; a law not
    known here: the three coordinates of (25) at its tracked point, uncited)."""
    law = _law(run)
    return LawErrors(law.error_cite, law.heading_error) if law is not None else LawErrors("", True)


#: mathtext of the logged names that appear in error labels.
_TEX = {"x_tracked": r"x_\ell", "y_tracked": r"y_\ell", "x_d": "x_d", "y_d": "y_d", "theta_d": r"\theta_d"}


@dataclass(frozen=True)
class ErrorCoordinate:
    """One error coordinate of a run: its plain name, its mathtext label, unit and values."""

    name: str
    tex: str
    unit: str
    values: np.ndarray


def tex(name: str) -> str:
    """A logged name in mathtext (without the $): ``theta2`` -> ``\\theta_{2}``, ``tau_1r`` ->
    ``\\tau_{1r}``, ``v2`` -> ``v_{2}``, ``x_d`` -> ``x_d``."""
    import re

    if name in _TEX:
        return _TEX[name]
    m = re.fullmatch(r"(theta|omega|tau_|v|x|y|P|J_)(\w+?)(_c)?", name)
    if not m:
        return name.replace("_", r"\_")
    base = {"theta": r"\theta", "omega": r"\omega", "tau_": r"\tau", "J_": "J"}.get(m[1], m[1])
    return f"{base}_{{{m[2]}}}" + (r"^{c}" if m[3] else "")


def law_of(run) -> str:
    """The name of the kinematic law of a result or a run folder's record ("" where unknown)."""
    law = _law(run)
    return law.name if law is not None else str((run.scenario.get("controller") or {}).get("kinematic") or "")


def _columns(run) -> tuple[Callable[[str], np.ndarray], list[str], dict[str, str]]:
    st = getattr(run, "structure", None)
    if st is not None:
        return run.column, list(st.log_names), st.log_units
    return run.column, list(run.columns), run.units


def error_coordinates(run) -> list[ErrorCoordinate]:
    """The law's own error coordinates of ``run`` over its logged rows (see the module's table)."""
    column, names, units = _columns(run)
    x, y = ("x_tracked", "y_tracked") if "x_tracked" in names else ("x", "y")
    out = [ErrorCoordinate(f"{x} - x_d", f"{tex(x)} - x_d", units.get(x, "m"), column(x) - column("x_d")),
           ErrorCoordinate(f"{y} - y_d", f"{tex(y)} - y_d", units.get(y, "m"), column(y) - column("y_d"))]
    if law_errors(run).heading:
        st = getattr(run, "structure", None)
        heading = st.tracking_law.tracked_heading if st is not None else names[3]  # t, x, y, theta_N
        out.append(ErrorCoordinate(f"{heading} - theta_d", rf"{tex(heading)} - \theta_d", units.get(heading, "rad"),
                                   column(heading) - column("theta_d")))
    return out


def distance(run) -> np.ndarray:
    """|e|: the distance of the tracked point to its reference at each logged row (the verdict's)."""
    e = error_coordinates(run)
    return np.hypot(e[0].values, e[1].values)


def smoothed(t: np.ndarray, y: np.ndarray, width: float) -> np.ndarray:
    """The centred moving mean of ``y`` over ``width`` seconds (rows evenly spaced in ``t``)."""
    if len(t) < 3:
        return y.copy()
    n = max(1, int(round(width / max(float(np.median(np.diff(t))), 1e-12))))
    if n <= 1:
        return y.copy()
    c = np.concatenate([[0.0], np.cumsum(np.nan_to_num(y))])
    lo = np.clip(np.arange(len(y)) - n // 2, 0, len(y))
    hi = np.clip(np.arange(len(y)) + n - n // 2, 0, len(y))
    return (c[hi] - c[lo]) / np.maximum(hi - lo, 1)


@dataclass(frozen=True)
class Reconvergence:
    """After a failure at ``start``: the level |e| settles under (see :func:`reconvergence`), its
    peak after the failure, and the time from the failure to when the smoothed |e| is under the
    level for good (0: it never rose above it)."""

    start: float
    level: float
    peak: float
    peak_time: float
    time: float | None


def reconvergence(t: np.ndarray, dist: np.ndarray, start: float, end: float) -> Reconvergence:
    """When the smoothed |e| (``SMOOTH_S``) settles, after a failure at ``start``, in the window
    [start, end): from then on it stays under the level it had in the ``BEFORE_S`` before the
    failure or over the second half of the window, whichever is higher (times LEVEL_MARGIN, plus
    LEVEL_FLOOR): back to where it was, or into the window's own steady band when the failure
    left a larger error for good.  ``time`` is None only for a window without logged rows."""
    s = smoothed(t, dist, SMOOTH_S)
    before = (t >= start - BEFORE_S) & (t < start)
    inside = np.flatnonzero((t >= start) & (t < end))
    if not len(inside):
        return Reconvergence(start, float("nan"), float("nan"), start, None)
    late = inside[len(inside) // 2:]
    level = LEVEL_MARGIN * max(float(np.nanmax(s[before])) if before.any() else 0.0,
                               float(np.nanmax(s[late]))) + LEVEL_FLOOR
    k = inside[int(np.nanargmax(s[inside]))]
    above = inside[s[inside] > level]
    time = float(t[above[-1] + 1] - start) if len(above) else 0.0
    return Reconvergence(start, level, float(s[k]), float(t[k]), time)
