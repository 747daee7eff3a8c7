"""The result of one closed-loop run: typed, immutable data (named arrays, metrics, verdict).

:class:`SimulationResult` holds what a run computed; its files are written by the writers of
:mod:`linkedftc.outputs.writers` (one module per format, registry ``FORMATS``):
``trajectory.csv`` (text, the public contract), ``trajectory.npz`` (the same table in NumPy's
binary format, with column names, units, the switching events and the scenario; 35x faster to
write than the CSV and two thirds of its size, see docs/choices.md), ``summary.json``, the
figures, ``report.html`` and, on request, ``trajectory.mat``.  :meth:`SimulationResult.save` and
the ``to_*`` methods are thin calls of those writers; :meth:`SimulationResult.load` reads a
folder back.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import UsageError
from ..scenarios.loop_inputs import loop_structure
from ..scenarios.scenario import Scenario, bank_index_of_failures, load_scenario_dict, true_pattern_at
from .columns import INTEGER_COLUMNS as INTEGER_COLUMNS
from .columns import TRUE_PATTERN_UNIT as TRUE_PATTERN_UNIT
from .columns import column_units as column_units
from .columns import csv_columns
from .metrics import dominant_sequence, law_segments, window_metrics
from .run_reader import DamagedFile, read_npz_arrays
from .verdict import judge

if TYPE_CHECKING:
    from ..loop.structure import LoopStructure
    from .run_folder import RunFolder


@dataclass(frozen=True, kw_only=True)
class SimulationResult:
    """One closed-loop run of a :class:`~linkedftc.scenarios.scenario.Scenario`, immutable.

    Built by :meth:`from_run` (which adds the per-window metrics and the verdict) from what the
    loop returns, or read back from a run folder by :meth:`load`.  The logged columns are
    attributes by name (``res.t``, ``res.x``, ``res.J_1``); :attr:`q`, :attr:`eta`, :attr:`tau`,
    :attr:`J` and :attr:`errors` group them."""

    #: The scenario that ran (validated, with the sources of its values).
    scenario: Scenario
    #: The layout of the closed loop: the logged columns, their groups and units (loop/structure.py).
    structure: LoopStructure
    #: The logged rows: one column per name of ``structure.log_names``, one row per logged step.
    logs: np.ndarray = field(repr=False)
    #: Rows (step, new law 0-based) at each switch of the applied law, in time order.
    events: np.ndarray = field(repr=False)
    #: The number of time steps run (``steps * scenario.dt`` is the time reached).
    steps: int = 0
    #: 0: the run completed; non-zero: it diverged (the loop's status code, ``status_text`` says why).
    status: int = 0
    #: What ``status`` means, e.g. "ok" or "non-finite state".
    status_text: str = "ok"
    #: The time at which a diverged run stopped [s]; None when it completed.
    t_fail: float | None = None
    #: The wall-clock time of the whole run, compilation and logging included [s].
    wall_time: float = 0.0
    #: The wall-clock time of the time-stepping loop alone [s].
    loop_time: float = 0.0
    #: What ran the loop (e.g. "compiled C (gcc -O2)").
    backend: str = ""
    #: The linkedftc version that ran it.
    version: str = ""
    #: One dict per failure window of the true schedule (outputs/metrics.py ``window_metrics``).
    windows: list[dict[str, Any]] = field(default_factory=list, repr=False)
    #: The no-slip check ([slip], loop/slip.py): mu, the load shares, and per robot the peak of
    #: |lambda_i| / (mu N_i) and the time it spent above 1, over every step; None: not checked.
    slip: dict[str, Any] | None = None
    #: The fault-tolerance verdict (outputs/verdict.py): passed, its line, per window, the criteria.
    verdict: dict[str, Any] = field(default_factory=dict, repr=False)

    @classmethod
    def from_run(cls, **kw: Any) -> SimulationResult:
        """The result of a finished run (the fields above but ``windows`` and ``verdict``), with its
        per-window metrics and its verdict computed."""
        res = cls(**kw)
        res = dataclasses.replace(res, windows=window_metrics(res))
        return dataclasses.replace(res, verdict=res.judge())

    def judge(self) -> dict[str, Any]:
        """The verdict of this run against its scenario's [verdict] criteria (outputs/verdict.py)."""
        err, st = self.errors_at(slice(None)), self.structure
        names = st.log_names
        return judge(self.scenario.to_dict(), self.windows, law_segments(self.events, self.steps, self.scenario.dt),
                     self.t, np.hypot(err[:, 0], err[:, 1]),
                     {"code": self.status, "text": self.status_text, "time": self.t_fail},
                     saturated=self.column("n_saturated") if "n_saturated" in names else None,
                     slip=self.logs[:, st.log_layout["slip"]] if "slip" in st.log_layout else None)

    # --- named arrays -------------------------------------------------------------------
    def column(self, name: str) -> np.ndarray:
        """The logged column ``name`` (one of ``structure.log_names``)."""
        return self.logs[:, self.structure.log_names.index(name)]

    def __getattr__(self, name: str) -> np.ndarray:
        if name in ("logs", "structure") or "structure" not in self.__dict__:
            raise AttributeError(name)
        if name in self.structure.log_names:
            return self.column(name)
        raise AttributeError(f"SimulationResult has no attribute or column '{name}'")

    @property
    def q(self) -> np.ndarray:
        """The configuration q (x, y, the headings) at each logged time."""
        return self.logs[:, self.structure.log_layout["q"]]

    @property
    def eta(self) -> np.ndarray:
        """The reduced velocities eta (v2, omega1, ...) at each logged time."""
        return self.logs[:, self.structure.log_layout["eta"]]

    @property
    def tau(self) -> np.ndarray:
        """The applied wheel torques [N m] at each logged time."""
        return self.logs[:, self.structure.log_layout["tau"]]

    @property
    def J(self) -> np.ndarray:
        """The monitor's costs J_k (63), one column per law of the bank."""
        return self.logs[:, self.structure.log_layout["J"]]

    @property
    def errors(self) -> np.ndarray:
        """x - x_d, y - y_d, theta_N - theta_d (25): the tracked point and heading against the reference
        (the law's own point and the heading of its robot where it tracks another point than P_N)."""
        return self.errors_at(slice(None))

    @property
    def error_names(self) -> tuple[str, str, str]:
        """The three columns of :attr:`errors`, e.g. ``("x - x_d", "y - y_d", "theta2 - theta_d")``."""
        return tuple(f"{a} - {b}" for a, b in self._tracked())  # type: ignore[return-value]

    def _tracked(self) -> list[tuple[str, str]]:
        return self.structure.tracked_columns

    def errors_at(self, rows: slice | np.ndarray) -> np.ndarray:
        """``errors[rows]`` (a slice or a mask of the logged rows), computed on those rows only."""
        c = self.column
        return np.column_stack([c(a)[rows] - c(b)[rows] for a, b in self._tracked()])

    @property
    def bank_index(self) -> tuple[int, ...]:
        """For each true failure, its 1-based index in the bank (0: not in the bank)."""
        return bank_index_of_failures(self.scenario)

    @property
    def true_pattern(self) -> np.ndarray:
        """The true pattern at each logged time, as a 1-based bank index (0: not in the bank)."""
        pattern: np.ndarray = np.asarray(self.bank_index)[true_pattern_at(self.scenario, self.t)]
        return pattern

    @property
    def steps_per_second(self) -> float:
        """Time steps per second of :attr:`loop_time` (NaN when it was not timed)."""
        return self.steps / self.loop_time if self.loop_time > 0 else float("nan")

    @property
    def dominant_sequence(self) -> str:
        """The dominant law of each window, repeats merged: e.g. ``"1->2->3->4->5"``."""
        return dominant_sequence(self.windows)

    def table(self) -> tuple[list[str], np.ndarray]:
        """The run's table as the files hold it: the column names (:func:`csv_columns` first, then
        the other logged columns) and the rows, ``true_pattern`` included."""
        names = list(self.structure.log_names)
        cols = {n: self.logs[:, i] for i, n in enumerate(names)}
        cols["true_pattern"] = self.true_pattern.astype(float)
        head = list(csv_columns(self.structure))
        rest = [n for n in names if n not in head]
        return head + rest, np.column_stack([cols[n] for n in head + rest])

    def run_record(self) -> dict[str, Any]:
        """How the run went (steps, status, timings, backend, version, slip): trajectory.npz's ``_run``."""
        return {"steps": self.steps, "status": self.status, "status_text": self.status_text, "t_fail": self.t_fail,
                "wall_time": self.wall_time, "loop_time": self.loop_time, "backend": self.backend,
                "version": self.version, **({"slip": self.slip} if self.slip is not None else {})}

    # --- thin calls of the writers (outputs/writers/) -------------------------------------
    def to_csv(self, path: str | Path) -> Path:
        """trajectory.csv at ``path`` (:func:`linkedftc.outputs.writers.csv_table.write_csv`)."""
        from .writers.csv_table import write_csv

        return write_csv(self, path)

    def to_npz(self, path: str | Path) -> Path:
        """trajectory.npz at ``path`` (:func:`linkedftc.outputs.writers.npz_table.write_npz`)."""
        from .writers.npz_table import write_npz

        return write_npz(self, path)

    def to_mat(self, path: str | Path) -> Path:
        """trajectory.mat at ``path`` (:func:`linkedftc.outputs.writers.mat_table.write_mat`)."""
        from .writers.mat_table import write_mat

        return write_mat(self, path)

    def summary(self) -> dict[str, Any]:
        """summary.json's content (:func:`linkedftc.outputs.writers.summary_json.summary`)."""
        from .writers.summary_json import summary

        return summary(self)

    def write_summary(self, path: str | Path) -> Path:
        """summary.json at ``path`` (:func:`linkedftc.outputs.writers.summary_json.write_summary`)."""
        from .writers.summary_json import write_summary

        return write_summary(self, path)

    def plot(self, folder: str | Path) -> list[Path]:
        """Figs. 4-8 into ``folder`` (:func:`linkedftc.outputs.plots.plot_all`)."""
        from .plots import plot_all

        return plot_all(self, Path(folder))

    def save(self, folder: str | Path | RunFolder, *, plots: bool = True, mat: bool = False,
             force: bool = False) -> list[Path]:
        """Write what ``linkedftc simulate`` writes into ``folder``, whole or not at all
        (:func:`linkedftc.outputs.writers.save_run`, which says what ``folder`` and ``force`` may be)."""
        from .writers import save_run

        return save_run(self, folder, plots=plots, mat=mat, force=force)

    @classmethod
    def load(cls, folder: str | Path) -> SimulationResult:
        """The result saved in ``folder`` (or a ``trajectory.npz`` path), metrics recomputed."""
        path = Path(folder)
        path = path / "trajectory.npz" if path.is_dir() else path
        if not path.is_file():
            raise UsageError(f"{path} does not exist; give a folder that `linkedftc simulate` wrote")
        try:
            arrays = read_npz_arrays(path)
        except DamagedFile as exc:
            with path.open("rb") as fh:
                head = fh.read(4)
            if head and head != b"PK\x03\x04"[:len(head)]:  # not even the start of a zip
                raise UsageError(f"{path}: not a trajectory.npz written by linkedftc ({exc.why}); "
                                 "give a folder that `linkedftc simulate` wrote") from None
            csv = path.with_name("trajectory.csv")
            hint = (f"; read_run({str(path.parent)!r}) of linkedftc.outputs.run_reader reads the trajectory.csv "
                    "beside it" if csv.is_file() else "")
            raise UsageError(f"{exc}{hint}") from None
        try:
            record = json.loads(str(arrays["_run"]))
            data = json.loads(str(arrays["_scenario"]))
        except (OSError, ValueError, KeyError) as exc:
            raise UsageError(f"{path}: not a trajectory.npz written by linkedftc ({exc}); "
                             "give a folder that `linkedftc simulate` wrote") from None
        sc = load_scenario_dict(data, str(path))
        st = loop_structure(sc)
        logs = np.column_stack([arrays[n].astype(float) for n in st.log_names])
        events = np.column_stack([arrays["_switch_step"], arrays["_switch_law"] - 1]).astype(np.int_)
        return cls.from_run(scenario=sc, structure=st, logs=logs, events=events, **record)

