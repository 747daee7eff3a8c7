"""Zero dynamics of the look-ahead law, link by link (issue 19 item 5): what the trailers do while
the look-ahead point of robot 1 follows its path exactly (lookahead_law.py).

States left: psi = theta_1 - theta_d and the link angles phi_1 .. phi_{N-1}.  With y on its path
the law commands u = (v_d cos psi, -v_d sin psi / ell), so

    psi_dot = -(v_d / ell) sin psi - omega_d,
    phi_i_dot = omega_i - omega_{i+1} = omega_i - (sin(phi_i) v_i - e_i cos(phi_i) omega_i) / d_i,

with (v_i, omega_i) of robot i from the recursion of lookahead_law.py.  Robot i's motion depends on
psi, phi_1 .. phi_{i-1} only: the system is a cascade (lower triangular Jacobian), and each link's
own slope is, exactly and everywhere,

    d phi_i_dot / d phi_i = -(cos(phi_i) v_i + e_i sin(phi_i) omega_i) / d_i = -v_{i+1} / d_i,

so trailer i+1's relative angle is stable exactly while robot i+1 moves forward (v_{i+1} > 0), for
a hinge offset e_i of either sign and on the axle (e_i = 0) alike; backward it jack-knifes.

Straight line (omega_d = 0): psi = phi = 0 is an equilibrium with eigenvalues -v_d / ell and
-v_d / d_i: stable for forward motion (v_d > 0), unstable backward.

Circle (constant v_d, omega_d; the look-ahead point's path has radius R = v_d / omega_d): the
equilibrium that continues the straight line has sin psi = -ell / R and P_i on circles of radii

    R_1^2 = R^2 - ell^2,    R_{i+1}^2 = R_i^2 + e_i^2 - d_i^2

(the hinge H_i is at distance sqrt(R_i^2 + e_i^2) from the centre and sqrt(R_{i+1}^2 + d_i^2) too),
with eigenvalues -omega_d R_1 / ell and -omega_d R_{i+1} / d_i (R_i with the sign of R): stable
forward, and it exists only while every R_{i+1}^2 > 0: the tightest steady turn of the point is
R_min^2 = ell^2 + max_i sum_{j <= i} (d_j^2 - e_j^2).  tests/test_offset_chain_law.py checks both
against a numeric linearisation of the closed loop.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import sympy as sp

from ..description.chain import ChainModel
from ..description.model import omega_d, v_d
from .lookahead_law import chain_velocities, ell, free_symbols, next_velocity


@dataclass(frozen=True)
class LinkZeroDynamics:
    """Link i's relative angle phi_i under the look-ahead law."""

    link: int
    offset: str               # e_i's parameter name, or "0" on the axle
    slope: sp.Expr            # d phi_i_dot / d phi_i = -v_{i+1} / d_i
    straight: sp.Expr         # its eigenvalue on a straight line: -v_d / d_i
    radius_squared: sp.Expr   # R_{i+1}^2 of robot i+1's steady circle, in R_1^2
    condition: str

    def entry(self, model: ChainModel) -> dict:
        """The manifest's record of this link (defaults: the value at the model's default parameters)."""
        at = {p.symbol: p.default for p in model.declarations}
        need = -float(self.radius_squared.subs(at).subs(sp.Symbol("R_1", real=True), 0))
        i = self.link
        return {"link": i, "offset": self.offset, "state": f"phi_{i} = theta{i} - theta{i + 1}",
                "slope": f"{sp.sstr(self.slope)} = -v{i + 1}/{sp.sstr(-v_d / self.straight)}",
                "straight_line_eigenvalue": sp.sstr(self.straight),
                "steady_circle_radius_squared": sp.sstr(self.radius_squared),
                # the tightest steady circle of P_1 for which robot i+1 still has one, at the defaults
                "min_radius_P1_m": round(max(need, 0.0) ** 0.5, 6),
                "condition": self.condition}


@dataclass(frozen=True)
class TrailerDynamics:
    states: sp.Matrix          # [psi, phi_1, ..., phi_{N-1}]
    rates: sp.Matrix           # their rates on the path, in the states, v_d, omega_d, ell, p
    front: sp.Expr             # d psi_dot / d psi on a straight line: -v_d / ell
    links: tuple[LinkZeroDynamics, ...]
    valid: bool
    conclusion: str


