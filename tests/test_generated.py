"""The emitted ``generated/`` folder: its contract, its agreement with the SymPy derivation,
its freshness and determinism, its C code, and the loader's error messages.

Regeneration is costly (deriving both models takes ~12 s), so the derivation is reused from
the session fixtures ``nominal`` and ``friction`` of conftest.py: ``write_generated`` and
``stale_files`` run unchanged, with ``linkedftc.derivation.emission.emit.derive`` answering from those fixtures
(``derive(name)`` with the default ``check=True`` is exactly what they hold).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import sympy as sp
from conftest import random_parameters, shipped_models
from scipy.integrate import solve_ivp

from linkedftc.derivation.checks.chain.points import law_inputs
from linkedftc.derivation.description.model import MODELS as VARIANTS
from linkedftc.derivation.emission import emit, output
from linkedftc.errors import GeneratedFilesError
from linkedftc.model.generated import available_models, generated_root, is_installed_copy, load_model, regenerate_hint

ROOT = Path(__file__).resolve().parents[1]
GENERATED = ROOT / "generated"
MODELS = shipped_models()
#: The models whose generated/ the default run re-derives and compares byte for byte.
FRESHNESS_MODELS = ("nominal", "friction")
N_POINTS = 100
REL_TOL = 1e-12
#: Functions whose rounding exceeds REL_TOL at these points, with the tolerance they meet: the
#: constraint forces of the three-robot offset chain measured 1.9e-12 (the other 13 of its functions
#: and every other model meet 1e-12; `verify --model offset-chain-3` finds 8.9e-15 at its own points).
LOOSER_TOL = {("offset-chain-3", "constraint_forces"): 1e-11}
FLOOR = 1e-9  # absolute floor of the relative error's denominator


def contract(model: str) -> dict[str, tuple[tuple[tuple[str, int], ...], tuple[int, int]]]:
    """The public contract (issue 2, section 4), sized for ``model``: name -> (inputs in
    order, output shape).  n = N + 2 coordinates, 2N wheels, eta of size 2 for every chain;
    the kinematic law's functions only where the model has one."""
    m = VARIANTS[model]
    n, w, n_p = len(m.q), len(m.wheels), len(m.parameters)
    law = {
        "T_alpha": ((("q", n), ("ref", 9), ("p", n_p)), (2, 2)),
        "f_alpha": ((("q", n), ("ref", 9), ("p", n_p)), (2, 1)),
        "eta_c": ((("q", n), ("ref", 9), ("k", 3), ("p", n_p)), (2, 1)),
        "eta_c_dot": ((("q", n), ("eta", 2), ("ref", 9), ("k", 3), ("p", n_p)), (2, 1)),
        "z": ((("q", n), ("ref", 9), ("p", n_p)), (4, 1)),
        "f_eta": ((("q", n), ("ref", 9), ("k", 3), ("p", n_p)), (2, 1)),
    }
    base = {
        "M": ((("q", n), ("p", n_p)), (n, n)),
        "E": ((("q", n), ("qdot", n), ("p", n_p)), (n, 1)),
        "B": ((("q", n), ("p", n_p)), (n, w)),
        "A": ((("q", n), ("p", n_p)), (m.n_robots, n)),
        "S": ((("q", n), ("p", n_p)), (n, 2)),
        "M1bar": ((("q", n), ("p", n_p)), (2, 2)),
        "M2bar": ((("q", n), ("eta", 2), ("p", n_p)), (2, 2)),
        "Ebar": ((("q", n), ("eta", 2), ("p", n_p)), (2, 1)),
        "Bbar": ((("q", n), ("p", n_p)), (2, w)),
        "hbar": ((("q", n), ("eta", 2), ("p", n_p)), (2, 1)),
        "eta_dot": ((("q", n), ("eta", 2), ("tau", w), ("p", n_p)), (2, 1)),
        "constraint_forces": ((("q", n), ("eta", 2), ("tau", w), ("p", n_p)), (m.n_robots, 1)),
        "kinetic_energy": ((("q", n), ("eta", 2), ("p", n_p)), (1, 1)),
        "wheel_speed": ((("q", n), ("eta", 2), ("p", n_p)), (w, 1)),
        "points": ((("q", n), ("p", n_p)), (2, 4 * m.n_robots + m.n_robots - 1)),
    }
    N = m.n_robots
    flat = {  # the flat law of every on-axle chain (tracking_laws.py): N integrators, ref order N + 1
        "flat_eta_c": ((("q", n), ("xi", N), ("ref", 5 + 2 * (N + 1)), ("k", N + 1), ("p", n_p)), (2, 1)),
        "flat_xi_dot": ((("q", n), ("xi", N), ("ref", 5 + 2 * (N + 1)), ("k", N + 1), ("p", n_p)), (N, 1)),
        "flat_eta_c_dot": ((("q", n), ("eta", 2), ("xi", N), ("ref", 5 + 2 * (N + 1)), ("k", N + 1), ("p", n_p)),
                           (2, 1)),
        "flat_output": ((("q", n), ("k", N + 1), ("p", n_p)), (2, 1)),
        "flat_ideal": ((("ref", 5 + 2 * (N + 1)), ("p", n_p)), (n + N, 1)),
        "flat_gains_from_pole": ((("pole", 1),), (N + 1, 1)),  # its shorthands (law_description.py)
        "flat_gains_from_poles": ((("poles", N + 1),), (N + 1, 1)),
    }
    lookahead = {  # the look-ahead law (off-axle chains; on-axle N >= 3): no states, nine signals, k = [kappa0, ell]
        "lookahead_eta_c": ((("q", n), ("xi", 0), ("ref", 9), ("k", 2), ("p", n_p)), (2, 1)),
        "lookahead_eta_c_dot": ((("q", n), ("eta", 2), ("xi", 0), ("ref", 9), ("k", 2), ("p", n_p)), (2, 1)),
        "lookahead_output": ((("q", n), ("k", 2), ("p", n_p)), (2, 1)),
    }
    return (base | (law if m.kinematic_law else {}) | (flat if m.on_axle else {})
            | (lookahead if not m.on_axle or N >= 3 else {}))


