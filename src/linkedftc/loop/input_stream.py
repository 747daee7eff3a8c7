"""The per-step input stream U of the compiled step: sensor noise and the true failure schedule.

The loop takes plain data here (the noise std and seed, the step dt and a
:class:`FailureSchedule`); what a scenario gives it is in :mod:`linkedftc.scenarios.loop_inputs`.
Every layout is the one :class:`~linkedftc.loop.structure.LoopStructure` names (``u_layout``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FailureSchedule:
    """The true failure schedule sigma(t) (19)-(20) as the plant receives it: the start time of
    each failure window (s, ascending) and, per window, the plant's per-step inputs there: the
    true gain sigma_true of each wheel (the pattern's digit times its effectiveness), followed,
    where a motor is stuck, by the constant torque of each wheel (N m)."""

    times: tuple[float, ...]
    inputs: tuple[tuple[float, ...], ...]


def window_at(times: Sequence[float], t: np.ndarray) -> np.ndarray:
    """For each time of ``t``, the 0-based index of the failure window in force (windows start
    at ``times``; before the first one, window 0).

    A failure at T holds for t >= T (Section 4.1: "100 s <= t < 200 s"); T is matched with a
    tolerance of 1e-9 max(1, T) so that the round-off of k*dt never delays it by one step.
    """
    starts = np.array(times, dtype=float)
    starts = starts - 1e-9 * np.maximum(1.0, np.abs(starts))
    idx = np.searchsorted(starts, np.asarray(t, dtype=float), side="right") - 1
    return np.clip(idx, 0, None).astype(int)


class InputStream:
    """Per-step inputs U = [noise on each measured signal, sigma of the true pattern], chunk by
    chunk (``LoopStructure.u_layout``).

    Noise is Gaussian, independent per measured signal (standard deviations ``std``), drawn from
    one stream seeded ``seed`` in step order, so the draws do not depend on the chunk size.
    Without noise (every std zero: the loop then ignores the noise inputs,
    ``LoopStructure.noisy``) nothing is drawn and the noise columns are zero.  The true pattern
    is written slice by slice between the first steps of the failure windows
    (:meth:`first_steps`), the same steps as :func:`window_at` of the step times ``k * dt``.
    """

    def __init__(self, std: Sequence[float], seed: int, dt: float, schedule: FailureSchedule):
        self.std = np.asarray(std, dtype=float)
        self.noisy = bool(np.any(self.std > 0))
        self.rng = np.random.default_rng(seed)
        self.sigmas = np.array(schedule.inputs, dtype=float)
        self.n_noise = len(self.std)
        self.n_u = self.n_noise + self.sigmas.shape[1]
        self.dt = dt
        self.starts = self.first_steps(schedule.times, dt)
        self._draw = np.empty((0, self.n_noise))  # the standard normal draws of a chunk, reused

    @staticmethod
    def first_steps(times: Sequence[float], dt: float) -> np.ndarray:
        """For each failure window (starting at ``times``), the first step k whose time ``k * dt``
        is in it (pattern j holds on steps [starts[j], starts[j + 1]); before starts[0], pattern 0)."""
        out = []
        for j, time in enumerate(times):
            def before(k, j=j):  # step k is before window j (window_at's own test)
                return k > 0 and window_at(times, np.array([k * dt]))[0] < j
            x = max(time / dt, 0.0)
            k = int(math.ceil(min(x, 2.0**62)))
            while k > 0 and not before(k - 1):
                k -= 1
            while before(k):
                k += 1
            out.append(k)
        return np.array(out, dtype=np.int64)

    def fill(self, out: np.ndarray, i0: int) -> np.ndarray:
        """Write the inputs of steps i0 .. i0 + len(out) - 1 into ``out`` (n x n_u); returns it."""
        n, n_noise = out.shape[0], self.n_noise
        if self.noisy:
            if self._draw.shape[0] < n:
                self._draw = np.empty((n, n_noise))
            z = self._draw[:n]
            self.rng.standard_normal(out=z)  # the same stream as standard_normal((n, n_noise))
            np.multiply(z, self.std, out=out[:, :n_noise])
        else:
            out[:, :n_noise] = 0.0
        bounds = np.clip(np.append(self.starts, np.iinfo(np.int64).max) - i0, 0, n)
        bounds[0] = 0  # before the first window: pattern 0, as window_at
        for j in range(len(self.sigmas)):
            if bounds[j + 1] > bounds[j]:
                out[bounds[j]:bounds[j + 1], n_noise:] = self.sigmas[j]
        return out

    def next(self, i0: int, n: int) -> np.ndarray:
        """The inputs of steps i0 .. i0 + n - 1, in a new array."""
        return self.fill(np.empty((n, self.n_u)), i0)


__all__ = ["FailureSchedule", "InputStream", "window_at"]
