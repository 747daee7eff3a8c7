"""How far a long job is, on stderr: a run (:func:`linkedftc.runs.simulation.simulate`) or an
animation (:mod:`.animate`)."""

from __future__ import annotations

import sys
import time


class Progress:
    """How far a run is, on stderr.  ``mode`` "bar": a bar redrawn in place (a terminal);
    "lines": a plain line at each further tenth of the run, or every ``EVERY_S`` seconds, for
    a log file or a pipe, which cannot redraw; silent for the first ``QUIET_S`` seconds, so
    that short runs (and the captured output of tests) get no lines at all; None: nothing."""

    QUIET_S = 5.0
    EVERY_S = 60.0

    def __init__(self, total: int, mode: str | None, dt: float = 0.0, stream=None, clock=time.perf_counter):
        self.total, self.mode, self.dt, self.clock = total, mode, dt, clock
        self.stream = stream
        self.t0 = clock()
        self.last_tenth, self.last_line = 0, self.t0
        self.drawn = False

    def update(self, done: int) -> None:
        """Redraw the progress after ``done`` steps (a bar on a terminal, or a line now and then)."""
        if self.mode is None:
            return
        now, frac = self.clock(), done / self.total
        elapsed = now - self.t0
        eta = elapsed * (1 - frac) / max(frac, 1e-9)
        out = self.stream or sys.stderr
        if self.mode == "bar":
            bar = "#" * int(30 * frac)
            print(f"\r  [{bar:<30}] {100 * frac:5.1f}%  ETA {eta:5.1f} s", end="", file=out, flush=True)
            self.drawn = True
            return
        tenth = int(10 * frac + 1e-9)
        if elapsed < self.QUIET_S:
            self.last_tenth = tenth  # the first line comes at the first tenth after the quiet time
            return
        if done >= self.total:
            return
        if tenth > self.last_tenth or now - self.last_line >= self.EVERY_S:
            self.last_tenth, self.last_line = tenth, now
            print(f"linkedftc: {100 * frac:.0f}% of the run ({done * self.dt:.6g} of {self.total * self.dt:.6g} s "
                  f"simulated), {elapsed:.0f} s elapsed, about {eta:.0f} s left", file=out, flush=True)

    def close(self) -> None:
        """End the bar's line."""
        if self.drawn:
            print(file=self.stream or sys.stderr)
            self.drawn = False


__all__ = ["Progress"]
