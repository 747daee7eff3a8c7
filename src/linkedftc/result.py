"""The result of one closed-loop run: named arrays, metrics and writers."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .metrics import dominant_sequence, window_metrics
from .scenario import bank_index_of_failures, true_pattern_at

#: The first columns of trajectory.csv (public contract; more columns may follow).
CSV_COLUMNS = ("t", "x", "y", "theta2", "theta1", "v2", "omega1", "x_d", "y_d", "theta_d",
               "tau_1r", "tau_1l", "tau_2r", "tau_2l", "true_pattern", "active_law")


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

    @classmethod
    def from_run(cls, **kw) -> SimulationResult:
        res = cls(**kw)
        res.windows = window_metrics(res)
        return res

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
        return self.logs[:, 1:5]

    @property
    def eta(self) -> np.ndarray:
        return self.logs[:, 5:7]

    @property
    def tau(self) -> np.ndarray:
        return self.logs[:, 10:14]

    @property
    def J(self) -> np.ndarray:
        return self.logs[:, 17:17 + self.structure.n_laws]

    @property
    def errors(self) -> np.ndarray:
        """x - x_d, y - y_d, theta2 - theta_d (25)."""
        return np.column_stack([self.x - self.x_d, self.y - self.y_d, self.theta2 - self.theta_d])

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
        head = list(CSV_COLUMNS)
        rest = [n for n in names if n not in head]
        return head + rest, np.column_stack([cols[n] for n in head + rest])

    def to_csv(self, path) -> Path:
        """trajectory.csv: the CSV_COLUMNS first, then v2_c, omega1_c and the costs J_k."""
        names, data = self.table()
        fmt = ["%d" if n in ("true_pattern", "active_law") else "%.12g" for n in names]
        np.savetxt(path, data, fmt=fmt, delimiter=",", header=",".join(names), comments="")
        return Path(path)

    def to_mat(self, path) -> Path:
        from scipy.io import savemat

        names, data = self.table()
        savemat(path, {n: data[:, i] for i, n in enumerate(names)}, do_compression=True)
        return Path(path)

    def summary(self) -> dict:
        sc = self.scenario
        return {
            "scenario": sc.to_dict(),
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
        }

    def write_summary(self, path) -> Path:
        Path(path).write_text(json.dumps(self.summary(), indent=2, default=_json_default) + "\n")
        return Path(path)

    def plot(self, folder) -> list[Path]:
        from .plots import plot_all

        return plot_all(self, Path(folder))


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