def _on_path_velocities(model: ChainModel, psi: sp.Expr, phis) -> list:
    """Each robot's (v_i, omega_i) with y on its path, in psi and the link angles phi_i."""
    return chain_velocities(model, v_d * sp.cos(psi), -v_d * sp.sin(psi) / ell, phis)


def _link(model: ChainModel, i: int, R: sp.Symbol) -> LinkZeroDynamics:
    """Link i's slope, derived on one generic link (robot i at (v, w)): cheap for any N."""
    v, w = sp.Symbol(f"v{i}", real=True), sp.Symbol(f"omega{i}", real=True)
    lk, th = model.links[i - 1], model.theta
    v_next, w_next = next_velocity(model, i, (v, w))
    phi = th[i - 1] - th[i]
    rel = sp.Dummy("phi", real=True)
    rate = (w - w_next).xreplace({th[i - 1]: th[i] + rel})
    slope = sp.diff(rate, rel).xreplace({rel: phi})
    d = lk.d.symbol
    assert sp.simplify(slope + v_next / d) == 0, f"link {i}: d phi_dot / d phi is not -v_{i + 1} / d_{i}"
    e = lk.e.symbol if lk.e is not None else sp.S.Zero
    name = lk.e.name if lk.e is not None else "0"
    hinge, plus = (f"for a hinge offset {name} of either sign", f" + {name}^2") if lk.e is not None else (
        "with the hinge on the axle", "")
    cond = (f"stable while robot {i + 1} moves forward (v{i + 1} > 0): d phi_{i}_dot / d phi_{i} = -v{i + 1} / "
            f"{lk.d.name}, {hinge}; on a straight line -v_d / {lk.d.name}; on a steady circle robot {i + 1} runs "
            f"at radius R_{i + 1} = sqrt(R_{i}^2{plus} - {lk.d.name}^2), which must be real (else it cannot follow "
            "so tight a turn)")
    return LinkZeroDynamics(i, name, -v_next / d, -v_d / d, R**2 + e**2 - d**2, cond)


@functools.cache
def trailer_zero_dynamics(model: ChainModel) -> TrailerDynamics:
    """The look-ahead law's zero dynamics (module docstring), per link; never S(q) of the whole chain."""
    N = model.n_robots
    psi = sp.Symbol("psi", real=True)
    phis = tuple(sp.Symbol(f"phi_{i}", real=True) for i in range(1, N))
    vel = _on_path_velocities(model, psi, phis)
    rates = sp.Matrix([vel[0][1] - omega_d, *[vel[i][1] - vel[i + 1][1] for i in range(N - 1)]])
    states = sp.Matrix([psi, *phis])
    for i in range(N):  # a cascade: rate i reads no later link's angle
        assert not free_symbols(rates[i]) & set(phis[i:]), f"rate {i} depends on a later link"
    straight = _on_path_velocities(model, sp.S.Zero, [0] * (N - 1))  # psi = phi_i = 0
    assert all(w == 0 for _, w in straight), "the straight line is not an equilibrium"
    front = sp.simplify(sp.diff(rates[0], psi).subs({psi: 0, omega_d: 0}))
    links, radius = [], sp.Symbol("R_1", real=True)
    for i in range(1, N):
        lk = _link(model, i, radius)
        # d phi_i_dot / d phi_i = -v_{i+1} / d_i (_link, exactly); on the straight line v_{i+1} = v_d
        diag = sp.simplify(-straight[i][0] / model.links[i - 1].d.symbol)
        assert sp.simplify(diag - lk.straight) == 0, f"link {i}: straight-line eigenvalue {diag}"
        links.append(lk)
        radius = sp.sqrt(lk.radius_squared)  # R_{i+1} in R_1 and the links before
    forward = [lk for lk in links if not (lk.straight.subs(v_d, 1)).is_negative]
    valid = bool((front.subs(v_d, 1)).is_negative) and not forward
    if valid:
        text = (f"Forward motion (v_d > 0): robot 1's heading error psi has eigenvalue {sp.sstr(front)} and each "
                f"trailer's link angle -v_(i+1) / d_i; every one of the {N - 1} links is stable in forward motion, "
                "for hinge offsets of either sign; backward motion (v_d < 0) is unstable.")
    else:
        bad = ", ".join(str(lk.link) for lk in forward) or "robot 1's heading"
        text = f"no look-ahead law: the zero dynamics of link(s) {bad} are not stable in forward motion"
    return TrailerDynamics(states, rates, front, tuple(links), valid, text)


__all__ = ["trailer_zero_dynamics", "TrailerDynamics", "LinkZeroDynamics"]
