"""``linkedftc verify --model NAME`` for a chain of the structured route (reduction/structured.py).

The closed-form checks (verify.py) read SymPy expressions; a long chain has none, so each check is
evaluated numerically on the structured route's SX graphs, at the same random admissible points
(points.sample), and every check scales with N:

* M(q) and M1bar(q) symmetric positive definite;
* S^T A^T = 0 (14), rank A = N, rank S = 2 (A from the no-slip rows of the points, S from the
  per-link recursion: two independent constructions);
* the energy balance of the unforced reduced dynamics (energy.py's integrator, on the SX flow);
* a second route, projection against virtual power: M and E are built by Lagrange's equations in q
  (M = sum J^T m J, E = Mdot qdot - dT/dq), and projected, S^T M S and S^T (B tau - M Sdot eta - E);
  the emitted M1bar and rhs come from the virtual power of the bodies (forward derivatives of the
  points) and never touch M or E;
* Kane's method (kane.py) where its SymPy construction is affordable (N <= KANE_MAX_ROBOTS);
* the generated CasADi functions (generated/NAME/*.casadi) against the graphs derived now, the
  tracking laws' against their SymPy expressions (emitted.py);
* the redundancy rule against numerical ranks of Bbar sigma for random patterns.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator

import casadi as ca
import numpy as np
import sympy as sp

from ...derive import Derived
from ...reduction.redundancy import RANK_TOL
from ...reduction.structured import StructuredModel
from ..records import Record
from .emitted import casadi_records
from .energy import DT, N_TRAJECTORIES, STOP_ANGLE, energy_balance
from .energy import TOL as ENERGY_TOL
from .kane import kane_accelerations
from .points import SEED, Sample, rel_err, sample

N_POINTS = 64
ZERO_TOL = 1e-12  # as verify.ZERO_TOL
ROUTE_RTOL = 1e-9  # projection vs virtual power, Kane vs virtual power, emitted vs derived now
#: Kane's method (sympy.physics.mechanics) is built for chains of at most this many robots: its
#: symbolic construction grows steeply (measured in docs/choices.md, "A chain of ten robots").
KANE_MAX_ROBOTS = 6
N_PATTERNS = 200  # random failure patterns the redundancy rule is checked on


class SXNumeric:
    """A structured quantity as a vectorised function: arrays (size, n) per input -> (n, rows, cols)."""

    def __init__(self, st: StructuredModel, output: str, inputs: tuple[str, ...]):
        self.f, self.inputs = st.numeric(output, inputs), inputs
        self.shape = st.sx[output].shape

    def __call__(self, *values: np.ndarray) -> np.ndarray:
        n = np.asarray(values[0]).shape[-1]
        out = np.asarray(self.f.map(n)(*values))  # (rows, cols * n)
        return out.reshape(self.shape[0], n, self.shape[1]).transpose(1, 0, 2)


def _ok(good: bool) -> str:
    return "verified" if good else "failed"


def _spd(st: StructuredModel, key: str, what: str, pts: Sample) -> Record:
    mats = SXNumeric(st, key, ("q", "p"))(pts["q"], pts["p"])
    scale = np.max(np.abs(mats), axis=(1, 2))
    asym = float(np.max(np.max(np.abs(mats - mats.transpose(0, 2, 1)), axis=(1, 2)) / scale))
    eig = np.linalg.eigvalsh(0.5 * (mats + mats.transpose(0, 2, 1)))
    ratio = float(np.min(eig[:, 0] / eig[:, -1]))
    return Record(f"{key}-spd", what, _ok(asym <= ZERO_TOL and ratio > ZERO_TOL),
                  f"asymmetry max |{key} - {key}^T| / max |{key}| = {asym:.1e}; smallest eigenvalue / largest = "
                  f"{ratio:.2e} > 0 at {pts.n} random admissible points (structured route, numeric)")


def _constraints(st: StructuredModel, pts: Sample) -> Iterator[Record]:
    N = st.model.n_robots
    A = SXNumeric(st, "A", ("q", "p"))(pts["q"], pts["p"])
    S = SXNumeric(st, "S", ("q", "p"))(pts["q"], pts["p"])
    prod = np.einsum("nji,nkj->nik", S, A)
    err = float(np.max(np.linalg.norm(prod, axis=(1, 2))
                       / (np.linalg.norm(S, axis=(1, 2)) * np.linalg.norm(A, axis=(1, 2)))))
    yield Record("StAt", "(14) S(q)^T A(q)^T = 0", _ok(err <= ZERO_TOL),
                 f"max |S^T A^T| / (|S| |A|) = {err:.1e} at {pts.n} random points (A from the no-slip rows of "
                 "the points, S from the per-link recursion)")
    for rid, name, mats, rank, why in (("rank-A", "A(q)", A, N, "N independent no-slip constraints"),
                                       ("rank-S", "S(q)", S, 2, "two degrees of freedom")):
        sv = np.linalg.svd(mats, compute_uv=False)
        ratio = float(np.min(sv[:, rank - 1] / sv[:, 0]))
        yield Record(rid, f"rank {name} = {rank} ({why})", _ok(sv.shape[1] == rank and ratio > RANK_TOL),
                     f"{name} is {mats.shape[1]}x{mats.shape[2]}; smallest sigma_{rank} / sigma_1 = {ratio:.2e} "
                     f"at {pts.n} random admissible points")


def structured_flow(st: StructuredModel):
    """energy.unforced_flow on the structured graphs: f(q, eta, p) -> (qdot, eta_dot, power), and M1bar."""
    fS, fM1 = SXNumeric(st, "S", ("q", "p")), SXNumeric(st, "M1bar", ("q", "p"))
    zero = ca.Function("rhs0", [st.symbols["q"], st.symbols["eta"], st.symbols["p"]],
                       [ca.substitute(st.sx["rhs"], st.symbols["tau"], ca.DM.zeros(st.symbols["tau"].shape))])
    fw = SXNumeric(st, "wheel_speed", ("q", "eta", "p"))
    fc = sp.lambdify([list(st.model.parameters)], list(st.model.friction_coefficients()), "numpy")

    def flow(q, eta, p):
        n = q.shape[1]
        qdot = np.einsum("nij,jn->in", fS(q, p), eta)
        rhs = np.asarray(zero.map(n)(q, eta, p)).T  # (n, 2)
        eta_dot = np.linalg.solve(fM1(q, p), rhs[..., None])[..., 0].T
        c = np.array([np.broadcast_to(np.asarray(v, float), (n,)) for v in fc(p)]).T  # (n, wheels)
        power = np.sum(c * fw(q, eta, p)[..., 0] ** 2, axis=1)
        return qdot, eta_dot, power

    return flow, fM1


def _energy(st: StructuredModel, rng: np.random.Generator) -> Record:
    b = energy_balance(None, rng, flow=structured_flow(st), model=st.model)
    friction = any(c != 0 for c in st.model.friction_coefficients())
    lo, hi = b.dissipated
    good = b.drift <= ENERGY_TOL and (lo > 1e-3 if friction else hi == 0)
    what = ("unforced motion: T(t) + dissipated energy = T(0)" if friction
            else "unforced motion conserves the kinetic energy T = 1/2 eta^T M1bar eta")
    where = ("|theta_i - theta_i+1|" if st.model.on_axle else
             "|psi_i| (near the kinematic singularity: psi_i = theta_i - theta_i+1 - atan(e_i f_i), energy.py)")
    stopped = f"; {b.stopped} stopped early, where some {where} > {STOP_ANGLE} rad" if b.stopped else ""
    return Record("energy", what, _ok(good),
                  f"max relative drift of T + D {b.drift:.1e} (tolerance {ENERGY_TOL:g}) over {b.steps} RK4 steps of "
                  f"{DT} s of the structured reduced dynamics, tau = 0, from {N_TRAJECTORIES} random states{stopped}")


def _projection(st: StructuredModel, pts: Sample) -> Iterator[Record]:
    """Lagrange in q then projection (S^T M S, S^T (B tau - M Sdot eta - E)) against virtual power."""
    s = st.symbols
    q, eta, tau, p = s["q"], s["eta"], s["tau"], s["p"]
    S, Sdot, M, B = st.sx["S"], st.sx["Sdot"], st.sx["M"], st.sx["B"]
    E_along = ca.substitute(st.sx["E"], s["qdot"], S @ eta)
    proj = ca.Function("proj", [q, eta, tau, p], [S.T @ M @ S, S.T @ (B @ tau - M @ (Sdot @ eta) - E_along)])
    power = ca.Function("power", [q, eta, tau, p], [st.sx["M1bar"], st.sx["rhs"]])
    args = [pts[k] for k in ("q", "eta", "tau", "p")]
    n = pts.n
    M1_l, rhs_l = (np.asarray(v) for v in proj.map(n)(*args))
    M1_v, rhs_v = (np.asarray(v) for v in power.map(n)(*args))
    err_m = rel_err(M1_l.reshape(2, n, 2).transpose(1, 0, 2), M1_v.reshape(2, n, 2).transpose(1, 0, 2), floor=1.0)
    ed_l = np.linalg.solve(M1_l.reshape(2, n, 2).transpose(1, 0, 2), rhs_l.T[..., None])[..., 0]
    ed_v = np.linalg.solve(M1_v.reshape(2, n, 2).transpose(1, 0, 2), rhs_v.T[..., None])[..., 0]
    err_e = rel_err(ed_l, ed_v, floor=1.0)
    yield Record("route-M1bar", "second route: S^T M S (Lagrange in q, projected) = M1bar (virtual power)",
                 _ok(err_m <= ROUTE_RTOL),
                 f"max rel. error {err_m:.1e} (tolerance {ROUTE_RTOL:g}) at {n} random points")
    yield Record("route-eta_dot",
                 "second route: eta_dot = (S^T M S)^-1 S^T (B tau - M Sdot eta - E) = M1bar^-1 rhs (50)",
                 _ok(err_e <= ROUTE_RTOL),
                 f"max rel. error {err_e:.1e} (tolerance {ROUTE_RTOL:g}) at {n} random states and torques"
                 + ("" if st.model.n_robots <= KANE_MAX_ROBOTS else f"; Kane's method (kane.py) is not run beyond "
                    f"{KANE_MAX_ROBOTS} robots: its SymPy construction alone takes minutes at N = 10"))


def _kane(st: StructuredModel, pts: Sample) -> list[Record]:
    """Kane's method against M1bar^-1 rhs; no record for chains longer than KANE_MAX_ROBOTS (the projection
    record says so)."""
    model = st.model
    if model.n_robots > KANE_MAX_ROBOTS:
        return []
    args = [pts[k] for k in ("q", "eta", "tau", "p")]
    M1 = SXNumeric(st, "M1bar", ("q", "p"))(pts["q"], pts["p"])
    rhs = SXNumeric(st, "rhs", ("q", "eta", "tau", "p"))(*args)
    err = rel_err(kane_accelerations(model)(*args), np.linalg.solve(M1, rhs)[..., 0], floor=1.0)
    return [Record("kane", "Kane's method (third route): eta_dot = M1bar^-1 rhs (17), (50)", _ok(err <= ROUTE_RTOL),
                   f"max rel. error {err:.1e} (tolerance {ROUTE_RTOL:g}) at {pts.n} random states, torques and "
                   "parameters")]


def _redundancy(dv: Derived, pts: Sample, rng: np.random.Generator) -> Record:
    """The manifest's rule (or listed rows) against rank(Bbar sigma) at random points."""
    from linkedftc.model.redundancy_rule import rule_row

    from ...reduction.offset_redundancy import offset_rule
    from ...reduction.redundancy_structure import on_axle_rule

    model, st = dv.model, dv.structured
    rule = on_axle_rule(model) if model.on_axle else offset_rule(model)
    Bb = SXNumeric(st, "Bbar", ("q", "p"))(pts["q"], pts["p"])  # (n, 2, wheels)
    nw = len(model.wheels)
    bad = []
    for _ in range(N_PATTERNS):
        sigma = rng.integers(0, 2, nw)
        label = "".join(map(str, sigma))
        rank, _, _ = rule_row(label, tuple(model.wheels), rule)
        sv = np.linalg.svd(Bb * sigma[None, None, :], compute_uv=False)
        ratio = sv[:, 1] / np.maximum(sv[:, 0], 1e-300)
        full, low = np.all(ratio > RANK_TOL), np.all(ratio <= RANK_TOL)
        got = 0 if not np.any(sv[:, 0] > 0) else 2 if full else 1 if low else -1  # -1: mixed
        if got != rank:
            bad.append(label)
    return Record("redundancy", f"(21) the redundancy rule for {N_PATTERNS} random patterns of {2 ** nw}",
                  _ok(not bad), f"the rule's rank = rank(Bbar sigma) at each of {pts.n} random admissible points "
                  f"(off every singular set): {N_PATTERNS - len(bad)} of {N_PATTERNS} patterns agree"
                  + (f"; disagree: {', '.join(bad[:5])}" if bad else ""))


