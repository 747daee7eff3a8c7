"""The paper's figures (Figs. 4-8) for one run, as PNG files."""

from __future__ import annotations

from pathlib import Path

import numpy as np

FIGURES = {
    "fig4_trajectories.png": "Robot trajectories in the (x, y) plane",
    "fig5_tracking_errors.png": "Tracking errors x - x_d, y - y_d, theta2 - theta_d",
    "fig6_velocities.png": "Robot velocities v2 and omega1",
    "fig7_torques.png": "Control torques of the four driven wheels",
    "fig8_switching.png": "Control switching index against the true failure pattern",
}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _failure_lines(ax, res):
    for f in res.scenario.failures[1:]:
        if f.time <= res.t[-1]:
            ax.axvline(f.time, color="0.6", lw=0.8, ls=":")


def plot_all(res, folder: Path) -> list[Path]:
    plt = _pyplot()
    folder.mkdir(parents=True, exist_ok=True)
    name = res.scenario.name
    out = []

    def save(fig, fname):
        fig.suptitle(f"{FIGURES[fname]} — scenario '{name}'", fontsize=11)
        fig.tight_layout()
        fig.savefig(folder / fname, dpi=110)
        plt.close(fig)
        out.append(folder / fname)

    # Fig. 4: Robot 2 (solid), reference (dashed), Robot 1 (dash-dot: P1 = P2 + d h(theta2)).
    d = res.scenario.parameters[10]
    x1 = res.x + d * np.cos(res.theta2)
    y1 = res.y + d * np.sin(res.theta2)
    fig, ax = plt.subplots(figsize=(6.5, 6))
    ax.plot(res.x_d, res.y_d, "k--", lw=1.2, label="reference")
    ax.plot(res.x, res.y, "C0-", lw=1.0, label="Robot 2 (P2)")
    ax.plot(x1, y1, "C3-.", lw=0.8, label="Robot 1 (P1)")
    ax.plot(res.x[0], res.y[0], "C0o", ms=5)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    save(fig, "fig4_trajectories.png")

    # Fig. 5: tracking errors.
    fig, axes = plt.subplots(3, 1, figsize=(8, 6.5), sharex=True)
    for ax, e, lab in zip(axes, res.errors.T, ("x - x_d [m]", "y - y_d [m]", "θ2 - θd [rad]")):
        ax.plot(res.t, e, lw=0.8)
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
        _failure_lines(ax, res)
    axes[-1].set_xlabel("t [s]")
    save(fig, "fig5_tracking_errors.png")

    # Fig. 6: velocities.
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for ax, v, lab in zip(axes, res.eta.T, ("v2 [m/s]", "ω1 [rad/s]")):
        ax.plot(res.t, v, lw=0.8)
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
        _failure_lines(ax, res)
    axes[-1].set_xlabel("t [s]")
    save(fig, "fig6_velocities.png")

    # Fig. 7: torques, a panel per wheel.
    fig, axes = plt.subplots(4, 1, figsize=(8, 7.5), sharex=True)
    for ax, tau, lab in zip(axes, res.tau.T, ("τ1r", "τ1l", "τ2r", "τ2l")):
        ax.plot(res.t, tau, lw=0.6)
        ax.set_ylabel(f"{lab} [N m]")
        ax.grid(alpha=0.3)
        lim = np.nanpercentile(np.abs(tau), 99.9) if np.any(tau) else 1.0
        ax.set_ylim(-1.3 * lim - 1e-3, 1.3 * lim + 1e-3)
        _failure_lines(ax, res)
    axes[-1].set_xlabel("t [s]")
    save(fig, "fig7_torques.png")

    # Fig. 8: switching index against the true pattern.
    fig, ax = plt.subplots(figsize=(8, 3.8))
    ax.step(res.t, res.true_pattern, where="post", color="0.75", lw=4, label="true pattern")
    ax.step(res.t, res.active_law, where="post", color="C0", lw=0.8, label="applied law k(t) (64)")
    ax.set_yticks(range(0, res.structure.n_laws + 1))
    ax.set_ylim(-0.3, res.structure.n_laws + 0.5)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("index in the bank")
    ax.legend(loc="upper left")
    ax.grid(alpha=0.3)
    save(fig, "fig8_switching.png")
    return out
