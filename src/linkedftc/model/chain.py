"""The chain a model describes, as its manifest carries it (``chain``, ``measured_signals``).

N robots, robot 1 in front, each with two driven wheels; link i is fixed to robot i+1 and
hinged on robot i.  Coordinates q = [x, y, theta_N, ..., theta_1] with (x, y) = P_N, the
tracked point; quasi-velocities eta = [v_N, omega_1]; the wheels, robot 1 first, in the order
of tau, u and sigma (19)-(20); the measured signals are q then eta.  Every size, name and
unit the runtime uses is read from here, never written in the runtime.

:func:`chain_problem` checks the shape of a manifest's chain, so that a broken one is named
in one line by :func:`linkedftc.model.generated.read_manifest`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .laws import Law, laws_problem

#: What each entry of the manifest's ``chain`` must be (lists: of strings).
_LISTS = ("coordinates", "coordinate_units", "eta", "eta_units", "wheels", "torques", "points")


@dataclass(frozen=True)
class Chain:
    """The facts of one model's chain; built by :meth:`from_manifest` from a checked manifest."""

    model: str
    n_robots: int
    coordinates: tuple[str, ...]
    coordinate_units: tuple[str, ...]
    eta: tuple[str, ...]
    eta_units: tuple[str, ...]
    wheels: tuple[str, ...]
    torques: tuple[str, ...]
    measured_signals: tuple[str, ...]
    points: tuple[str, ...]
    tracked_point: str
    kinematic_law: str | None
    kinematic_law_reason: str
    torque_unit: str
    robot_parameters: tuple[dict[str, Any], ...] = field(repr=False, compare=False)
    links: tuple[dict[str, Any], ...] = field(repr=False, compare=False)
    #: The kinematic tracking laws (the manifest's kinematic_laws), the default first.
    laws: tuple[Law, ...] = field(default=(), repr=False, compare=False)

    @classmethod
    def from_manifest(cls, manifest: dict[str, Any]) -> Chain:
        """The chain described by a checked manifest (its ``chain``, ``measured_signals`` and ``kinematic_laws``)."""
        c = manifest["chain"]
        return cls(str(manifest.get("model", "?")), c["robots"], *(tuple(c[k]) for k in _LISTS[:6]),  # type: ignore[arg-type, call-arg]
                   tuple(manifest["measured_signals"]), tuple(c["points"]), c["tracked_point"], c["kinematic_law"],
                   c["kinematic_law_reason"], c["torque_unit"], tuple(c["robot_parameters"]), tuple(c["links"]),
                   tuple(Law.from_entry(e) for e in manifest["kinematic_laws"]))

    @property
    def law_names(self) -> tuple[str, ...]:
        """The names of the chain's kinematic tracking laws, the default first."""
        return tuple(law.name for law in self.laws)

    def law(self, name: str | None = None) -> Law:
        """The law ``name`` (None: the model's default, its first)."""
        if name is None:
            return self.laws[0]
        return self.laws[self.law_names.index(name)]

    def tracks_q(self, law: Law) -> bool:
        """Whether ``law`` tracks P_N = (x, y) of q (else the point its ``output`` function gives)."""
        return law.tracked_point == self.tracked_point

    @property
    def signal_units(self) -> dict[str, str]:
        """The unit of each measured signal."""
        return dict(zip(self.measured_signals, self.coordinate_units + self.eta_units, strict=True))

    def robot(self, robot: int) -> dict[str, Any]:
        """Robot ``robot``'s entry of the manifest (heading, wheels, points, parameters)."""
        return self.robot_parameters[robot - 1]

    def heading(self, robot: int) -> str:
        """The name of robot ``robot``'s heading theta_i in q."""
        return str(self.robot(robot)["heading"])

    @property
    def tracked_heading(self) -> str:
        """theta_N: the heading of the robot whose point P_N = (x, y) tracks the reference."""
        return self.heading(self.n_robots)

    def wheels_of(self, robot: int) -> tuple[str, ...]:
        """Robot ``robot``'s wheels (right, left), as sigma names them."""
        return tuple(self.robot(robot)["wheels"])

    def hinge_point(self, link: int) -> str:
        """The name of link ``link``'s hinge H_i in the points."""
        return str(self.links[link - 1]["hinge_point"])

    @property
    def link_headings(self) -> tuple[tuple[int, str, str], ...]:
        """(link, heading of the robot in front, heading of the robot behind), for each link."""
        return tuple((int(k["link"]), self.heading(int(k["front"])), self.heading(int(k["rear"]))) for k in self.links)

    def law_problem(self) -> str | None:
        """Why no tracking law can run this model (None when it has one)."""
        if self.laws:
            return None
        return f"no tracking law for this model: {self.kinematic_law_reason}"


