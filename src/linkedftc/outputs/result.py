"""The result of one closed-loop run: named arrays, metrics, writers and the run folder.

:meth:`SimulationResult.save` writes what ``linkedftc simulate`` writes, into a folder that
appears only when complete (:mod:`linkedftc.outputs.run_folder`): ``trajectory.csv`` (text, the
public contract), ``trajectory.npz`` (the same table in NumPy's binary format, with column
names, units, the switching events and the scenario; 35x faster to write than the CSV and
two thirds of its size, see docs/choices.md), ``summary.json``, the figures and, on request,
``trajectory.mat``.  :meth:`SimulationResult.load` reads a folder back.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import LinkedFTCError, UsageError
from ..scenarios.loop_inputs import loop_structure
from ..scenarios.provenance import parameter_record
from ..scenarios.scenario import bank_index_of_failures, load_scenario_dict, true_pattern_at
from .matlab import cell, mat_name, mat_struct
from .metrics import dominant_sequence, law_segments, window_metrics
from .plots import plot_all
from .report import write_run_report
from .run_folder import RunFolder
from .run_reader import RUN_FORMAT
from .verdict import judge

#: The unit of the column added to the log's (the log's units: ``LoopStructure.log_units``).
TRUE_PATTERN_UNIT = "index in the bank (1-based, 0: not in the bank)"
#: Integer columns (written as %d in the CSV, int16 in the .npz).
INTEGER_COLUMNS = ("true_pattern", "active_law")
#: Version of the layout of trajectory.npz, stored in it.
NPZ_FORMAT = 1


def csv_columns(structure) -> tuple[str, ...]:
    """The first columns of trajectory.csv (public contract; more columns may follow): t, q,
    eta, the reference x_d, y_d, theta_d, the torques, true_pattern, active_law — the names
    of the model's manifest (for two robots: t, x, y, theta2, theta1, v2, omega1, x_d, y_d,
    theta_d, tau_1r, tau_1l, tau_2r, tau_2l, true_pattern, active_law)."""
    groups = dict(structure.log_groups)
    return ("t", *groups["q"], *groups["eta"], *groups["ref"], *groups["tau"], *INTEGER_COLUMNS)


def column_units(structure) -> dict[str, str]:
    """The unit of each column of trajectory.csv."""
    return {**structure.log_units, "true_pattern": TRUE_PATTERN_UNIT}


@dataclass
class SimulationResult:
    scenario: object
    structure: object
    logs: np.ndarray = field(repr=False)
    events: np.ndarray = field(repr=False)  # rows (step, new law 0-based) at each switch
    steps: int = 0
    status: int = 0
    status_text: str = "ok"
    t_fail: float | None = None
    wall_time: float = 0.0
    loop_time: float = 0.0
    backend: str = ""
    version: str = ""
    windows: list = field(default_factory=list, repr=False)
    #: The no-slip check ([slip], loop/slip.py): mu, the load shares, and per robot the peak of
    #: |lambda_i| / (mu N_i) and the time it spent above 1, over every step; None: not checked.
    slip: dict | None = None
    #: The fault-tolerance verdict (outputs/verdict.py): passed, its line, per window, the criteria.
    verdict: dict = field(default_factory=dict, repr=False)

    @classmethod
    def from_run(cls, **kw) -> SimulationResult:
        res = cls(**kw)
        res.windows = window_metrics(res)
        res.verdict = res.judge()
        return res

    def judge(self) -> dict:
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
        return self.logs[:, self.structure.log_names.index(name)]

    def __getattr__(self, name: str):
        if name in ("logs", "structure") or "structure" not in self.__dict__:
            raise AttributeError(name)
        if name in self.structure.log_names:
            return self.column(name)
        raise AttributeError(f"SimulationResult has no attribute or column '{name}'")

    @property
    def q(self) -> np.ndarray:
        return self.logs[:, self.structure.log_layout["q"]]

    @property
    def eta(self) -> np.ndarray:
        return self.logs[:, self.structure.log_layout["eta"]]

    @property
    def tau(self) -> np.ndarray:
        return self.logs[:, self.structure.log_layout["tau"]]

    @property
    def J(self) -> np.ndarray:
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

    def errors_at(self, rows) -> np.ndarray:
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
        return np.asarray(self.bank_index)[true_pattern_at(self.scenario, self.t)]

    @property
    def steps_per_second(self) -> float:
        return self.steps / self.loop_time if self.loop_time > 0 else float("nan")

    @property
    def dominant_sequence(self) -> str:
        return dominant_sequence(self.windows)

    # --- writers ------------------------------------------------------------------------
    def table(self) -> tuple[list[str], np.ndarray]:
        names = list(self.structure.log_names)
        cols = {n: self.logs[:, i] for i, n in enumerate(names)}
        cols["true_pattern"] = self.true_pattern.astype(float)
        head = list(csv_columns(self.structure))
        rest = [n for n in names if n not in head]
        return head + rest, np.column_stack([cols[n] for n in head + rest])

    def to_csv(self, path) -> Path:
        """trajectory.csv: the :func:`csv_columns` first, then eta_c (v2_c, omega1_c) and the costs J_k."""
        names, data = self.table()
        fmt = ["%d" if n in INTEGER_COLUMNS else "%.12g" for n in names]
        np.savetxt(path, data, fmt=fmt, delimiter=",", header=",".join(names), comments="")
        return Path(path)

    def _run_record(self) -> dict:
        return {"steps": self.steps, "status": self.status, "status_text": self.status_text, "t_fail": self.t_fail,
                "wall_time": self.wall_time, "loop_time": self.loop_time, "backend": self.backend,
                "version": self.version, **({"slip": self.slip} if self.slip is not None else {})}

    def to_npz(self, path) -> Path:
        """trajectory.npz (uncompressed, read with ``np.load`` and no pickle): one array per
        column of the CSV (exact float64; the integer columns int16), and ``_columns``,
        ``_units``, ``_switch_step``, ``_switch_law`` (1-based), ``_scenario`` (JSON text of
        the scenario, as in summary.json) and ``_run`` (JSON: steps, status, backend...)."""
        names, data = self.table()
        units = column_units(self.structure)
        arrays = {n: data[:, i].astype(np.int16) if n in INTEGER_COLUMNS else data[:, i]
                  for i, n in enumerate(names)}
        arrays.update(_format=np.array(NPZ_FORMAT), _columns=np.array(names),
                      _units=np.array([units[n] for n in names]),
                      _switch_step=self.events[:, 0].astype(np.int64),
                      _switch_law=self.events[:, 1].astype(np.int64) + 1,
                      _scenario=np.array(json.dumps(self.scenario.to_dict())),
                      _run=np.array(json.dumps(self._run_record())))
        path = Path(path)
        with open(path, "wb") as fh:  # a file object: np.savez would append .npz to another name
            np.savez(fh, **arrays)
        return path

    def to_mat(self, path) -> Path:
        """trajectory.mat: every column as a variable (as in the CSV) and, for a MATLAB user,
        ``columns`` (cell), ``units`` (struct: column -> unit), ``bank`` (cell of '1011'-like
        patterns) with ``bank_sigma`` (laws x wheels), the true schedule ``failure_times`` and
        ``true_patterns`` with ``true_sigma``, the partial faults as ``true_gain`` (windows x
        wheels: each wheel's share of its command, the digit times its effectiveness) and
        ``stuck_torque`` (windows x wheels, N m), ``wheels`` (cell), ``switch_time`` and
        ``switch_law``, ``status`` (struct), ``scenario`` (struct; keys that are not MATLAB names
        as :func:`~linkedftc.outputs.matlab.mat_name` writes them, ``2l`` -> ``x2l``) and
        ``scenario_json`` (the exact scenario as text)."""
        from scipy.io import savemat

        from ..model.generated import model_chain
        from ..scenarios.faults import stuck_torques, true_gains

        names, data = self.table()
        sc = self.scenario
        units = column_units(self.structure)
        wheels = model_chain(sc.model).wheels
        out: dict[str, object] = {mat_name(n): data[:, i] for i, n in enumerate(names)}
        out.update(
            columns=cell(names), units={mat_name(n): units[n] for n in names}, wheels=cell(wheels),
            bank=cell(p.label for p in sc.bank), bank_sigma=np.array([p.sigma for p in sc.bank], dtype=float),
            failure_times=np.array([f.time for f in sc.failures]),
            true_patterns=cell(f.pattern.label for f in sc.failures),
            true_sigma=np.array([f.pattern.sigma for f in sc.failures], dtype=float),
            true_gain=np.array([true_gains(f.pattern, f.effectiveness, wheels) for f in sc.failures], dtype=float),
            stuck_torque=np.array([stuck_torques(f.stuck, wheels) for f in sc.failures], dtype=float),
            switch_time=self.events[:, 0] * sc.dt, switch_law=self.events[:, 1].astype(float) + 1,
            status={"code": float(self.status), "text": self.status_text,
                    "time": float("nan") if self.t_fail is None else self.t_fail},
            scenario=mat_struct(sc.to_dict()), scenario_json=json.dumps(sc.to_dict()),
        )
        savemat(path, out, do_compression=True, long_field_names=True)
        return Path(path)

    def summary(self) -> dict:
        sc = self.scenario
        return {
            "format": RUN_FORMAT,
            "scenario": sc.to_dict(),
            "parameters": parameter_record(sc),  # every value with its unit and source (scenarios/provenance.py)
            "notices": list(sc.notices),
            "versions": {"linkedftc": self.version, **_versions()},
            "status": {"code": self.status, "text": self.status_text, "time": self.t_fail},
            "steps": self.steps,
            "backend": self.backend,
            "wall_time_s": self.wall_time,
            "loop_time_s": self.loop_time,
            "steps_per_s": self.steps_per_second,
            "n_switches": int(len(self.events)),
            "dominant_sequence": self.dominant_sequence,
            "windows": self.windows,
            **({"slip": self.slip} if self.slip is not None else {}),
            "verdict": self.verdict,
        }

    def write_summary(self, path) -> Path:
        Path(path).write_text(json.dumps(self.summary(), indent=2, default=_json_default) + "\n")
        return Path(path)

    def plot(self, folder) -> list[Path]:
        return plot_all(self, Path(folder))

    # --- the run folder -----------------------------------------------------------------
    def _write_into(self, folder: Path, *, plots: bool, mat: bool) -> list[Path]:
        """Write the run's files into the existing ``folder`` (no swap; see :meth:`save`)."""
        try:
            files = [self.to_csv(folder / "trajectory.csv"), self.to_npz(folder / "trajectory.npz"),
                     self.write_summary(folder / "summary.json")]
            if mat:
                files.append(self.to_mat(folder / "trajectory.mat"))
            if plots:
                files += self.plot(folder)
            files.append(write_run_report(folder))  # last: it reads the files above
        except OSError as exc:
            raise LinkedFTCError(f"cannot write the results ({exc.strerror or exc}: {exc.filename}); "
                                 "the output folder was left as it was") from None
        return files

    def save(self, folder, *, plots: bool = True, mat: bool = False, force: bool = False) -> list[Path]:
        """Write what ``linkedftc simulate`` writes into ``folder``, whole or not at all:
        trajectory.csv, trajectory.npz, summary.json (with the resolved scenario), the figures
        (``plots``) and trajectory.mat (``mat``).  Returns the paths of the files written.

        ``folder`` is a path, or a :class:`~linkedftc.outputs.run_folder.RunFolder` that the
        caller has entered before the run (``linkedftc simulate`` does, so that a bad
        destination is refused before any work): the files then appear when the caller's
        ``with`` block ends.  ``force`` replaces a folder that an earlier linkedftc run wrote
        (it carries the marker ``.linkedftc-run``); any other existing, non-empty folder is
        refused.
        """
        if isinstance(folder, RunFolder):
            return [folder.out / f.name for f in self._write_into(folder.path, plots=plots, mat=mat)]
        with RunFolder(folder, force=force) as staging:
            return self.save(staging, plots=plots, mat=mat)

    @classmethod
    def load(cls, folder) -> SimulationResult:
        """The result saved in ``folder`` (or a ``trajectory.npz`` path), metrics recomputed."""
        path = Path(folder)
        path = path / "trajectory.npz" if path.is_dir() else path
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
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


def _versions() -> dict:
    import casadi
    import numpy

    return {"casadi": casadi.__version__, "numpy": numpy.__version__}


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o))
