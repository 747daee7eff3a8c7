"""A recorded run, as the offline monitor takes it: sample times, measured q and eta, the
commanded torques u, and, where the log has it, the true failure pattern over time.

Three sources (:func:`linkedftc.logs.reading.read_recording`): a run folder of ``linkedftc simulate`` (its
trajectory.npz), a CSV with documented columns (:data:`CSV_DOC`) and a ROS 2 bag
(:mod:`.bag_reader`).  Every refusal is one line naming what is wrong and how to fix it:
missing columns or topics, time stamps that are not strictly increasing, units that do not
fit the model's, a wheel count that is not the model's.

Aligning streams (a bag's topics).  The first measurement stream (robot N's odometry) gives
the sample times; every other measured signal is interpolated linearly onto them (headings
unwrapped first), and the commands are held: at t the last command stamped at or before t, as
a motor driver holds it.  Samples outside the span that every stream covers are dropped. A
clock offset given per topic is added to its stamps before any of this.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import UsageError
from ..model.generated import model_chain

CSV_DOC = ("t [s], then the model's q (x, y, theta_N ... theta_1 [m, rad]) and eta (v_N [m/s], omega_1 [rad/s]) "
           "as measured, and the commanded torques u_<wheel> [N m] (u_1r, u_1l, ...); optional: true_pattern "
           "(the true failure pattern as 0/1 digits per wheel, e.g. 0111, or its 1-based index in the bank)")


@dataclass(frozen=True)
class Recording:
    """Samples of a recorded run on one time base (rows), for ``model``."""

    model: str
    source: str
    t: np.ndarray
    q: np.ndarray
    eta: np.ndarray
    u: np.ndarray
    #: (time, pattern label) at the start and at each change of the true pattern; empty: unknown.
    truth: tuple[tuple[float, str], ...] = ()
    #: (time, law 1-based) of the law the recorded run's own monitor applied, where the log has it.
    recorded_law: tuple[tuple[float, int], ...] = ()
    notes: tuple[str, ...] = field(default=())

    @property
    def n(self) -> int:
        """The number of samples."""
        return len(self.t)


def check_stamps(t: np.ndarray, what: str) -> None:
    """Refuse times that are not finite and strictly increasing (unsorted or duplicated stamps)."""
    t = np.asarray(t, dtype=float)
    if len(t) < 2:
        raise UsageError(f"{what}: {len(t)} sample(s); a diagnosis needs at least 2")
    bad = np.flatnonzero(~np.isfinite(t))
    if len(bad):
        raise UsageError(f"{what}: time stamp {bad[0]} is not a number; remove that sample")
    d = np.diff(t)
    if (d <= 0).any():
        i = int(np.flatnonzero(d <= 0)[0])
        kind = "duplicated" if d[i] == 0 else "not increasing (unsorted)"
        raise UsageError(f"{what}: time stamps {kind} at sample {i + 1} (t = {t[i + 1]:.9g} s after {t[i]:.9g} s); "
                         "sort the log by time and drop repeated samples")


def check_finite(values: np.ndarray, names, what: str) -> None:
    """One usage error line naming the first signal of ``names`` and sample of ``values`` that is not a finite
    number."""
    bad = ~np.isfinite(values)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise UsageError(f"{what}: {names[j]} is not a number at sample {i}; remove that sample or fill it")


def _split_unit(header: str) -> tuple[str, str | None]:
    """``"x [m]"`` -> ("x", "m"); ``"x"`` -> ("x", None)."""
    h = header.strip()
    if h.endswith("]") and "[" in h:
        name, unit = h[:-1].split("[", 1)
        return name.strip(), unit.strip()
    return h, None


def expected_units(model: str) -> dict[str, str]:
    """The unit of each column a recording of ``model`` holds: t, the measured signals, the commanded torques
    u_<wheel>."""
    chain = model_chain(model)
    units = {"t": "s", **chain.signal_units}
    units.update({f"u_{w}": chain.torque_unit for w in chain.wheels})
    return units


def _wheel_count_problem(model: str, wheels: list[str]) -> str | None:
    chain = model_chain(model)
    if len(wheels) > len(chain.wheels):  # fewer: the missing columns are named instead
        return (f"the log has {len(wheels)} wheel(s) ({', '.join(wheels) or 'none'}) where model '{model}' has "
                f"{len(chain.wheels)} ({', '.join(chain.wheels)}); pick the model of the robots that were recorded "
                "(--model)")
    return None


def truth_changes(times: np.ndarray, labels) -> tuple[tuple[float, str], ...]:
    """(time, label) at the first sample and at each change."""
    out: list[tuple[float, str]] = []
    for t, lab in zip(times, labels, strict=True):
        if not out or out[-1][1] != lab:
            out.append((float(t), str(lab)))
    return tuple(out)


def read_csv(path: Path, model: str, bank: list[str]) -> Recording:
    """A CSV log (:data:`CSV_DOC`): a header line, then one row per sample."""
    chain = model_chain(model)
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            first = next(csv.reader(fh), None)
    except UnicodeDecodeError:
        raise UsageError(f"{path}: not a text CSV file; give a CSV with the columns {CSV_DOC}") from None
    if not first:
        raise UsageError(f"{path}: empty; give a CSV with the columns {CSV_DOC}")
    heads = [_split_unit(h) for h in first]
    names = [h for h, _ in heads]
    units = expected_units(model)
    for name, unit in heads:
        if unit is not None and name in units and unit != units[name]:
            raise UsageError(f"{path}: column {name} is in [{unit}] but model '{model}' takes {name} in "
                             f"[{units[name]}]; convert it (or label the header {name} [{units[name]}])")
    wheels = [n[2:] for n in names if n.startswith("u_")]
    if wheels and (why := _wheel_count_problem(model, wheels)):
        raise UsageError(f"{path}: {why}")
    need = ["t", *chain.coordinates, *chain.eta, *(f"u_{w}" for w in chain.wheels)]
    missing = [n for n in need if n not in names]
    if missing:
        raise UsageError(f"{path}: no column {', '.join(missing)}; the columns are {CSV_DOC}")
    col = {n: i for i, n in enumerate(names)}
    data, body = _numbers(path, [col[n] for n in need], len(names))
    data = data.reshape(-1, len(need))
    t = data[:, 0]
    check_stamps(t, str(path))
    check_finite(data, need, str(path))
    n_q, n_eta = len(chain.coordinates), len(chain.eta)
    truth: tuple = ()
    if "true_pattern" in col:
        if body is None:
            body = np.loadtxt(path, delimiter=",", skiprows=1, usecols=[col["true_pattern"]], dtype=str, ndmin=1)
        else:
            body = [r[col["true_pattern"]] for r in body]
        labels = {v: _pattern_label(v, bank, path) for v in set(body)}
        truth = truth_changes(t, [labels[v] for v in body])
    return Recording(model, str(path), t, data[:, 1:1 + n_q], data[:, 1 + n_q:1 + n_q + n_eta],
                     data[:, 1 + n_q + n_eta:], truth)


def _numbers(path: Path, idx: list[int], n_cols: int):
    """(rows x idx numbers, None) by NumPy; on a bad line, that line named (the rows read by csv)."""
    try:
        return np.loadtxt(path, delimiter=",", skiprows=1, usecols=idx, ndmin=2, encoding="utf-8"), None
    except ValueError:
        pass
    with path.open(newline="", encoding="utf-8") as fh:
        body = [r for r in list(csv.reader(fh))[1:] if r]
    for line, r in enumerate(body, 2):
        if len(r) < n_cols or not _floats(r, idx):
            raise UsageError(f"{path}: line {line} is not a row of numbers; fix or remove it")
    return np.array([[float(r[i]) for i in idx] for r in body], dtype=float).reshape(-1, len(idx)), body


def _floats(row, idx) -> bool:
    try:
        [float(row[i]) for i in idx]
    except (ValueError, IndexError):
        return False
    return True


def _pattern_label(text: str, bank: list[str], path) -> str:
    text = text.strip()
    if text.isdigit() and set(text) <= {"0", "1"} and len(text) == len(bank[0]):
        return text
    if text.isdigit() and 1 <= int(text) <= len(bank):
        return bank[int(text) - 1]
    raise UsageError(f"{path}: true_pattern {text!r} is neither a pattern of {len(bank[0])} digits 0/1 nor a law "
                     f"of the bank (1..{len(bank)})")


def read_run_folder(path: Path, model: str) -> Recording:
    """A folder of ``linkedftc simulate``: what its sensors gave (:mod:`.measurement`), its
    commanded torques, the true pattern and the law its own monitor applied (every switch)."""
    from ..outputs.run_reader import read_run
    from .measurement import measured_columns

    run = read_run(path)
    if run.scenario["model"] != model:
        raise UsageError(f"{path} is a run of model '{run.scenario['model']}', not '{model}'; "
                         f"diagnose it with --model {run.scenario['model']}")
    chain = model_chain(model)
    c = run.columns
    missing = [f"u_{w}" for w in chain.wheels if f"u_{w}" not in c]
    if missing:
        raise UsageError(f"{path}: the run did not log the commanded torques ({', '.join(missing)}); re-run it with "
                         "`linkedftc simulate ... --bag` or `--set logging.commanded=true`")
    t = np.asarray(c["t"], dtype=float)
    check_stamps(t, str(path))
    bank = run.scenario["bank"]
    truth = truth_changes(t, [bank[int(k) - 1] if k > 0 else "" for k in c["true_pattern"]]) \
        if "true_pattern" in c else ()
    seg = run.law_segments()
    law = tuple((float(a), int(k)) for i, (a, _, k) in enumerate(seg) if i == 0 or k != seg[i - 1][2])
    m = {**c, **measured_columns(run)}
    stack = lambda names: np.column_stack([np.asarray(m[n], dtype=float) for n in names])  # noqa: E731
    return Recording(model, str(path), t, stack(chain.coordinates), stack(chain.eta),
                     stack([f"u_{w}" for w in chain.wheels]), truth, law,
                     ("the measurement: the run's logged state plus its sensor noise, drawn again from its seed",))
