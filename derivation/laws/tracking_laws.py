"""The kinematic tracking laws a chain has, as the expressions :mod:`..emission.emit` writes (issue 9).

Every law supplies the dynamic layer (52) with eta_c and its exact derivative; the laws differ
in what they track, in their own states xi and in how many reference derivatives they need:

==========  =================================  =========  ===========  ======================
law         for                                states xi  ref order K  tracked point
==========  =================================  =========  ===========  ======================
paper       N = 2, hinge on robot 1's axle     none       2            P2 (25)-(46)
flat        every on-axle chain, N = 1..4      N          N + 1        P_N (flat_law.py)
lookahead   every chain: off-axle (default),   none       2            P1 + ell h(theta_1)
            on-axle N >= 3 (second law)
==========  =================================  =========  ===========  ======================

Which laws a model has is the registry ``LAWS`` (name, whether it applies, how it is derived), in
the order a model lists them after the paper's: its first applicable law is its default.  The
look-ahead law is not offered to the on-axle N <= 2 models (they keep the paper's and the flat law,
their generated/ unchanged); its zero dynamics (trailer_dynamics.py) are written to the manifest,
and a chain whose trailers would not be stable in forward motion gets no look-ahead law (the
reason is the manifest's ``kinematic_law_reason`` when it has no law at all).

The paper's law is emitted as before (``eta_c``, ``eta_c_dot``, ``T_alpha``, ``f_eta``, ...:
the regression anchors stay bit-identical); every other law ``L`` as ``L_eta_c(q, xi, ref, k, p)``,
``L_xi_dot(q, xi, ref, k, p)`` (when it has states), ``L_eta_c_dot(q, eta, xi, ref, k, p)``,
``L_output(q, k, p)`` (the tracked point) and, where the configuration along the reference
is algebraic, ``L_ideal(ref, p)`` = [q; xi] on the reference (flat_reference.py).  Only the
paper's law has the cross term -T_alpha^T f_eta of (52): the others are exact input-output
linearisations, whose error dynamics need no Lyapunov coupling to the dynamic layer.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import sympy as sp

from ..description.chain import ChainModel
from .flat_law import derive_flat_law
from .flat_reference import ideal_configuration, reference_symbols
from .lookahead_law import derive_lookahead_law
from .trailer_dynamics import trailer_zero_dynamics


@dataclass(frozen=True)
class TrackingLaw:
    """One law's expressions and what the manifest says of it."""

    name: str
    doc: str
    xi: sp.Matrix  # the law's states (0 rows: none)
    gains: sp.Matrix  # its gain inputs k
    ref: sp.Matrix  # its reference signals (5 + 2 K)
    ref_order: int
    exprs: dict[str, sp.Matrix] = field(repr=False)  # eta_c, eta_c_dot, xi_dot, output, ideal
    tracked_point: str = ""
    tracked_heading: sp.Symbol | None = None  # the heading of the robot whose point is tracked
    gain_doc: str = ""
    equations: str = ""
    zero_dynamics: tuple[dict, ...] = ()  # per link: what trails behind the tracked point (manifest)
    zero_dynamics_text: str = ""
    structured: bool = False  # built as shared graphs: emitted without SymPy's cse (to_casadi.py)


def _flat(model: ChainModel) -> TrackingLaw:
    law = derive_flat_law(model)
    N = model.n_robots
    exprs = {"eta_c": law["eta_c"], "xi_dot": law["xi_dot"], "eta_c_dot": law["eta_c_dot"],
             "output": model.q[:2, 0]}
    ideal = ideal_configuration(model, N + 1)
    exprs["ideal"] = ideal["q"].col_join(sp.Matrix(ideal["xi"]))
    return TrackingLaw(
        "flat", f"dynamic feedback linearisation of the flat output P{N}: {N} integrators on v_{N}, "
        f"error dynamics e^({N + 1}) + kappa_{N} e^({N}) + ... + kappa_0 e = 0", law["xi"], law["gains"],
        law["ref"], N + 1, exprs, tracked_point=f"P{N}", tracked_heading=model.theta[-1],
        gain_doc=f"kappa_0..kappa_{N}: s^{N + 1} + kappa_{N} s^{N} + ... + kappa_0 must be Hurwitz",
        equations="flat_law.py (*)")


