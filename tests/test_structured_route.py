"""The structured route of the derivation (derivation/structured.py, issue 19.2): equal to the closed
forms at random points (N = 3, 4; the closed forms of chain-3 and offset-chain-3 are derived once per
module), M symmetric positive definite, S^T A^T = 0, the energy of the unforced chain conserved, the
structural redundancy rule against the numeric table of chain-3, and chains up to 10 robots."""

from __future__ import annotations

import json

import numpy as np
import pytest
import sympy as sp

from linkedftc.derivation.constraints.nonholonomic import constraint_matrix, kinematic_matrix
from linkedftc.derivation.derive import STRUCTURED_FROM, derive, point_names, route_of
from linkedftc.derivation.description import model as mdl
from linkedftc.derivation.emission.functions import LAW_FUNCTIONS, SPECS
from linkedftc.derivation.mechanics.lagrange import dynamics
from linkedftc.derivation.reduction.constraint_forces import constraint_forces
from linkedftc.derivation.reduction.reduced import reduced_dynamics
from linkedftc.derivation.reduction.redundancy_structure import listed_patterns, on_axle_rule
from linkedftc.derivation.reduction.structured import structured_dynamics
from linkedftc.derivation.reduction.structured_checks import sample_points
from linkedftc.model.generated import CHECKOUT_FOLDER, load_model
from linkedftc.model.redundancy_rule import rule_row

KEYS = ("M", "E", "B", "A", "S", "Sdot", "M1bar", "M2bar", "Ebar", "Bbar", "rhs", "lambda_rhs", "AAt")
INPUTS = ("q", "qdot", "eta", "tau", "p")


def closed_forms(model):
    """The closed-form route's quantities without laws, checks or the redundancy table."""
    ex = dynamics(model)
    ex["A"] = constraint_matrix(model)
    ex["S"] = kinematic_matrix(ex["A"], model)
    ex.update(reduced_dynamics(ex["M"], ex["E"], ex["B"], ex["S"], model))
    ex.update(constraint_forces(ex["M"], ex["E"], ex["B"], ex["A"], ex["S"], ex["Sdot"], ex["M1bar"], ex["rhs"],
                                model))
    return ex


@pytest.mark.slow
def test_structured_equals_closed_forms_symbolically_derived():
    """chain-3 against the closed-form route itself (SymPy, about 30 s), every quantity."""
    model = mdl.MODELS["chain-3"]
    ex, st = closed_forms(model), structured_dynamics(model, point_names(model))
    syms = {"q": model.q, "qdot": model.qdot, "eta": model.eta, "tau": model.tau, "p": sp.Matrix(model.parameters)}
    rng = np.random.default_rng(19)
    for key in KEYS:
        f = st.numeric(key, INPUTS)
        g = sp.lambdify([list(syms[n]) for n in INPUTS], ex[key], "numpy")
        for (q, p) in sample_points(st, 3):
            args = [q, rng.uniform(-1, 1, len(model.qdot)), rng.uniform(-1, 1, 2),
                    rng.uniform(-5, 5, 2 * model.n_robots), p]
            a, b = np.array(f(*args)), np.array(g(*args), dtype=float)
            assert np.max(np.abs(a - b)) <= 1e-10 * (1 + np.max(np.abs(b))), key


@pytest.mark.parametrize("name", ["chain-3", "offset-chain-3", "chain-4"])
def test_structured_equals_the_emitted_closed_forms(name):
    """N = 3, 4 (on- and off-axle): every dynamics function the closed-form route emitted into generated/
    equals the structured route's at random points, to 1e-10."""
    model = mdl.MODELS[name]
    st = structured_dynamics(model, point_names(model))
    gm = load_model(name, root=CHECKOUT_FOLDER)
    rng = np.random.default_rng(4)
    specs = [s for s in SPECS if s.name not in LAW_FUNCTIONS]
    for q, p in sample_points(st, 4):
        vals = {"q": q, "p": p, "qdot": rng.uniform(-1, 1, len(q)), "eta": rng.uniform(-1, 1, 2),
                "tau": rng.uniform(-5, 5, 2 * model.n_robots)}
        for spec in specs:
            args = [vals[n] for n in spec.inputs]
            a = np.array(st.function(spec.name, spec.output, spec.inputs, spec.solve_with)(*args))
            b = np.array(gm.functions[spec.name](*args))
            assert np.max(np.abs(a - b)) <= 1e-10 * (1 + np.max(np.abs(b))), (name, spec.name)