def contract_inputs(name: str, model: str) -> list[tuple[str, int]]:
    return list(contract(model)[name][0])


# --- helpers ------------------------------------------------------------------------------
def all_files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@contextlib.contextmanager
def reuse_derivations(derived):
    """Let ``write_generated``/``stale_files`` take the session's derivations instead of redoing them."""

    def derive(name, check=True, log=None):
        assert check, "the emission must derive with its checks on"
        return derived(name)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(emit, "derive", derive)
        yield


def random_inputs(rng: np.random.Generator, model: str) -> dict[str, np.ndarray]:
    """One random point: |theta_i - theta_{i+1}| <= 1.2, |theta_N - theta_d| <= 1.0, |v_d| in [0.5, 2]."""
    m = VARIANTS[model]
    th2 = rng.uniform(-np.pi, np.pi)  # the tracked robot's heading, theta_N
    headings = [th2]
    for _ in range(m.n_robots - 1):
        headings.append(headings[-1] + rng.uniform(-1.2, 1.2))
    q = np.array([rng.normal(0, 2), rng.normal(0, 2), *headings])
    n, w = len(q), len(m.wheels)
    v_d = rng.choice([-1.0, 1.0]) * rng.uniform(0.5, 2.0)
    ref = np.array(
        [
            q[0] + rng.normal(0, 0.5), q[1] + rng.normal(0, 0.5), th2 + rng.uniform(-1.0, 1.0),
            v_d, rng.uniform(-1, 1), *rng.uniform(-1, 1, 4),
        ]
    )
    return {
        "q": q, "qdot": rng.normal(0, 1, n), "eta": rng.normal(0, 1, 2), "tau": rng.normal(0, 5, w),
        "ref": ref, "k": rng.uniform(0.5, 5.0, 3), "p": random_parameters(rng, model),
    }


def rel_err(got: np.ndarray, want: np.ndarray) -> float:
    return float(np.linalg.norm(got - want) / max(np.linalg.norm(want), FLOOR))


def call(f: ca.Function, *args) -> np.ndarray:
    return np.array(f(*args), dtype=float)


# --- fixtures -----------------------------------------------------------------------------
class _Loaded(dict):
    def __missing__(self, model: str):
        self[model] = load_model(model, root=GENERATED)
        return self[model]


@pytest.fixture(scope="module")
def loaded():
    return _Loaded()


@pytest.fixture(scope="session")
def regenerated(derived, tmp_path_factory) -> Path:
    """``write_generated`` of FRESHNESS_MODELS into a fresh temporary folder."""
    out = tmp_path_factory.mktemp("regenerated")
    with reuse_derivations(derived):
        emit.write_generated(out, FRESHNESS_MODELS)
    return out


@pytest.fixture
def gen_copy(tmp_path) -> Path:
    """A private copy of generated/ (the loader caches per folder, so never corrupt the original)."""
    dst = tmp_path / "generated"
    shutil.copytree(GENERATED, dst)
    return dst


# --- contract -----------------------------------------------------------------------------
@pytest.mark.parametrize("model", MODELS)
def test_manifest_lists_exactly_the_contract(model, loaded):
    gm = loaded[model]
    assert gm.manifest["model"] == model
    assert [f["name"] for f in gm.manifest["functions"]] == [s.name for s in emit.specs_for(VARIANTS[model])]
    assert set(gm.functions) == set(contract(model))
    assert gm.parameters == tuple(str(s) for s in VARIANTS[model].parameters)
    assert gm.manifest["casadi"] == ca.__version__
    assert gm.manifest["sympy"] == sp.__version__


@pytest.mark.parametrize("model", MODELS)
def test_function_signatures(model, loaded):
    for name in contract(model):
        _check_signature(model, name, loaded)


def _check_signature(model, name, loaded):
    f = loaded[model][name]
    shape = contract(model)[name][1]
    want_in = contract_inputs(name, model)
    assert f.name() == name
    assert f.n_in() == len(want_in) and f.n_out() == 1
    got_in = [(f.name_in(i), f.size1_in(i)) for i in range(f.n_in())]
    assert got_in == want_in
    assert all(f.size2_in(i) == 1 for i in range(f.n_in())), "inputs are column vectors"
    assert f.name_out(0) == name
    assert (f.size1_out(0), f.size2_out(0)) == shape
    # ... and the manifest says the same.
    spec = next(s for s in loaded[model].manifest["functions"] if s["name"] == name)
    assert [tuple(i) for i in spec["inputs"]] == want_in
    assert spec["outputs"] == [[name, list(shape)]]


