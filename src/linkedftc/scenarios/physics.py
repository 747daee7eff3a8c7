"""The physics checks of a scenario, run after reading it (:func:`check_physics`, called by
:func:`~.scenario.load_scenario_dict` once every table is read and the ``Scenario`` built).

The physics is the loop layer's: whether the chain can follow the reference with bounded link
angles (:func:`linkedftc.loop.feasibility.link_angle_problem`), whether the trailers a law leaves
free can follow its turns (:mod:`linkedftc.loop.turning`) and whether, under torque limits,
the working wheels can hold the robots at rest against stuck motors
(:func:`linkedftc.loop.holding.unholdable_window`).  This module asks it and words a refusal in
the scenario's keys (a :class:`~linkedftc.errors.UsageError`: one line, exit 2).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from ..errors import UsageError
from ..loop.feasibility import LINK_ANGLE_LIMIT, link_angle_problem
from ..loop.holding import unholdable_window
from ..loop.turning import has_trailer_bound, steady_turn_bound, tightest_turn, trailer_problem
from ..model.generated import model_chain, model_manifest
from ..model.redundancy_offsets import OFF_AXLE, zeroed_offsets
from .loop_inputs import failure_schedule

if TYPE_CHECKING:  # for annotations: scenario.py calls this module (tests/test_layout.py)
    from .scenario import Scenario


def check_physics(sc: Scenario, origin: str) -> None:
    """Refuse a scenario that reads well but that no run could honour: a reference the chain
    cannot follow (:func:`check_feasible`, :func:`check_turns`), or stuck motors the limited wheels
    cannot hold (:func:`check_holdable`).  ``origin`` names the scenario in the message ("scenario paper.toml")."""
    check_feasible(sc, origin)
    check_turns(sc, origin)
    check_holdable(sc, origin)
    check_reach(sc, origin)


def check_reach(sc: Scenario, origin: str) -> None:
    """Refuse model parameters that set to 0 a hinge offset the model's redundancy rule for offsets rests on
    (linkedftc/model/redundancy_offsets.py): the bank and failures were judged with omega_1 reaching past it."""
    rule = model_manifest(sc.model).get("redundancy_rule", {})
    if rule.get("kind") != OFF_AXLE or not (zeroed := zeroed_offsets(rule, sc.parameter_dict())):
        return
    k = rule["reached"]
    raise UsageError(f"{origin}: parameters.{zeroed[0]} = 0: the redundancy rule (21) of model {sc.model!r} "
                     f"holds for {', '.join(rule['offsets'])} != 0 (omega_1 reaches robots 1..{k} through those "
                     f"hinges); give {zeroed[0]} a value other than 0, or derive a model with that hinge on the axle")


def check_feasible(sc: Scenario, origin: str) -> None:
    """Refuse a reference the chain cannot follow with bounded link angles: where the law's
    configuration along the reference is algebraic (its ``ideal`` function: the flat law),
    |theta_i - theta_{i+1}| < LINK_ANGLE_LIMIT at every grid time (10 dt, at most 10001 points)."""
    chain = model_chain(sc.model)
    law, kind = chain.law(sc.law), sc.reference.kind
    if "ideal" not in law.functions:
        return
    problem = link_angle_problem(law.name, sc.model, kind, sc.reference.params, sc.parameters, sc.duration, sc.dt)
    if problem is None:
        return
    t, link, angle = problem
    _, front, rear = chain.link_headings[link - 1]
    raise UsageError(f"{origin}: [reference] kind = {kind!r}: the chain cannot follow it: at t = {t:g} s link "
                     f"{link} would need |{front} - {rear}| = {angle:.4g} rad, beyond the limit "
                     f"{LINK_ANGLE_LIMIT:.4g} rad "
                     "(80 deg; a turn too tight for the chain at that speed); choose a wider or faster reference, "
                     "or shorter links")


def check_turns(sc: Scenario, origin: str) -> None:
    """Refuse a reference that turns tighter than the trailers of a law that leaves them free (its
    manifest's ``zero_dynamics``: the look-ahead law) can follow: where its tightest turn is below
    the steady bound (:func:`~linkedftc.loop.turning.steady_turn_bound`, the plant's geometry) and
    the kinematic closed loop from the scenario's start jack-knifes a link or backs a trailer within
    the run (:func:`~linkedftc.loop.turning.trailer_problem`).  ``allow_tight_turns = true`` lets it run."""
    if sc.allow_tight_turns or not has_trailer_bound(sc.model, sc.law):
        return
    gains = sc.gains.law_values
    bound = steady_turn_bound(sc.model, sc.law, gains, sc.plant_parameters)
    at, radius = tightest_turn(sc.reference.kind, tuple(sc.reference.params), sc.duration, sc.dt)
    if radius >= bound.radius:
        return
    q0 = tuple(sc.initial.values[:len(model_chain(sc.model).coordinates)])
    found = trailer_problem(sc.model, sc.law, sc.reference.kind, tuple(sc.reference.params), tuple(gains),
                            tuple(sc.parameters), tuple(sc.plant_parameters), q0, sc.duration)
    if found is None:  # tighter than a steady turn allows, but too briefly to fold or back a trailer
        return
    what = (f"robot {found.link + 1} would move backward from t = {found.time:.3g} s (link {found.link} then "
            "unstable: it drifts towards a jackknife)" if found.reverses else
            f"link {found.link} would jack-knife at t = {found.time:.3g} s")
    scale = math.ceil(bound.radius / radius * 1000) / 1000  # rounded up: the scaled reference clears the bound
    raise UsageError(f"{origin}: [reference] kind = {sc.reference.kind!r} turns at radius {radius:.4g} m "
                     f"(t = {at:g} s), tighter than the {sc.law} law's trailers can follow: a steady turn needs "
                     f">= {bound.radius:.4g} m (link {bound.link}, ell = {bound.ell:g} m), and {what}; scale "
                     f"the reference up (its radii x {scale:g}), use shorter links, or set allow_tight_turns = true "
                     "to simulate it anyway")


def check_holdable(sc: Scenario, origin: str) -> None:
    """Refuse [limits] with which the working wheels of a window cannot hold the robots at rest
    against its stuck motors (at the initial configuration)."""
    limits = sc.limits
    if limits is None or not any(f.stuck for f in sc.failures):
        return
    q0 = sc.initial.values[:len(model_chain(sc.model).coordinates)]
    found = unholdable_window(sc.model, sc.parameters, q0, failure_schedule(sc), min(limits.tau_max))
    if found is None:
        return
    i, need = found
    f = sc.failures[i]
    fix = "no torque of its working wheels can" if need == float("inf") else f"they need tau_max >= {need:.3g} N m to"
    raise UsageError(f"{origin}: [limits] tau_max = {min(limits.tau_max):g}: in [[failures]][{i}] the stuck "
                     f"motors ({', '.join(f'{w} at {v:g} N m' for w, v in f.stuck)}) push the robots and {fix} "
                     "hold them at rest; raise tau_max or lower the stuck torque")


__all__ = ["check_physics", "check_feasible", "check_turns", "check_holdable", "check_reach"]
