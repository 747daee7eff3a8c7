"""The kinematic tracking laws a chain has: one registry of law modules (issues 9, 18).

Every law supplies the dynamic layer (52) with eta_c and its exact derivative; the laws differ
in what they track, in their own states xi and in how many reference derivatives they need:

==========  =================================  =========  ===========  ======================
law         for                                states xi  ref order K  tracked point
==========  =================================  =========  ===========  ======================
paper       N = 2, hinge on robot 1's axle     none       2            P2 (25)-(46)
flat        every on-axle chain, N = 1..4      N          N + 1        P_N (flat_law.py)
lookahead   off-axle chains (their only law),  none       2            P1 + ell h(theta_1)
            on-axle N = 3, 4 (second law),
            on-axle N >= 5 (their only law)
==========  =================================  =========  ===========  ======================

Each law module of :data:`LAW_MODULES` supplies itself: ``NAME``, ``holds(model)`` (where it is
derived), ``skipped(model)`` (why not, where it would apply but is not derived; else None) and
``tracking_law(model)``, a :class:`~.law_description.TrackingLaw` with its
expressions and its description for the runtime (gains, defaults, shorthands, conditions, cross
term: law_description.py).  A new law is a new module in this tuple; nothing else names it.

The paper's law is emitted as before (``eta_c``, ``eta_c_dot``, ``T_alpha``, ``f_eta``, ...:
the regression anchors stay bit-identical); every other law ``L`` as ``L_eta_c(q, xi, ref, k, p)``,
``L_xi_dot(q, xi, ref, k, p)`` (when it has states), ``L_eta_c_dot(q, eta, xi, ref, k, p)``,
``L_output(q, k, p)`` (the tracked point), where the configuration along the reference is
algebraic ``L_ideal(ref, p)`` = [q; xi] on the reference (flat_reference.py), and one
``L_gains_from_<shorthand>(<shorthand>)`` per shorthand.  Only the paper's law has the cross term
-T_alpha^T f_eta of (52): the others are exact input-output linearisations, whose error dynamics
need no Lyapunov coupling to the dynamic layer.
"""

from __future__ import annotations

from ..description.chain import ChainModel
from . import flat_law, lookahead_law, paper_law
from .flat_reference import reference_symbols
from .law_description import TrackingLaw
from .trailer_dynamics import trailer_zero_dynamics

#: The law modules, in the order of preference: a model's default law is the first that holds.
LAW_MODULES = (paper_law, flat_law, lookahead_law)

#: What every module of LAW_MODULES defines (tests/test_tracking_laws.py checks it).
LAW_INTERFACE = ("NAME", "ROLES", "SHORTHANDS", "holds", "skipped", "tracking_law")


def tracking_laws(model: ChainModel) -> dict[str, TrackingLaw]:
    """Every law ``model`` has, by name, its default first."""
    return {m.NAME: m.tracking_law(model) for m in LAW_MODULES if m.holds(model)}


def law_names(model: ChainModel) -> tuple[str, ...]:
    """Every law of ``model``, its default first (without deriving them)."""
    return tuple(m.NAME for m in LAW_MODULES if m.holds(model))


def skipped_laws(model: ChainModel) -> list[dict[str, str]]:
    """The manifest's ``skipped_laws``: laws that would apply to ``model`` but are not derived, and why
    (each law module's ``skipped(model)``)."""
    out = []
    for m in LAW_MODULES:
        if why := m.skipped(model):
            out.append({"name": m.NAME, "why": why})
    return out


def no_law_reason(model: ChainModel) -> str:
    """Why ``model`` has no tracking law at all (only when :func:`law_names` is empty)."""
    return trailer_zero_dynamics(model).conclusion


__all__ = ["TrackingLaw", "LAW_MODULES", "LAW_INTERFACE", "tracking_laws", "law_names", "skipped_laws", "no_law_reason",
           "reference_symbols"]