def test_contract_matches_emit_specs():
    want = contract("nominal")
    for spec in emit.SPECS:
        assert tuple(n for n, _ in want[spec.name][0]) == spec.inputs


def test_nominal_functions_equal_the_previous_release(loaded, rng):
    """The paper's model keeps its contract through the generic derivation: every function of
    the release before chains (commit 2e9500c, kept in tests/data/) gives the same values to 1e-12."""
    old_root = ROOT / "tests" / "data" / "generated-2e9500c"
    for spec in json.loads((old_root / "manifest.json").read_text())["functions"]:
        old = ca.Function.load(str(old_root / f"{spec['name']}.casadi"))
        new = loaded["nominal"][spec["name"]]
        assert [new.name_in(i) for i in range(new.n_in())] == [old.name_in(i) for i in range(old.n_in())]
        for _ in range(20):
            point = random_inputs(rng, "nominal")
            args = [point[n] for n in (old.name_in(i) for i in range(old.n_in()))]
            assert rel_err(call(new, *args), call(old, *args)) <= 1e-12, spec["name"]


# --- CasADi == SymPy ---------------------------------------------------------------------
@pytest.mark.parametrize("model", MODELS)
def test_functions_agree_with_sympy(model, loaded, derived, rng):
    dv = derived(model)
    specs = emit.specs_for(dv.model)
    shapes = {n: c[1] for n, c in contract(model).items()}
    lambdified = {}
    for spec in specs:
        syms = emit.spec_symbols(spec, dv)  # a tracking law's xi, ref and k are its own
        args = [syms[n] for n in spec.inputs]
        if spec.solve_with:
            lhs = sp.lambdify(args, dv[spec.solve_with], "numpy")
            rhs = sp.lambdify(args, dv[spec.output], "numpy")
            lambdified[spec.name] = lambda *a, lhs=lhs, rhs=rhs: np.linalg.solve(lhs(*a), rhs(*a))
        else:
            lambdified[spec.name] = sp.lambdify(args, dv[spec.output], "numpy")
    worst = dict.fromkeys(lambdified, 0.0)
    for _ in range(N_POINTS):
        base = random_inputs(rng, model)
        for spec in specs:
            point = base | (law_inputs(emit.spec_symbols(spec, dv), base, rng) if spec.law else {})
            args = [point[n] for n in spec.inputs]
            want = np.array(lambdified[spec.name](*args), dtype=float).reshape(shapes[spec.name])
            got = call(loaded[model][spec.name], *args)
            assert np.all(np.isfinite(want)), (spec.name, point)
            worst[spec.name] = max(worst[spec.name], rel_err(got, want))
    bad = {n: e for n, e in worst.items() if e > LOOSER_TOL.get((model, n), REL_TOL)}
    assert not bad, f"{model}: CasADi differs from SymPy (max relative error): {bad}"


def test_eta_dot_solves_the_reduced_dynamics(loaded, paper_p, rng):
    """M1bar eta_dot + M2bar eta + Ebar = Bbar tau (17), with the emitted matrices."""
    f = loaded["nominal"]
    for _ in range(20):
        pt = random_inputs(rng, "nominal")
        q, eta, tau = pt["q"], pt["eta"], pt["tau"]
        eta_dot = call(f["eta_dot"], q, eta, tau, paper_p)
        lhs = call(f["M1bar"], q, paper_p) @ eta_dot + call(f["M2bar"], q, eta, paper_p) @ eta[:, None]
        lhs += call(f["Ebar"], q, eta, paper_p)
        assert rel_err(lhs, call(f["Bbar"], q, paper_p) @ tau[:, None]) < 1e-12


@pytest.mark.parametrize("model", MODELS)
def test_hbar_is_M2bar_eta_plus_Ebar(model, loaded, rng):
    """The velocity terms the loop uses, hbar = M2bar eta + Ebar (17), equal the emitted M2bar and Ebar (a long
    chain's hbar is built in the robots' frames, its M2bar and Ebar by virtual power over the points)."""
    f = loaded[model]
    p = np.array([e["default"] for e in f.manifest["parameter_info"]])
    for _ in range(10):
        pt = random_inputs(rng, model)
        q, eta = pt["q"], pt["eta"]
        want = call(f["M2bar"], q, eta, p) @ eta[:, None] + call(f["Ebar"], q, eta, p)
        assert rel_err(call(f["hbar"], q, eta, p), want) < 1e-12


# --- eta_c_dot is the time derivative of eta_c --------------------------------------------
def _reference(t: float, sign: float) -> tuple[float, float, float, float, float, float]:
    """v_d, omega_d and their first and second derivatives, analytic."""
    return (
        sign * (1 + 0.2 * np.sin(t)), 0.3 * np.cos(0.5 * t),
        sign * 0.2 * np.cos(t), -0.15 * np.sin(0.5 * t),
        -sign * 0.2 * np.sin(t), -0.075 * np.cos(0.5 * t),
    )


def _eta(t: float, q: np.ndarray, sign: float) -> np.ndarray:
    """Smooth quasi-velocities; reversing, omega1 also keeps the link from jackknifing."""
    omega1 = 0.25 * np.cos(0.6 * t) + 0.1 * np.sin(1.7 * t) - (2.0 if sign < 0 else 0.0) * (q[3] - q[2])
    return np.array([sign * (1 + 0.3 * np.sin(0.7 * t)), omega1])


