"""How a tracking law describes itself to the runtime: the manifest's ``kinematic_laws`` entry.

Each law module (paper_law.py, flat_law.py, lookahead_law.py, registered in tracking_laws.py)
returns a :class:`TrackingLaw`: its expressions by role (emitted as ``<law>_<role>``) and what the
runtime must know to run it without knowing its name:

* its gains (:class:`Gain`: unit, meaning, an example value) and the [gains] a scenario starts
  from when it switches to the law (``defaults``);
* its shorthands (:class:`Shorthand`): one value that stands for all its gains, e.g. the flat
  law's ``pole``; the map from the value to the gains is an expression, emitted as the function
  ``<law>_gains_from_<shorthand>`` that the runtime calls;
* its validity conditions (:class:`Condition`), of the kinds the runtime checks generically
  (``positive``, ``hurwitz``: linkedftc/model/laws.py, CONDITION_KINDS), and the chains it is
  derived for (``applies``; a law is emitted only where it holds);
* whether it has the cross term -T_alpha^T f_eta of (52) (then its functions T_alpha and f_eta),
  and how its error is written in figures (``error_cite``, ``heading_error``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp


@dataclass(frozen=True)
class Gain:
    """What the runtime says of one gain: its unit, what it is, a value for examples in messages."""

    unit: str
    doc: str
    example: float = 1.0  # written as given (1 or 1.0) in the messages


@dataclass(frozen=True)
class Shorthand:
    """One value (``symbols``: its numbers) that stands for all the law's gains (``gains``, in terms
    of ``symbols``); each number ``> gt`` when ``gt`` is given."""

    name: str
    symbols: sp.Matrix
    gains: sp.Matrix
    unit: str
    doc: str
    example: float | tuple[float, ...]
    gt: float | None = None

    @property
    def role(self) -> str:
        """The role of its function among the law's (emitted as ``<law>_gains_from_<name>``)."""
        return f"gains_from_{self.name}"


@dataclass(frozen=True)
class Condition:
    """A validity condition of ``kind`` (``positive``, ``hurwitz``) on the gains ``gains`` (in order)."""

    kind: str
    gains: tuple[str, ...]
    hint: str = ""  # a fix for gains that fail it, for the runtime's message


@dataclass(frozen=True)
class TrackingLaw:
    """One law's expressions and what the manifest says of it."""

    name: str
    doc: str
    xi: sp.Matrix  # the law's states (0 rows: none)
    gains: sp.Matrix  # its gain inputs k
    ref: sp.Matrix  # its reference signals (5 + 2 K)
    ref_order: int
    exprs: dict[str, sp.Matrix] = field(repr=False)  # role -> expression: eta_c, eta_c_dot, xi_dot, output, ideal
    tracked_point: str = ""
    tracked_heading: sp.Symbol | None = None  # the heading of the robot whose point is tracked
    gain_doc: str = ""
    equations: str = ""
    gain_info: dict[str, Gain] = field(default_factory=dict)  # gain name -> its description
    defaults: dict[str, object] = field(default_factory=dict)  # the [gains] a new scenario starts from
    shorthands: tuple[Shorthand, ...] = ()
    conditions: tuple[Condition, ...] = ()
    cross_term: bool = False
    error_cite: str = ""
    heading_error: bool = True
    applies: str = ""
    #: role -> function name where the law's functions are emitted elsewhere (the paper's: SPECS).
    functions: dict[str, str] | None = None
    zero_dynamics: tuple[dict, ...] = ()  # per link: what trails behind the tracked point (manifest)
    zero_dynamics_text: str = ""
    structured: bool = False  # built as shared graphs: emitted without SymPy's cse (to_casadi.py)

    @property
    def roles(self) -> dict[str, sp.Matrix]:
        """Every expression the law emits, by role: ``exprs`` and one per shorthand."""
        return {**self.exprs, **{s.role: s.gains for s in self.shorthands}}

    def function_names(self) -> dict[str, str]:
        """role -> the name of the function emitted for it."""
        if self.functions is not None:
            return {**self.functions, **{s.role: f"{self.name}_{s.role}" for s in self.shorthands}}
        return {role: f"{self.name}_{role}" for role in self.roles}

    def describe(self) -> dict:
        """The manifest's ``kinematic_laws`` entry of the law."""
        names = [str(k) for k in self.gains]
        missing = [k for k in names if k not in self.gain_info]
        if missing:
            raise ValueError(f"law {self.name!r}: gains {missing} are not described")
        return {
            "name": self.name, "doc": self.doc, "functions": self.function_names(), "gains": names,
            "states": [str(x) for x in self.xi], "ref_order": self.ref_order, "tracked_point": self.tracked_point,
            "tracked_heading": str(self.tracked_heading), "cross_term": self.cross_term,
            "gain_doc": self.gain_doc, "equations": self.equations, "applies": self.applies,
            "gain_info": [{"name": k, "unit": self.gain_info[k].unit, "doc": self.gain_info[k].doc,
                           "example": self.gain_info[k].example} for k in names],
            "defaults": dict(self.defaults),
            "shorthands": [{"name": s.name, "size": s.symbols.rows, "unit": s.unit, "doc": s.doc, "role": s.role,
                            "example": list(s.example) if isinstance(s.example, tuple) else s.example, "gt": s.gt}
                           for s in self.shorthands],
            "conditions": [{"kind": c.kind, "gains": list(c.gains), "hint": c.hint} for c in self.conditions],
            "error": {"cite": self.error_cite, "heading": self.heading_error},
        } | ({"zero_dynamics": {"links": list(self.zero_dynamics), "conclusion": self.zero_dynamics_text}}
             if self.zero_dynamics_text else {})


__all__ = ["TrackingLaw", "Gain", "Shorthand", "Condition"]