def _lookahead(model: ChainModel) -> TrackingLaw:
    law = derive_lookahead_law(model)
    zd = trailer_zero_dynamics(model)
    exprs = {"eta_c": law["eta_c"], "eta_c_dot": law["eta_c_dot"], "output": law["output"]}
    N = model.n_robots
    trail = f"robots 2..{N} trail" if N > 2 else "robot 2 trails" if N == 2 else ""
    return TrackingLaw(
        "lookahead", "static feedback linearisation of the look-ahead point P1 + ell h(theta_1) of the front "
        f"robot: e_dot = -kappa0 e; {trail} (trailer_dynamics.py)".rstrip("; "), law["xi"], law["gains"],
        law["ref"], 2, exprs, tracked_point="P1 + ell h(theta1)", tracked_heading=model.theta[0],
        gain_doc="kappa0 > 0: the error's rate; ell > 0 (m): the look-ahead distance ahead of P1",
        equations="lookahead_law.py", zero_dynamics=tuple(lk.entry(model) for lk in zd.links),
        zero_dynamics_text=zd.conclusion, structured=model.n_robots > 2)


#: The flat law is derived for on-axle chains of at most this many robots: its reference order N + 1 and
#: its closed forms grow steeply (measured in docs/choices.md, "The structured route": 229 s of the 18.5 min
#: of chain-5); longer chains get the look-ahead law of every chain (issue 19.5) instead.
FLAT_MAX_ROBOTS = 4


def flat_applies(model: ChainModel) -> bool:
    return model.on_axle and model.n_robots <= FLAT_MAX_ROBOTS


def skipped_laws(model: ChainModel) -> list[dict[str, str]]:
    """The manifest's ``skipped_laws``: laws that would apply to ``model`` but are not derived, and why."""
    if model.on_axle and model.n_robots > FLAT_MAX_ROBOTS:
        return [{"name": "flat", "why": f"the flat law is derived for chains of at most {FLAT_MAX_ROBOTS} robots (its "
                 f"cost grows steeply with N: reference order N + 1 = {model.n_robots + 1}); longer chains "
                 "get the look-ahead law of every chain (issue 19.5)"}]
    return []


def _lookahead_applies(model: ChainModel) -> bool:
    return (not model.on_axle or model.n_robots >= 3) and trailer_zero_dynamics(model).valid


#: The laws other than the paper's: (name, whether ``model`` has it, its derivation), in the order a
#: model lists them.
LAWS: tuple[tuple[str, Callable[[ChainModel], bool], Callable[[ChainModel], TrackingLaw]], ...] = (
    ("flat", flat_applies, _flat),
    ("lookahead", _lookahead_applies, _lookahead),
)


def tracking_laws(model: ChainModel) -> dict[str, TrackingLaw]:
    """The laws other than the paper's that ``model`` has, by name."""
    return {name: build(model) for name, applies, build in LAWS if applies(model)}


def law_names(model: ChainModel) -> tuple[str, ...]:
    """Every law of ``model``, its default first: the paper's where it holds."""
    others = tuple(name for name, applies, _ in LAWS if applies(model))
    return (("paper",) if model.kinematic_law == "paper" else ()) + others


def no_law_reason(model: ChainModel) -> str:
    """Why ``model`` has no tracking law at all (only when :func:`law_names` is empty)."""
    return trailer_zero_dynamics(model).conclusion


__all__ = ["TrackingLaw", "tracking_laws", "skipped_laws", "FLAT_MAX_ROBOTS", "law_names", "no_law_reason",
           "reference_symbols"]