#: The checks, in order: name -> f(derived, points, rng, root) -> a Record or several.
CHECKS: dict[str, Callable] = {
    "M symmetric positive definite": lambda dv, pts, rng, root: _spd(
        dv.structured, "M", "(15)-(16) M(q) symmetric positive definite", pts),
    "M1bar symmetric positive definite": lambda dv, pts, rng, root: _spd(
        dv.structured, "M1bar", "(18) M1bar(q) = S^T M S symmetric positive definite", pts),
    "constraints": lambda dv, pts, rng, root: list(_constraints(dv.structured, pts)),
    "energy balance": lambda dv, pts, rng, root: _energy(dv.structured, rng),
    "projection = virtual power": lambda dv, pts, rng, root: list(_projection(dv.structured, pts)),
    "Kane's method": lambda dv, pts, rng, root: _kane(dv.structured, pts),
    "CasADi files = derived now": lambda dv, pts, rng, root: list(casadi_records(dv, pts, root)),
    "redundancy": lambda dv, pts, rng, root: _redundancy(dv, pts, rng),
}


def run_structured_checks(dv: Derived, root=None, log: Callable[[str], None] | None = None,
                          checks: Iterable[str] | None = None) -> list[Record]:
    """The checks of :data:`CHECKS` (all, or those named) on ``dv`` (derived by the structured route), in
    order; ``root``: the folder of the generated functions (None: where the runtime reads them); ``log``
    gets each one's time."""
    if dv.structured is None:
        raise ValueError(f"model {dv.model.name!r} was not derived by the structured route")
    pts = sample(dv.model, N_POINTS, np.random.default_rng(SEED))
    rng = np.random.default_rng(SEED + 1)
    out: list[Record] = []
    for name, check in CHECKS.items():
        if checks is not None and name not in set(checks):
            continue
        t0 = time.perf_counter()
        got = check(dv, pts, rng, root)
        out += [got] if isinstance(got, Record) else list(got)
        if log:
            log(f"  {dv.model.name}: {name:<34} {time.perf_counter() - t0:6.2f} s")
    return out


__all__ = ["run_structured_checks", "CHECKS", "SXNumeric", "structured_flow", "KANE_MAX_ROBOTS"]