def _names(value: object, n: int | None = None) -> bool:
    return (isinstance(value, list) and all(isinstance(v, str) and v for v in value)
            and (n is None or len(value) == n))


def chain_problem(m: dict[str, Any]) -> str | None:
    """What is wrong with ``chain`` and ``measured_signals`` of a manifest (None when usable)."""
    c = m.get("chain")
    if not isinstance(c, dict):
        return "no 'chain' entry (the robots, coordinates, wheels and points of the model)"
    n = c.get("robots")
    if not (isinstance(n, int) and not isinstance(n, bool) and n >= 1):
        return f"'chain' robots = {n!r}, not a number of robots >= 1"
    sizes = {"coordinates": n + 2, "coordinate_units": n + 2, "wheels": 2 * n, "torques": 2 * n}
    for key in _LISTS:
        if not _names(c.get(key), sizes.get(key)):
            size = f" of {sizes[key]}" if key in sizes else ""
            return f"'chain' {key} must be a list{size} names for {n} robots"
    if len(c["eta_units"]) != len(c["eta"]) or len(set(c["wheels"])) != 2 * n:
        return "'chain' eta_units must give one unit per name of eta, and wheels distinct names"
    if m.get("measured_signals") != [*c["coordinates"], *c["eta"]]:
        return "'measured_signals' must list the chain's coordinates, then eta"
    if c.get("tracked_point") not in c["points"]:
        return f"'chain' tracked_point {c.get('tracked_point')!r} is not one of its points"
    if (why := laws_problem(m)) is not None:
        return why
    if c.get("kinematic_law") not in (None, *(e["name"] for e in m["kinematic_laws"])) \
            or not isinstance(c.get("kinematic_law_reason"), str):
        return "'chain' kinematic_law must be one of its kinematic_laws or null, with a kinematic_law_reason string"
    if not isinstance(c.get("torque_unit"), str):
        return "'chain' torque_unit must be a string (the unit of tau)"
    robots, links = c.get("robot_parameters"), c.get("links")
    if not (isinstance(robots, list) and len(robots) == n and all(isinstance(r, dict) for r in robots)):
        return f"'chain' robot_parameters must hold one entry per robot ({n})"
    points, headings = set(c["points"]), c["coordinates"][2:]
    for i, r in enumerate(robots, 1):
        named = [r.get("axle_point"), r.get("centre_point"), *(r.get("wheel_points") or [None])]
        if r.get("heading") not in headings or not _names(r.get("wheels"), 2) \
                or not set(r["wheels"]) <= set(c["wheels"]) or not all(p in points for p in named):
            return (f"'chain' robot_parameters[{i}] needs its heading (one of the coordinates), its two wheels "
                    "and its axle_point, centre_point and wheel_points (names of 'points')")
    if sorted(r["heading"] for r in robots) != sorted(headings) or \
            sorted(w for r in robots for w in r["wheels"]) != sorted(c["wheels"]):
        return "'chain' robot_parameters must share out the headings and the wheels, each to one robot"
    if not (isinstance(links, list) and len(links) == n - 1 and all(
            isinstance(k, dict) and k.get("link") == i and k.get("front") == i and k.get("rear") == i + 1
            and k.get("hinge_point") in points for i, k in enumerate(links, 1))):
        return f"'chain' links must hold {n - 1} entries {{link: i, front: i, rear: i + 1, hinge_point}}"
    return None