@pytest.mark.parametrize("model", [m for m in VARIANTS if VARIANTS[m].kinematic_law])
@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["forward", "reverse"])
def test_eta_c_dot_is_derivative_along_trajectory(model, sign, loaded):
    """(eta_c(t+h) - eta_c(t-h)) / 2h along q' = S(q) eta(t) and the reference (22)-(24)."""
    # The defaults, with 0.5 for those that are 0 (friction), so that every term counts.
    p = np.array([p.default or 0.5 for p in VARIANTS[model].declarations])
    f = loaded[model]
    d = p[list(f.parameters).index("d")]
    k = np.array([1.5, 2.0, 3.0])

    def rhs(t, s):
        x, y, th2, th1, xd, yd, thd = s
        v2, om1 = _eta(t, s[:4], sign)
        v_d, om_d = _reference(t, sign)[:2]
        # Fig. 1 without lateral slip at P2 and P1 (independent of the emitted S).
        return [v2 * np.cos(th2), v2 * np.sin(th2), v2 * np.tan(th1 - th2) / d, om1,
                v_d * np.cos(thd), v_d * np.sin(thd), om_d]

    t_end = 8.0
    sol = solve_ivp(rhs, (0.0, t_end + 0.1), [0.2, -0.3, 0.15, 0.1, 0.0, 0.0, 0.0],
                    method="DOP853", rtol=1e-13, atol=1e-13, dense_output=True)
    assert sol.success

    def state(t):
        s = sol.sol(t)
        return s[:4], np.concatenate([s[4:], _reference(t, sign)])

    h, worst = 1e-4, 0.0
    for t in np.linspace(0.5, t_end, 25):
        q, ref = state(t)
        assert abs(q[3] - q[2]) <= 1.2 and abs(q[2] - ref[2]) <= 1.0, "trajectory left the test domain"
        eta = _eta(t, q, sign)
        np.testing.assert_allclose((call(f["S"], q, p) @ eta).ravel(),
                                   rhs(t, np.concatenate([q, ref[:3]]))[:4], rtol=1e-13, atol=1e-13)
        exact = call(f["eta_c_dot"], q, eta, ref, k, p)
        fd = (call(f["eta_c"], *state(t + h), k, p) - call(f["eta_c"], *state(t - h), k, p)) / (2 * h)
        worst = max(worst, rel_err(fd, exact))
    assert worst < 1e-6, f"max relative error of the central difference: {worst:.2e}"


# --- freshness and determinism -----------------------------------------------------------
@pytest.mark.parametrize("model", MODELS)
def test_committed_generated_is_fresh(model, derived):
    """What `make check-generated` checks: regenerating reproduces generated/<model> exactly."""
    with reuse_derivations(derived):
        problems = emit.stale_files(GENERATED, (model,))
    assert problems == [], "generated/ is stale; run `make generate`:\n" + "\n".join(problems)
    assert output.scan(GENERATED)[1] == []


def _model_files(root: Path, model: str) -> dict[str, bytes]:
    folder = emit.model_folder(root, model)
    return {rel: (folder / rel).read_bytes() for rel in emit._model_files(folder)}


def test_generation_is_deterministic(regenerated):
    """A fresh write_generated gives byte-identical files, and exactly the same files."""
    for model in FRESHNESS_MODELS:
        fresh, committed = _model_files(regenerated, model), _model_files(GENERATED, model)
        assert sorted(fresh) == sorted(committed)
        differ = [rel for rel in fresh if fresh[rel] != committed[rel]]
        assert differ == []


def test_manifest_hashes_match_files(regenerated):
    for folder in (regenerated, regenerated / "friction"):
        manifest = json.loads((folder / "manifest.json").read_text())
        on_disk = {rel for rel in all_files(folder) if not rel.startswith("friction/")} - {"manifest.json"}
        assert set(manifest["files"]) == on_disk
        for rel, sha in manifest["files"].items():
            assert hashlib.sha256((folder / rel).read_bytes()).hexdigest() == sha, rel


def test_stale_files_names_each_difference(derived, regenerated, tmp_path):
    gen_copy = tmp_path / "generated"
    shutil.copytree(regenerated, gen_copy)  # fresh, whatever the state of the committed folder
    assert output.scan(gen_copy)[1] == []
    (gen_copy / "friction" / "c" / "eta_dot.c").write_text("// edited\n", encoding="utf-8")
    (gen_copy / "M.casadi").unlink()
    (gen_copy / "c" / "extra.c").write_text("int x;\n")
    with reuse_derivations(derived):
        problems = emit.stale_files(gen_copy, FRESHNESS_MODELS)
    assert sorted(problems) == sorted(
        [
            f"differs: {gen_copy / 'friction' / 'c' / 'eta_dot.c'}",
            f"missing: {gen_copy / 'M.casadi'}",
            f"not generated any more: {gen_copy / 'c' / 'extra.c'}",
        ]
    )


# --- the C code compiles and agrees ------------------------------------------------------
@pytest.fixture(scope="module")
def compiler() -> str:
    cc = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if cc is None:
        pytest.skip("no C compiler (cc, gcc or clang) on PATH: cannot compile generated/*/c")
    return cc