@pytest.mark.parametrize("n", [5, 7])
def test_mass_matrices_and_annihilation(n):
    st = structured_dynamics(mdl.uniform_chain(n), point_names(mdl.uniform_chain(n)))
    fM, fM1, fA, fS = (st.numeric(k, ("q", "p")) for k in ("M", "M1bar", "A", "S"))
    for q, p in sample_points(st, 6):
        M, M1, A, S = (np.array(f(q, p)) for f in (fM, fM1, fA, fS))
        assert np.allclose(M, M.T, atol=1e-12) and np.min(np.linalg.eigvalsh(M)) > 0
        assert np.allclose(M1, M1.T, atol=1e-10) and np.min(np.linalg.eigvalsh(M1)) > 0
        assert np.max(np.abs(S.T @ A.T)) < 1e-10
        assert np.allclose(M1, S.T @ M @ S, rtol=1e-10, atol=1e-10)


def test_energy_of_the_unforced_chain_is_conserved():
    """tau = 0, no friction: 1/2 eta^T M1bar eta stays constant along an RK4 run of the structured chain-6."""
    st = structured_dynamics(mdl.uniform_chain(6), point_names(mdl.uniform_chain(6)))
    fS, fdot = st.numeric("S", ("q", "p")), st.function("eta_dot", "rhs", ("q", "eta", "tau", "p"), "M1bar")
    fT = st.numeric("kinetic_energy", ("q", "eta", "p"))
    q, p = sample_points(st, 1)[1]
    z, tau, dt = np.concatenate([q, [0.8, -0.3]]), np.zeros(12), 1e-3
    n_q = len(q)

    def rate(z):
        return np.concatenate([np.array(fS(z[:n_q], p)) @ z[n_q:], np.array(fdot(z[:n_q], z[n_q:], tau, p)).ravel()])

    T0 = float(fT(z[:n_q], z[n_q:], p))
    for _ in range(500):
        k1 = rate(z)
        k2 = rate(z + dt / 2 * k1)
        k3 = rate(z + dt / 2 * k2)
        k4 = rate(z + dt * k3)
        z = z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert abs(float(fT(z[:n_q], z[n_q:], p)) - T0) < 1e-8 * T0


def test_rule_agrees_with_chain_3s_numeric_table():
    """The structural redundancy rule gives every row of generated/chain-3's enumerated table (rank, class)."""
    manifest = json.loads((CHECKOUT_FOLDER / "chain-3" / "manifest.json").read_text())
    model = mdl.MODELS["chain-3"]
    rule = on_axle_rule(model)
    for row in manifest["redundancy"]:
        rank, kind, where = rule_row(row["sigma"], model.wheels, rule)
        assert (rank, kind) == (row["rank"], row["compensable"]), row["sigma"]
        if kind == "generic":  # the same conditions, as closed forms in the parameters
            assert where.count("any") == row["singular_set"].count("any")


def test_routes_and_long_chains():
    assert route_of(mdl.MODELS["chain-4"]) == "closed form" and STRUCTURED_FROM == 5
    dv = derive(mdl.uniform_chain(10))
    assert dv.route == "structured" and list(dv.laws) == ["lookahead"]  # the flat law is derived up to 4 robots
    assert len(dv.redundancy) == len(listed_patterns(20)) == 1 + 20 + 190
    assert dv.redundancy_method["method"] == "structure (on-axle chain)"
    assert rule_row("10" + "0" * 17 + "1", dv.model.wheels, dv.redundancy_method["rule"])[1] == "generic"
    offset = derive(mdl.MODELS["offset-chain-3"], route="structured")
    assert offset.redundancy_method["method"] == "structure (hinge offsets)"


def test_runtime_reads_the_rule_for_an_unlisted_pattern():
    """patterns.compensability falls back to the manifest's redundancy_rule (the runtime, no SymPy)."""
    from linkedftc.model.patterns import Pattern, compensability

    model = mdl.uniform_chain(6)
    manifest = {"model": "chain-6", "redundancy": [], "redundancy_rule": on_axle_rule(model)}
    wheels = model.wheels
    assert compensability(Pattern.from_label("01" + "0" * 9 + "1", wheels), manifest)[:2] == (2, "generic")
    assert compensability(Pattern.from_label("00" + "1" * 10, wheels), manifest) == (1, "never", "everywhere")
    assert compensability(Pattern.from_label("01" + "0" * 8 + "11", wheels), manifest)[1] == "always"
