"""The paper's kinematic law (25)-(46) as a tracking law: how it describes itself (issue 18).

Its expressions come from kinematic.py and are emitted as the contract's own functions
(``eta_c``, ``eta_c_dot``, ``T_alpha``, ``f_eta``: functions.SPECS), so that the regression
anchors stay bit-identical; this module says what the runtime must know of it.  It is the only
law with the cross term -T_alpha^T f_eta of (52) (the Lyapunov coupling of its backstepping).
"""

from __future__ import annotations

import sympy as sp

from ..description import model as mdl
from ..description.chain import ChainModel
from .law_description import Condition, Gain, TrackingLaw

NAME = "paper"

#: Its functions are the contract's own (functions.SPECS): no ``paper_<role>`` is emitted.
ROLES: tuple[str, ...] = ()
#: It has no shorthand of its gains.
SHORTHANDS: tuple = ()


def holds(model: ChainModel) -> bool:
    """Where the derivation of (25)-(46) holds: two robots, the hinge on robot 1's axle."""
    return model.kinematic_law == NAME


def skipped(model: ChainModel) -> str | None:
    """Why the law is not derived for ``model`` although it would apply: never (where it holds, two robots,
    its closed forms are small)."""
    return None


def tracking_law(model: ChainModel) -> TrackingLaw:
    """The description of the paper's law for ``model`` (its expressions: derive.py, kinematic.py)."""
    gains = {"k1": Gain("", "k1 > 0 of (44): the rate of alpha_c1", 1.0),
             "k2": Gain("", "k2 > 0 of (45): the weight of v_d z3 in alpha_c2", 2),
             "k3": Gain("", "k3 > 0 of (45): the rate of z4 in alpha_c2", 0.5)}
    return TrackingLaw(
        NAME, "the paper's backstepping law (25)-(46) with the cross term -T_alpha^T f_eta of (52)",
        sp.zeros(0, 1), mdl.gains, mdl.ref, 2, {}, tracked_point=f"P{model.n_robots}",
        tracked_heading=model.theta[-1], gain_doc="k1, k2, k3 > 0 of (46)", equations="(25)-(46)",
        gain_info=gains, defaults={"k1": 1, "k2": 2, "k3": 0.5},
        conditions=(Condition("positive", ("k1", "k2", "k3")),), cross_term=True, error_cite="(25)",
        heading_error=True, applies="two robots, hinge on robot 1's axle (e = 0)",
        functions={"eta_c": "eta_c", "eta_c_dot": "eta_c_dot", "T_alpha": "T_alpha", "f_eta": "f_eta"})


__all__ = ["ROLES", "SHORTHANDS", "NAME", "holds", "skipped", "tracking_law"]
