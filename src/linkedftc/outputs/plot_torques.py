"""Fig. 7: the torques of every driven wheel at their true range.

A row per robot (robot 1 at the top), its right wheel then its left, both on one scale that
holds the robot's largest |tau| (nothing is clipped; the start-up peak sets it).  A noisy torque
is drawn as a band (the min and max of each bucket of rows) around its moving mean; with
[limits], +-tau_max are drawn and the times a wheel sat at its limit are marked in red along the
top.  Shaded: where that wheel's motor has failed (red) or is partial (orange), from the true
schedule.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from . import figure_kit as kit
from .law_errors import smoothed

if TYPE_CHECKING:
    from ..outputs.result import SimulationResult
    from ..scenarios.scenario import Scenario

#: Shades of a failed motor and of a partial fault.
FAILED_SHADE, PARTIAL_SHADE = "#d62728", "#ff9f1c"
#: Moving mean [s] drawn over the torque's band.
TORQUE_SMOOTH_S = 0.5
#: A torque within this share of tau_max counts as at its limit.
AT_LIMIT = 1e-6


def tau_max(scenario: Scenario) -> tuple[float, ...] | None:
    """Per wheel, its limit (None: no [limits])."""
    limits = getattr(scenario, "limits", None)
    return None if limits is None else tuple(limits.tau_max)


def torques(res: SimulationResult, save, units) -> None:
    """Fig. 7 of ``res`` through ``save``."""
    chain = res.structure.chain
    fig = kit.new_figure(figsize=(9.5, 1.3 + 2.0 * chain.n_robots), layout="constrained")
    axes = np.atleast_2d(fig.subplots(chain.n_robots, 2, sharex=True, squeeze=False))
    t, t_end = res.t, float(res.t[-1])
    ends = [min(f.time, t_end) for f in res.scenario.failures[1:]] + [t_end]
    limits = tau_max(res.scenario)
    saturated = False
    for i in range(1, chain.n_robots + 1):
        wheels = chain.wheels_of(i)
        cols = [chain.wheels.index(w) for w in wheels]
        peak = max(float(np.nanmax(np.abs(res.tau[:, j]))) if len(t) else 0.0 for j in cols)
        lim = 1.08 * max([peak, *(limits[j] for j in cols)] if limits else [peak]) + 1e-3
        for ax, wheel, j in zip(axes[i - 1], wheels, cols, strict=True):
            tau, name = res.tau[:, j], chain.torques[j]
            for f, end in zip(res.scenario.failures, ends, strict=True):
                partial = wheel in dict(f.effectiveness) or wheel in dict(f.stuck)
                if (f.pattern.sigma[j] == 0 or partial) and f.time < end:
                    ax.axvspan(f.time, end, color=PARTIAL_SHADE if partial and f.pattern.sigma[j] else FAILED_SHADE,
                               alpha=0.12, lw=0)
            tb, lo, hi = kit.band(t, tau)
            ax.fill_between(tb, lo, hi, color="C0", alpha=0.3, lw=0)
            ax.plot(*kit.envelope(t, smoothed(t, tau, TORQUE_SMOOTH_S)), color="C0", lw=0.8)
            if limits:
                for s in (-1, 1):
                    ax.axhline(s * limits[j], color=FAILED_SHADE, lw=0.8, ls="--")
                at = np.abs(tau) >= limits[j] * (1 - AT_LIMIT)
                if at.any():
                    saturated = True
                    ax.fill_between(t, 0.94, 1.0, where=at, transform=ax.get_xaxis_transform(),
                                    color=FAILED_SHADE, lw=0, step="mid")
            if len(t):  # the peak, which a band one bucket wide would hide
                k = int(np.nanargmax(np.abs(tau)))
                ax.plot(t[k], tau[k], "v" if tau[k] < 0 else "^", color="C0", ms=4)
                ax.annotate(f"peak {abs(tau[k]):.3g} {units[name]} at {t[k]:.3g} s", (t[k], tau[k]), xytext=(6, 0),
                            textcoords="offset points", fontsize=7, va="center", color="0.25")
            ax.set_ylim(-lim, lim)
            ax.set_ylabel(f"{kit.label(name)} [{units[name]}]")
            ax.grid(alpha=0.3)
            kit.failure_lines(ax, res, labelled=i == 1)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
        ax.set_xlim(0, t_end)
    parts = [f"band: min-max, line: {TORQUE_SMOOTH_S:g}-s mean; one scale per robot"]
    if limits:
        parts.append(r"dashed: $\pm\tau_{max}$" + ("; red along the top: at the limit" if saturated else
                                                   " (never reached)"))
    save(fig, "fig7_torques.png", legend="; ".join(parts))