@pytest.mark.parametrize("model", MODELS)
def test_c_code_compiles_and_agrees(model, compiler, loaded, tmp_path, rng):
    """Every generated/c/<name>.c compiles (with its own header force-included) into one
    shared library; each function, loaded with casadi.external, equals the .casadi one."""
    cdir = (GENERATED if model == "nominal" else GENERATED / model) / "c"
    names = list(contract(model))
    procs = [
        subprocess.Popen(
            [compiler, "-std=c99", "-O2", "-fPIC", "-include", str(cdir / f"{n}.h"), "-c",
             str(cdir / f"{n}.c"), "-o", str(tmp_path / f"{n}.o")],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        )
        for n in names
    ]
    logs = [p.communicate()[0] for p in procs]
    failed = [(n, log) for n, p, log in zip(names, procs, logs, strict=True) if p.returncode != 0]
    assert not failed, f"C compilation failed: {failed[:2]}"
    lib = tmp_path / f"{model}.so"
    link = subprocess.run([compiler, "-shared", "-o", str(lib), *(str(tmp_path / f"{n}.o") for n in names),
                           "-lm"], capture_output=True, text=True)
    assert link.returncode == 0, link.stderr
    worst = 0.0
    for name in names:
        ext, f = ca.external(name, str(lib)), loaded[model][name]
        assert [ext.name_in(i) for i in range(ext.n_in())] == [f.name_in(i) for i in range(f.n_in())]
        groups = {"xi": f.size1_in("xi") if "xi" in f.name_in() else 0,
                  "ref": f.size1_in("ref") if "ref" in f.name_in() else 9,
                  "k": f.size1_in("k") if "k" in f.name_in() else 3}
        for _ in range(10):
            pt = random_inputs(rng, model)
            if name.startswith(("flat_", "lookahead_")):  # a tracking law's own xi, ref and k
                pt |= law_inputs({g: range(n) for g, n in groups.items()}, pt, rng)
            pt |= {n: rng.uniform(0.2, 2.0, f.size1_in(n)) for n in f.name_in() if n not in pt}  # a shorthand's
            args = [pt[n] for n, _ in contract(model)[name][0]]
            worst = max(worst, rel_err(call(ext, *args), call(f, *args)))
    assert worst <= 1e-12


# --- loader errors ------------------------------------------------------------------------
def _raises(root: Path, model: str = "nominal") -> str:
    with pytest.raises(GeneratedFilesError) as info:
        load_model(model, root=root)
    msg = str(info.value)
    shown = generated_root() if root is None else root
    assert f"linkedftc derive --out {shown}" in msg, "the fix for a folder outside the checkout"
    assert "make generate" not in msg
    assert "\n" not in msg, "one line"
    return msg


def test_loader_missing_manifest(gen_copy):
    (gen_copy / "manifest.json").unlink()
    msg = _raises(gen_copy)
    assert str(gen_copy / "manifest.json") in msg and "missing" in msg


#: Manifests of the wrong shape: each must be one GeneratedFilesError line, never a traceback.
BAD_MANIFESTS = {
    "syntax": "{not json",
    "empty": "",
    "empty-object": "{}",
    "list": "[1, 2]",
    "string": '"manifest"',
    "number": "3",
    "not-utf8": b"\xff\xfe{}",
    "functions-not-list": {"functions": {"M": 1}},
    "function-entry-string": {"functions": ["M"]},
    "function-name-a-path": {"functions": [{"name": "../../outside"}]},
    "function-name-number": {"functions": [{"name": 7}]},
    "files-a-list": {"files": ["M.casadi"]},
    "file-outside": {"files": {"../elsewhere.casadi": "0" * 64}},
    "file-absolute": {"files": {"/etc/passwd": "0" * 64}},
    "sha-not-string": {"files": {"M.casadi": 1}},
    "casadi-not-string": {"casadi": 3.8},
    "parameters-string": {"parameters": "a1 a2"},
    "parameters-numbers": {"parameters": [1, 2]},
    "no-files": {"files": None},
    "no-parameter-info": {"parameter_info": None},
    "parameter-info-not-list": {"parameter_info": {"a1": 0.3}},
    "parameter-info-one-entry": {"parameter_info": [{"name": "a1", "unit": "m", "default": 0.3,
                                                     "bound": "nonnegative", "description": ""}]},
    "redundancy-rows-strings": {"redundancy": ["1111"]},
    "redundancy-rank-string": {"redundancy": [{"sigma": "1111", "rank": "2", "compensable": "always",
                                                "singular_set": ""}]},
    "no-chain": {"chain": None},
    "chain-a-list": {"chain": ["x", "y"]},
    "no-measured-signals": {"measured_signals": None},
    "measured-signals-a-string": {"measured_signals": "x y"},
}


@pytest.mark.parametrize("name", list(BAD_MANIFESTS))
def test_loader_manifest_of_the_wrong_shape(gen_copy, name):
    bad = BAD_MANIFESTS[name]
    path = gen_copy / "manifest.json"
    if isinstance(bad, dict):
        man = json.loads(path.read_text())
        for key, value in bad.items():
            if value is None:
                del man[key]
            else:
                man[key] = value
        path.write_text(json.dumps(man))
    elif isinstance(bad, bytes):
        path.write_bytes(bad)
    else:
        path.write_text(bad)
    msg = _raises(gen_copy)
    assert str(path) in msg and "corrupt manifest" in msg


