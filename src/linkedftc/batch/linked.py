"""Linked axes of a sweep's [grid]: one axis that moves several scenario fields together.

    [grid.plant_scale]
    fields = ["plant.m1", "plant.m2", "plant.Im1", "plant.Im2"]
    scale = [0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3]

is one axis, ``plant_scale``, of seven values; at each, every field is that value times the field's
value in the base scenario (with [set] applied).  A ``plant.*`` field the base does not set is the
model's parameter of the same name (the plant is the model until [plant] says otherwise), so the
axis above is a plant-model mismatch of -30 % to +30 % on the masses and inertias.  The axis is a
column of the sweep's tables and can be a heat map's or a curve's x, like any other grid field.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..scenarios.tables import Table, is_number

#: The keys of a linked axis's table.
LINKED_KEYS = ("fields", "scale")


def is_linked(value: object) -> bool:
    """Whether a [grid] entry is a linked axis (a table with ``fields``), not a range."""
    return isinstance(value, dict) and "fields" in value


@dataclass(frozen=True)
class LinkedAxis:
    """A [grid] axis that scales several fields together (e.g. plant.m1 and plant.m2) by one factor per point."""

    name: str
    base_values: dict  # field -> its value in the base scenario
    scales: tuple[float, ...]

    def overrides(self, scale: float) -> dict:
        """The fields' values at one point of the axis."""
        return {k: scale * v for k, v in self.base_values.items()}


def base_value(base_dict: dict, key: str) -> object:
    """The value of dotted ``key`` in the base scenario's dict; a ``plant.X`` it lacks is
    ``parameters.X``; None when the base has no such value."""
    node: object = base_dict
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            node = None
            break
        node = node[part]
    if node is None and key.startswith("plant."):
        node = base_dict.get("parameters", {}).get(key.removeprefix("plant."))
    return node


def read_linked(grid: Table, name: str, base_dict: dict) -> LinkedAxis:
    """The linked axis ``name`` of the [grid] table (its ``fields`` and ``scale``), each field's base value read
    from ``base_dict``."""
    t = grid.child(grid.data[name], f"[grid.{name}]", LINKED_KEYS)
    fields = t.array("fields", example='["plant.m1", "plant.m2"]')
    if not fields or not all(isinstance(f, str) for f in fields):
        raise t.fail("fields", 'must be a non-empty array of dotted keys, e.g. fields = ["plant.m1", "plant.m2"]',
                     fields)
    scales = t.array("scale", example="[0.9, 1.0, 1.1]")
    if not scales or not all(is_number(s) for s in scales):
        raise t.fail("scale", "must be a non-empty array of numbers, e.g. scale = [0.9, 1.0, 1.1]", scales)
    values = {}
    for f in fields:
        v = base_value(base_dict, f)
        if not is_number(v):
            raise t.fail("fields", f"'{f}' has no numeric value in the base scenario to scale; give fields such "
                                   "as plant.m1 or gains.k1", fields)
        values[f] = float(v)  # type: ignore[arg-type]
    return LinkedAxis(name, values, tuple(float(s) for s in scales))
