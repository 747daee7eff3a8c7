"""The chain drawn to scale, for many instants at once: each robot's body and driven wheels,
each link and its hinge, and the true state of every wheel.

The positions come from the model's generated ``points(q, p)`` (P_i, C_i, the wheel contact
points W_ir, W_il and the hinges H_i; one mapped call for every instant), the orientations
from the headings theta_i in q, the sizes from the run's parameters p: the wheel track 2 b_i,
the wheel radius r_i (a wheel is drawn 2 r_i long), a_i = |P_i C_i| and the links' lengths
are the model's own.  Only the body's outline is a choice: a box between the wheels, from
0.4 b_i behind the axle to 0.4 b_i ahead of C_i, with a nose that shows where the robot heads.

Wheel states (19)-(20) and the partial faults of :mod:`linkedftc.scenarios.faults`:
healthy (sigma_j = 1, full effectiveness), partial (a working wheel that delivers a fraction
of its command), failed (sigma_j = 0) and stuck (failed, delivering a constant torque).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from ..model.generated import load_model

if TYPE_CHECKING:
    from ..scenarios.scenario import Scenario

#: Wheel state code -> (name, colour), in code order.
WHEEL_STATES = (("healthy", "#2ca02c"), ("partial", "#ff9f1c"), ("failed", "#d62728"), ("stuck", "#7b2cbf"))
HEALTHY, PARTIAL, FAILED, STUCK = range(4)
#: The body's outline, in units of the half wheel track b_i (see the module's docstring).
BODY_OVERHANG = 0.4
#: A wheel's width, in units of its radius.
WHEEL_WIDTH = 0.7


def points_at(model: str, q: np.ndarray, p) -> tuple[tuple[str, ...], np.ndarray]:
    """(names, xy): the chain's named points at the rows of ``q`` (n x n_q), ``xy`` of shape
    (n, n_points, 2), from one mapped call of the generated ``points(q, p)``."""
    gm = load_model(model)
    names = gm.chain.points
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if not len(q):
        return names, np.zeros((0, len(names), 2))
    out = np.asarray(gm["points"].map(len(q))(q.T, np.asarray(p, dtype=float)))
    return names, np.transpose(out.reshape(2, len(q), len(names)), (1, 2, 0))


def _box(centre: np.ndarray, heading: np.ndarray, ahead: np.ndarray, behind: np.ndarray,
         half_width: np.ndarray | float) -> np.ndarray:
    """Rectangles (n, 4, 2) about ``centre`` (n, 2), from ``behind`` to ``ahead`` along the heading
    (angles, n) and ``half_width`` across it (each broadcast against n)."""
    h = np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    nrm = np.stack([-h[:, 1], h[:, 0]], axis=-1)
    along = np.stack([-behind, ahead, ahead, -behind], axis=-1)[..., None]  # (n, 4, 1)
    across = (np.array([-1.0, -1.0, 1.0, 1.0]) * np.asarray(half_width)[..., None])[..., None]
    return centre[:, None, :] + along * h[:, None, :] + across * nrm[:, None, :]


@dataclass(frozen=True)
class ChainShapes:
    """The chain at n instants: ``bodies`` (n, 2N, k, 2: each robot's body box, then its nose,
    padded to k vertices), ``wheels`` (n, 2N, 4, 2, in the order of the model's wheels),
    ``links`` (n, N-1, 2, 2: hinge H_i to P_{i+1}), ``hinges`` (n, N-1, 2) and ``points``
    (name -> (n, 2))."""

    bodies: np.ndarray
    wheels: np.ndarray
    links: np.ndarray
    hinges: np.ndarray
    points: dict[str, np.ndarray]

    @cached_property
    def extent(self) -> np.ndarray:
        """(n, 2, 2): per instant, the lower-left and upper-right corners of the whole chain."""
        every = np.concatenate([self.bodies.reshape(len(self.bodies), -1, 2),
                                self.wheels.reshape(len(self.wheels), -1, 2)], axis=1)
        return np.stack([every.min(axis=1), every.max(axis=1)], axis=1)


def chain_shapes(chain, model: str, q: np.ndarray, params: dict[str, float]) -> ChainShapes:
    """The outlines of every robot, wheel and link of ``chain`` at the rows of ``q``, drawn to
    the scale of ``params`` (name -> value: the run's p)."""
    names, xy = points_at(model, q, list(params.values()))
    pts = {n: xy[:, k] for k, n in enumerate(names)}
    coords = chain.coordinates
    bodies, noses, wheels = [], [], {}
    for i in range(1, chain.n_robots + 1):
        robot = chain.robot(i)
        theta = q[:, coords.index(robot["heading"])]
        a, b, r = (float(params[robot[k]]) for k in ("a", "b", "r"))
        half_wheel = 0.5 * WHEEL_WIDTH * r
        P = pts[robot["axle_point"]]
        front, back, half = a + BODY_OVERHANG * b, BODY_OVERHANG * b, max(b - 1.6 * half_wheel, 0.3 * b)
        bodies.append(_box(P, theta, np.full(len(q), front), np.full(len(q), back), np.full(len(q), half)))
        tip, base, wide = 0.92 * front, -0.5 * back, 0.28 * half  # an arrow along the heading
        h = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
        nrm = np.stack([-h[:, 1], h[:, 0]], axis=-1)
        nose = np.stack([P + tip * h, P + base * h + wide * nrm, P + base * h - wide * nrm, P + tip * h], axis=1)
        noses.append(nose)
        for wheel, point in zip(robot["wheels"], robot["wheel_points"], strict=True):
            wheels[wheel] = _box(pts[point], theta, np.full(len(q), r), np.full(len(q), r), half_wheel)
    links, hinges = [], []
    for k in chain.links:
        H, rear = pts[k["hinge_point"]], pts[chain.robot(int(k["rear"]))["axle_point"]]
        links.append(np.stack([H, rear], axis=1))
        hinges.append(H)
    n = len(q)
    return ChainShapes(
        bodies=np.stack(bodies + noses, axis=1),
        wheels=np.stack([wheels[w] for w in chain.wheels], axis=1),
        links=np.stack(links, axis=1) if links else np.zeros((n, 0, 2, 2)),
        hinges=np.stack(hinges, axis=1) if hinges else np.zeros((n, 0, 2)),
        points=pts,
    )


def wheel_states(scenario: Scenario, window: np.ndarray) -> np.ndarray:
    """(n, n_wheels) state codes (:data:`WHEEL_STATES`) of the true wheels, given for each
    instant the 0-based index of the failure window in force (``true_pattern_at``)."""
    table = []
    for f in scenario.failures:
        eff, stuck = dict(f.effectiveness), dict(f.stuck)
        row = []
        for wheel, s in zip(f.pattern.wheels, f.pattern.sigma, strict=True):
            if s == 0:
                row.append(STUCK if wheel in stuck else FAILED)
            else:
                row.append(PARTIAL if eff.get(wheel, 1.0) < 1.0 else HEALTHY)
        table.append(row)
    return np.asarray(table, dtype=int)[np.asarray(window, dtype=int)]


def driven_wheels(scenario: Scenario, active_law: np.ndarray) -> np.ndarray:
    """(n, n_wheels) booleans: the wheels that the law in force drives, the 1 digits of its
    pattern sigma_(k) in the bank (``active_law``: 1-based k; 0, no law: none)."""
    n_wheels = len(scenario.bank[0].sigma)
    table = np.vstack([np.zeros(n_wheels, dtype=bool), np.array([p.sigma for p in scenario.bank], dtype=bool)])
    return table[np.clip(np.asarray(active_law, dtype=int), 0, len(scenario.bank))]