def _wheels_of_three(c: dict) -> None:
    c["wheels"] = c["wheels"][:3]


#: The chain of a manifest damaged: what to change -> what the one line must say.
BAD_CHAINS = {
    "robots-zero": (lambda m: m["chain"].update(robots=0), "'chain' robots = 0, not a number of robots >= 1"),
    "robots-text": (lambda m: m["chain"].update(robots="2"), "'chain' robots = '2'"),
    "coordinates-short": (lambda m: m["chain"].update(coordinates=m["chain"]["coordinates"][:3]),
                          "'chain' coordinates must be a list of 4 names for 2 robots"),
    "wheels-odd": (lambda m: _wheels_of_three(m["chain"]), "'chain' wheels must be a list of 4 names"),
    "wheels-repeated": (lambda m: m["chain"].update(wheels=m["chain"]["wheels"][:1] * 4), "wheels distinct names"),
    "torques-missing": (lambda m: m["chain"].pop("torques"), "'chain' torques must be a list of 4 names"),
    "eta-units-short": (lambda m: m["chain"].update(eta_units=["m/s"]), "one unit per name of eta"),
    "points-numbers": (lambda m: m["chain"].update(points=[1, 2]), "'chain' points must be a list"),
    "tracked-point-unknown": (lambda m: m["chain"].update(tracked_point="Q9"), "tracked_point 'Q9'"),
    "law-unknown": (lambda m: m["chain"].update(kinematic_law="mine"),
                    "kinematic_law must be one of its kinematic_laws or null"),
    "links-missing": (lambda m: m["chain"].update(links=[]), "'chain' links must hold 1 entries"),
    "robot-parameters-short": (lambda m: m["chain"].update(robot_parameters=[{}]), "one entry per robot (2)"),
    "robot-heading-unknown": (lambda m: m["chain"]["robot_parameters"][0].update(heading="theta9"),
                              "'chain' robot_parameters[1] needs its heading"),
    "robot-point-unknown": (lambda m: m["chain"]["robot_parameters"][1].update(centre_point="C9"),
                            "'chain' robot_parameters[2] needs its heading"),
    "robots-share-a-wheel": (lambda m: m["chain"]["robot_parameters"][1].update(wheels=["1r", "2l"]),
                             "share out the headings and the wheels"),
    "hinge-point-unknown": (lambda m: m["chain"]["links"][0].update(hinge_point="H7"), "hinge_point"),
    "torque-unit-missing": (lambda m: m["chain"].pop("torque_unit"), "'chain' torque_unit must be a string"),
    "signals-other-order": (lambda m: m.update(measured_signals=m["measured_signals"][::-1]),
                            "'measured_signals' must list the chain's coordinates, then eta"),
    "sigma-of-three": (lambda m: m["redundancy"][0].update(sigma="111"),
                       "'redundancy' sigma must have one digit per wheel (4)"),
}


@pytest.mark.parametrize("case", list(BAD_CHAINS))
def test_loader_checks_the_chain(gen_copy, case):
    """A manifest whose chain or measured signals are broken: one line that names the entry."""
    change, says = BAD_CHAINS[case]
    path = gen_copy / "manifest.json"
    man = json.loads(path.read_text())
    change(man)
    path.write_text(json.dumps(man))
    msg = _raises(gen_copy)
    assert "corrupt manifest" in msg and says in msg, msg


@pytest.mark.parametrize("model", list(VARIANTS))  # reads generated/ only: fast for every model
def test_the_model_exposes_its_chain(model, loaded):
    """Sizes and names of the chain from the manifest: N + 2 coordinates, 2N wheels and torques,
    the measured signals q then eta, the kinematic law and its reason, the points' names."""
    gm, m = loaded[model], VARIANTS[model]
    n = gm.n_robots
    assert n == m.n_robots and len(gm.coordinates) == n + 2 and len(gm.wheels) == len(gm.torques) == 2 * n
    assert gm.measured_signals == (*gm.coordinates, *gm.eta_names)
    assert set(gm.signal_units) == set(gm.measured_signals)
    assert gm.chain.tracked_heading == gm.coordinates[2]
    assert (gm.kinematic_law is not None) == bool(m.kinematic_law) and gm.kinematic_law_reason
    assert len(gm.robot_parameters) == n and len(gm.link_parameters) == n - 1
    assert gm["points"].size2_out(0) == len(gm.points)
    assert [gm.chain.wheels_of(i) for i in range(1, n + 1)] == [gm.wheels[2 * i: 2 * i + 2] for i in range(n)]


def test_loader_names_the_fix_for_a_manifest_without_parameter_info(gen_copy):
    path = gen_copy / "manifest.json"
    man = json.loads(path.read_text())
    del man["parameter_info"]
    path.write_text(json.dumps(man))
    msg = _raises(gen_copy)
    assert "no 'parameter_info' entry" in msg and f"linkedftc derive --out {gen_copy}" in msg


#: One entry of parameter_info damaged: (field, value, what the message says).
BAD_PARAMETER_ENTRIES = {
    "bound-unknown": ("bound", "large", "bound 'large'"),
    "bound-missing": ("bound", None, "bound None"),
    "default-out-of-bound": ("default", -1.0, "default -1.0, not a finite positive number"),
    "default-zero-positive": ("default", 0.0, "default 0.0, not a finite positive number"),
    "default-string": ("default", "1.7", "default '1.7'"),
    "default-bool": ("default", True, "default True"),
    "unit-missing": ("unit", None, "needs a 'unit'"),
    "name-other": ("name", "length", "one {name, unit, default, bound, description} entry per name"),
}


