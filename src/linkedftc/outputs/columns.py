"""The columns of a run's table (trajectory.csv, trajectory.npz, trajectory.mat) and their units."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..loop.structure import LoopStructure

#: The unit of the column added to the log's (the log's units: ``LoopStructure.log_units``).
TRUE_PATTERN_UNIT = "index in the bank (1-based, 0: not in the bank)"
#: Integer columns (written as %d in the CSV, int16 in the .npz).
INTEGER_COLUMNS = ("true_pattern", "active_law")


def csv_columns(structure: LoopStructure) -> tuple[str, ...]:
    """The first columns of trajectory.csv (public contract; more columns may follow): t, q,
    eta, the reference x_d, y_d, theta_d, the torques, true_pattern, active_law — the names
    of the model's manifest (for two robots: t, x, y, theta2, theta1, v2, omega1, x_d, y_d,
    theta_d, tau_1r, tau_1l, tau_2r, tau_2l, true_pattern, active_law)."""
    groups = dict(structure.log_groups)
    return ("t", *groups["q"], *groups["eta"], *groups["ref"], *groups["tau"], *INTEGER_COLUMNS)


def column_units(structure: LoopStructure) -> dict[str, str]:
    """The unit of each column of trajectory.csv."""
    return {**structure.log_units, "true_pattern": TRUE_PATTERN_UNIT}