@pytest.mark.parametrize("case", list(BAD_PARAMETER_ENTRIES))
def test_loader_checks_each_parameter_entry(gen_copy, case):
    key, value, says = BAD_PARAMETER_ENTRIES[case]
    path = gen_copy / "manifest.json"
    man = json.loads(path.read_text())
    entry = next(e for e in man["parameter_info"] if e["name"] == "d")
    if value is None:
        del entry[key]
    else:
        entry[key] = value
    path.write_text(json.dumps(man))
    msg = _raises(gen_copy)
    assert "corrupt manifest" in msg and says in msg


@pytest.mark.parametrize("model", MODELS)
def test_manifest_declares_every_parameter(model, loaded):
    """parameter_info: each name of p with the unit, default, bound and description declared
    once in derivation/description/model.py; the default keeps its bound."""
    gm = loaded[model]
    info = gm.parameter_info
    assert [e["name"] for e in info] == list(gm.parameters)
    want = [p.info() for p in VARIANTS[model].declarations]
    assert list(info) == want
    for e in info:
        assert e["unit"] and e["description"] and e["bound"] in ("positive", "nonnegative", "real")
        assert {"positive": e["default"] > 0, "nonnegative": e["default"] >= 0, "real": True}[e["bound"]]


def test_symbols_carry_their_declared_bound():
    """The derivation assumes exactly what a scenario may set: the symbol's SymPy assumption is
    the declared bound (positive=True, nonnegative=True, real=True)."""
    for variant in VARIANTS.values():
        for p in variant.declarations:
            assert p.symbol.name == p.name
            assert p.symbol.assumptions0.get(p.bound) is True, (p.name, p.symbol.assumptions0)
            if p.bound == "nonnegative":
                assert p.symbol.is_positive is None, f"{p.name}: 0 is allowed, so it must not be assumed > 0"


def test_a_declaration_that_breaks_its_bound_is_refused():
    from linkedftc.derivation.description.chain import ChainModel, Link
    from linkedftc.derivation.description.model import PAPER_LINK, Parameter, robot

    with pytest.raises(ValueError, match="default -5.0 is not positive"):
        Parameter("m_L", "kg", -5.0, "positive", "link mass")
    with pytest.raises(ValueError, match="bound 'big' is not one of positive, nonnegative, real"):
        Parameter("m_L", "kg", 5.0, "big", "link mass")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="'d' is used by links\\[1\\].d and by links\\[1\\].mass"):
        ChainModel("twice", "d again", robots=(robot(1), robot(2)),
                   links=(Link(d=PAPER_LINK.d, mass=Parameter("d", "kg", 1.0, "positive", "mass")),))


def test_manifest_shape_error_through_the_cli(gen_copy):
    """The same from the command line: exit 2, one line, no traceback."""
    (gen_copy / "manifest.json").write_text('{"files": "x"}')
    env = {**os.environ, "LINKEDFTC_GENERATED": str(gen_copy)}
    res = subprocess.run([sys.executable, "-m", "linkedftc", "simulate", "paper", "--duration", "1", "--out",
                          str(gen_copy.parent / "run")], capture_output=True, text=True, env=env, timeout=120)
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "corrupt manifest" in lines[0] and "LINKEDFTC_GENERATED" in lines[0]
    assert not (gen_copy.parent / "run").exists()


def test_root_without_any_model_is_one_line(tmp_path, monkeypatch):
    monkeypatch.setenv("LINKEDFTC_GENERATED", str(tmp_path / "nothing-here"))
    with pytest.raises(GeneratedFilesError, match=r"nothing-here \(\$LINKEDFTC_GENERATED\): no generated models"):
        available_models()


def test_hint_follows_the_layout(tmp_path, monkeypatch):
    """make generate in a checkout, reinstall for the wheel's copy, derive --out elsewhere."""
    from linkedftc.model import generated

    assert "make generate" in regenerate_hint(GENERATED) and "make generate" in regenerate_hint(GENERATED / "friction")
    packaged = tmp_path / "site-packages" / "linkedftc" / "_generated"
    (packaged / "friction").mkdir(parents=True)
    monkeypatch.setattr(generated, "PACKAGED_FOLDER", packaged)
    assert "pip install --force-reinstall linkedftc" in regenerate_hint(packaged / "friction")
    assert is_installed_copy(packaged / "friction") and not is_installed_copy(tmp_path)
    (tmp_path / "mine" / "friction").mkdir(parents=True)
    (tmp_path / "mine" / "manifest.json").write_text("{}")
    assert f"linkedftc derive --out {tmp_path / 'mine'}`" in regenerate_hint(tmp_path / "mine" / "friction")


def test_runtime_reads_the_checkout_from_a_checkout():
    """An editable install reads the repository's generated/, so `make generate` takes effect."""
    from linkedftc.model import generated

    assert generated.running_from_checkout()
    assert generated.DEFAULT_FOLDER == GENERATED


def test_derivation_is_imported_under_one_name_only():
    """Only linkedftc.derivation: a top-level `derivation` would duplicate every module."""
    import linkedftc.derivation.emission.emit as installed

    assert Path(installed.__file__).parent == ROOT / "derivation" / "emission"
    assert not [m for m in sys.modules if m == "derivation" or m.startswith("derivation.")]


def test_loader_corrupt_casadi_file(gen_copy):
    path = gen_copy / "eta_dot.casadi"
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x01
    path.write_bytes(bytes(data))
    msg = _raises(gen_copy)
    assert str(path) in msg and "SHA-256" in msg


def test_loader_unloadable_casadi_file_with_matching_hash(gen_copy):
    """A file CasADi cannot read is reported even when manifest.json vouches for it."""
    path = gen_copy / "eta_dot.casadi"
    path.write_bytes(path.read_bytes()[:200])
    man = json.loads((gen_copy / "manifest.json").read_text())
    man["files"]["eta_dot.casadi"] = hashlib.sha256(path.read_bytes()).hexdigest()
    (gen_copy / "manifest.json").write_text(json.dumps(man))
    msg = _raises(gen_copy)
    assert str(path) in msg and "CasADi cannot load it" in msg


def test_loader_missing_casadi_file(gen_copy):
    (gen_copy / "friction" / "M.casadi").unlink()
    msg = _raises(gen_copy, "friction")
    assert str(gen_copy / "friction" / "M.casadi") in msg and "missing" in msg
    assert load_model("nominal", root=gen_copy).functions.keys() == set(contract("nominal"))


def test_loader_other_casadi_version(gen_copy):
    man = json.loads((gen_copy / "manifest.json").read_text())
    man["casadi"] = "3.0.0"
    (gen_copy / "manifest.json").write_text(json.dumps(man))
    msg = _raises(gen_copy)
    assert "3.0.0" in msg and ca.__version__ in msg
    assert str(gen_copy / "manifest.json") in msg


def test_loader_unknown_function_name(gen_copy):
    gm = load_model("nominal", root=gen_copy)
    with pytest.raises(GeneratedFilesError, match="no generated function 'nope'.*linkedftc derive --out"):
        gm["nope"]


def test_loader_honours_environment_variable(gen_copy, monkeypatch):
    (gen_copy / "friction" / "manifest.json").unlink()
    monkeypatch.setenv("LINKEDFTC_GENERATED", str(gen_copy))
    msg = _raises(None, "friction")
    assert str(gen_copy / "friction" / "manifest.json") in msg


# --- `linkedftc models` ------------------------------------------------------------------------
def test_models_lists_each_model_with_its_parameters(capsys):
    from linkedftc.cli import main

    assert main(["models", "--json"]) == 0
    items = {it["model"]: it for it in json.loads(capsys.readouterr().out)}
    assert sorted(items) == sorted(VARIANTS)
    for model, it in items.items():
        assert [p["name"] for p in it["parameters"]] == [str(s) for s in VARIANTS[model].parameters]
        assert it["functions"] == [s.name for s in emit.specs_for(VARIANTS[model])]
        assert it["robots"] == VARIANTS[model].n_robots and it["wheels"] == list(VARIANTS[model].wheels)
        assert (it["kinematic_law"] is None) == (VARIANTS[model].kinematic_law is None)
        assert Path(it["folder"]) == (GENERATED if model == "nominal" else GENERATED / model)
    assert {p["name"]: p["default"] for p in items["friction"]["parameters"]}["m1"] == 30.0
    for model, it in items.items():  # the listing is the manifest's declaration, nothing added
        assert it["parameters"] == [p.info() for p in VARIANTS[model].declarations]
    assert main(["models"]) == 0
    text = capsys.readouterr().out
    assert f"models in {GENERATED} (the checkout's generated/)" in text
    assert "friction  (2 robots, wheels 1r 1l 2r 2l; 28 functions" in text  # 2: the flat law's shorthands
    assert "chain-3  (3 robots" in text and 'simulate: [controller] kinematic = "flat" (default): tracks P3' in text
    assert 'simulate: [controller] kinematic = "lookahead": tracks P1 + ell h(theta1); gains kappa0, ell, k4' in text
    assert 'simulate: [controller] kinematic = "paper" (default): tracks P2; gains k1, k2, k3, k4' in text
    lines = text.splitlines()
    for row in ("c1     = 0        N m s/rad  >= 0  viscous friction", "Im1    = 15.625   kg m^2     > 0   Robot 1",
                "a1     = 0.3      m          >= 0  Robot 1"):
        assert any(line.strip().startswith(row) for line in lines), row


def test_models_names_a_damaged_model_and_lists_the_rest(gen_copy, monkeypatch, capsys):
    from linkedftc.cli import main

    (gen_copy / "friction" / "manifest.json").write_text('{"functions": 3}')
    monkeypatch.setenv("LINKEDFTC_GENERATED", str(gen_copy))
    assert main(["models"]) == 2
    res = capsys.readouterr()
    assert "nominal  (2 robots, wheels 1r 1l 2r 2l; 28 functions" in res.out and "$LINKEDFTC_GENERATED" in res.out
    errors = res.err.strip().splitlines()
    assert len(errors) == 1 and str(gen_copy / "friction" / "manifest.json") in errors[0]
    assert errors[0].startswith("linkedftc models: error: ") and "corrupt manifest" in errors[0]
