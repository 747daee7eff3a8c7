"""The redundancy (21) of chains with hinge offsets from their structure (issue 19, items 2 and 5):
linkedftc/model/redundancy_offsets.py's rule against the numeric rank of Bbar sigma for every pattern,
its singular sets against points built on them, and the shipped offset-chain-5 end to end."""

from __future__ import annotations

import itertools
import json
import math
import random
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from linkedftc.cli import main
from linkedftc.derivation.checks.chain.energy import kinematic_angles
from linkedftc.derivation.checks.chain.points import configurations_at, default_parameters, relative_angles
from linkedftc.derivation.description import model as mdl
from linkedftc.derivation.description.reader import read_description
from linkedftc.derivation.reduction import offset_redundancy
from linkedftc.derivation.reduction.offset_redundancy import offset_rule, singular_configurations
from linkedftc.derivation.reduction.redundancy_structure import on_axle_rule, structural_table
from linkedftc.derivation.reduction.structured import structured_dynamics
from linkedftc.derivation.reduction.structured_checks import sample_points
from linkedftc.model.generated import load_model, model_manifest
from linkedftc.model.patterns import Pattern, compensability
from linkedftc.model.redundancy_offsets import OFF_AXLE, offset_row
from linkedftc.model.redundancy_rule import rule_row
from linkedftc.scenarios.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
TOL = 1e-8  # sigma_2 / sigma_1 below this: rank < 2

#: Five-robot chains by their links' offsets (None: on the axle); k = the robots omega_1 reaches.
LAYOUTS = {"every link off the axle (k = 5)": [0.15, 0.15, 0.15, 0.15],
           "offset-chain-5's links (k = 3)": [0.15, 0.15, None, 0.15],
           "offsets of both signs, the last link on the axle (k = 4)": [-0.2, 0.1, 0.3, None],
           "one offset (k = 2)": [0.15, None, None, None]}


def _chain(offsets):
    links = [{"d": 1.7} if e is None else {"d": 1.7, "e": e} for e in offsets]
    return read_description({"robots": len(offsets) + 1, "description": "a test chain", "links": links},
                            "test", default_name="test-chain")


def _rank(B: np.ndarray) -> int:
    sv = np.linalg.svd(B, compute_uv=False)
    return 0 if sv[0] < 1e-12 else 2 if len(sv) > 1 and sv[1] / sv[0] >= TOL else 1


def _q(phi, rng: random.Random) -> np.ndarray:
    """q = [x, y, theta_N, ..., theta_1] with theta_i - theta_(i+1) = phi[i-1]."""
    theta = [rng.uniform(-math.pi, math.pi)]
    for f in reversed(list(phi)):
        theta.append(theta[-1] + f)
    return np.array([rng.uniform(-5, 5), rng.uniform(-5, 5), *theta])


@pytest.mark.parametrize("layout", LAYOUTS)
def test_the_rule_is_the_numeric_rank_of_every_pattern_and_its_singular_sets_lose_rank(layout):
    """All 1024 patterns: the rule's rank is the generic rank of Bbar sigma at 6 random admissible points, and at
    points built on each generic row's sets A and B (defaults and random parameters) Bbar sigma has rank 1
    while Bbar itself keeps rank 2."""
    model = _chain(LAYOUTS[layout])
    st = structured_dynamics(model, [])
    fB = st.numeric("Bbar", ("q", "p"))
    points = sample_points(st, 6)
    bbars = [np.array(fB(q, p)) for q, p in points[1:]]
    rule = offset_rule(model)
    names = [p.name for p in model.declarations]
    rng = random.Random(5)
    kinds, on_sets = {}, 0
    for sigma in itertools.product((1, 0), repeat=len(model.wheels)):
        rank, kind, where = offset_row("".join(map(str, sigma)), model.wheels, rule)
        cols = [j for j, s in enumerate(sigma) if s]
        assert max(_rank(B[:, cols]) if cols else 0 for B in bbars) == rank, sigma
        assert (where == "everywhere") == (kind == "never") and (where == "") == (kind == "always")
        kinds[kind] = kinds.get(kind, 0) + 1
        for _, p in (points[0], points[1]) if kind == "generic" else ():
            for which, phi in singular_configurations(model, sigma, dict(zip(names, map(float, p), strict=True)),
                                                      rng):
                B = np.array(fB(_q(phi, rng), p))
                assert _rank(B) == 2 and _rank(B[:, cols]) == 1, (sigma, which, phi)
                on_sets += 1
    assert set(kinds) == {"always", "generic", "never"} and on_sets > 300


def test_on_an_on_axle_chain_the_rule_is_the_on_axle_rule():
    """With every hinge on an axle omega_1 reaches robot 1 only (k = 1), and the rule for offsets gives the
    on-axle rule's rank and kind for each of the 1024 patterns of chain-5."""
    model = mdl.uniform_chain(5)
    rule, axle = offset_rule(model), on_axle_rule(model)
    assert rule["reached"] == 1 and rule["kind"] == OFF_AXLE
    for sigma in itertools.product("10", repeat=10):
        label = "".join(sigma)
        assert offset_row(label, model.wheels, rule)[:2] == rule_row(label, model.wheels, axle)[:2], label


def test_offset_chain_3s_closed_form_table_agrees_with_the_rule_on_every_row():
    """offset-chain-3 (closed form route, every pattern searched numerically on a grid): the rule gives every
    row's rank and kind.  Two rows, 101001 and its mirror image 010110, have an isolated singular point within
    EDGE of the kinematic singular set, where the grid's local searches do not look: the table takes it from the
    rule's construction (redundancy._structural_points), and there the emitted Bbar sigma loses rank."""
    model = mdl.MODELS["offset-chain-3"]
    rule = offset_rule(model)
    rows = {row["sigma"]: row for row in model_manifest("offset-chain-3")["redundancy"]}
    fB = load_model("offset-chain-3")["Bbar"]
    p = np.array([float(d.default) for d in model.declarations])
    par = {d.name: float(d.default) for d in model.declarations}
    for label, row in rows.items():
        assert offset_row(label, model.wheels, rule)[:2] == (row["rank"], row["compensable"]), label
    for label in ("101001", "010110"):
        sigma = tuple(int(c) for c in label)
        ((_, phi),) = singular_configurations(model, sigma, par, random.Random(1))
        assert np.all(np.abs(phi) < math.pi / 2 - 0.1)  # inside the searched box, EDGE = 0.1 from its edge
        d1, d2, e2 = (par[n] for n in ("d1", "d2", "e2"))  # the heading-rate determinant keeps its sign
        assert d1 * math.cos(phi[0]) * math.cos(phi[1]) + e2 * math.sin(phi[0]) * math.sin(phi[1]) > 0
        assert np.allclose(rows[label]["singular_points"], [phi], atol=1e-6)
        B = np.array(fB(_q(phi, random.Random(2)), p))
        assert _rank(B) == 2 and _rank(B[:, [j for j, s in enumerate(sigma) if s]]) == 1


def test_a_wrong_rule_or_a_wrong_singular_set_fails_the_derive_check(monkeypatch):
    """The check at derive time is not a restatement: omega_1 said to reach one robot fewer, or the singular
    sets' link angles moved by 0.05 rad, each raise."""
    st = structured_dynamics(mdl.MODELS["offset-chain-5"], [])
    k = offset_redundancy.reached(st.model)
    monkeypatch.setattr(offset_redundancy, "reached", lambda model: k - 1)
    with pytest.raises(RuntimeError, match="the structural redundancy rule gives rank|keeps rank 2"):
        structural_table(st)
    monkeypatch.undo()
    solve = offset_redundancy._solve
    monkeypatch.setattr(offset_redundancy, "_solve", lambda *a: solve(*a) + 0.05)
    with pytest.raises(RuntimeError, match="keeps rank 2 on the singular set"):
        structural_table(st)


def test_the_shipped_offset_chain_5_carries_the_rule_and_its_banks_fail_up_to_eight_wheels():
    m = model_manifest("offset-chain-5")
    assert m["derivation_route"]["route"] == "structured" and m["chain"]["robots"] == 5
    assert m["redundancy_method"]["method"] == "structure (hinge offsets)"
    rule = m["redundancy_rule"]
    assert rule["kind"] == OFF_AXLE and rule["reached"] == 3
    assert [law["name"] for law in m["kinematic_laws"]] == ["lookahead"]
    wheels = tuple(m["chain"]["wheels"])
    # not listed in the manifest (more than two failed wheels): from the rule
    assert compensability(Pattern.from_label("0000111111", wheels), m) == (2, "always", "")
    assert compensability(Pattern.from_label("0000001111", wheels), m) == (1, "never", "everywhere")
    rank, kind, where = compensability(Pattern.from_label("1000001100", wheels), m)
    assert (rank, kind) == (2, "generic") and where.startswith("[the motion v5 = 0 (robots 4-5 at rest")
    for name in ("offset-chain-5", "offset-chain-5-noise-free"):
        sc = load_scenario(name)
        assert sc.model == "offset-chain-5" and sc.law == "lookahead"
        assert [f.pattern.label for f in sc.failures] == [p.label for p in sc.bank]
        assert all(compensability(p, m)[1] == "always" for p in sc.bank)
        assert sorted(len(p.failed) for p in sc.bank) == [0, 2, 3, 7, 8]


def test_a_bank_pattern_the_rule_calls_never_is_refused_in_one_line_with_exit_2(tmp_path, capsys):
    text = (ROOT / "src/linkedftc/scenarios/offset-chain-5.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('"1000111111", "1100000000"', '"1000111111", "0000001111"', 1))
    assert main(["simulate", str(bad), "--no-plots", "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bank[3]" in err[0] and "not compensable: rank(B_bar sigma) = 1 < 2 everywhere" in err[0]
    assert "both wheels of Robots 1, 2, 3 failed" in err[0] and not (tmp_path / "run").exists()


def test_an_offset_the_rule_rests_on_set_to_zero_is_refused_with_exit_2(tmp_path, capsys):
    """With e1 = 0 omega_1 would reach robot 1 only, and the bank's "0011111111" would be never compensable."""
    assert main(["simulate", "offset-chain-5", "--set", "parameters.e1=0", "--no-plots", "--out",
                 str(tmp_path / "run")]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "parameters.e1 = 0: the redundancy rule (21) of model 'offset-chain-5' holds for e1, e2 != 0" in line
    assert not (tmp_path / "run").exists()
    wheels = tuple(model_manifest("offset-chain-5")["chain"]["wheels"])
    axle = offset_rule(_chain([None, 0.15, None, 0.15]))  # e1 = 0: the same chain with link 1 on the axle
    assert offset_row("0011111111", wheels, axle)[1] == "never"


def test_the_energy_checks_stop_angle_is_the_kinematic_singularity():
    """psi_i = phi_i on an axle (on-axle chains stop as before); with offsets |psi_2| = pi/2 exactly where the
    heading-rate determinant of offset-chain-3, d1 cos phi1 cos phi2 + e2 sin phi1 sin phi2, vanishes."""
    axle = mdl.uniform_chain(5)
    phis = np.array([[0.3, -1.2], [0.1, 0.4], [-0.7, 1.25], [1.0, 0.0]])
    q = configurations_at(axle, phis)
    assert np.array_equal(kinematic_angles(axle, q, default_parameters(axle, 2)), relative_angles(axle, q))
    model = mdl.MODELS["offset-chain-3"]
    p = default_parameters(model, 3)
    d1, e2 = (float(model.declarations[[d.name for d in model.declarations].index(n)].default) for n in ("d1", "e2"))
    phi1 = np.array([0.4, 0.7, -1.0])
    phi2 = np.arctan(-d1 * np.cos(phi1) / (e2 * np.sin(phi1)))
    q = configurations_at(model, np.vstack([phi1, phi2]))
    psi = kinematic_angles(model, q, p)
    assert np.allclose(np.cos(psi[1]), 0, atol=1e-12) and np.array_equal(psi[0], relative_angles(model, q)[0])


@pytest.mark.slow
@pytest.mark.parametrize("name", ["offset-chain-5", "offset-chain-5-noise-free"])
def test_simulate_offset_chain_5_passes_its_verdict(name, tmp_path, loop_cache):
    """200 s, five windows, 2 to 8 failed wheels: `linkedftc simulate NAME --expect-verdict pass` exits 0."""
    proc = subprocess.run([sys.executable, "-m", "linkedftc", "simulate", name, "--no-plots", "--out",
                           str(tmp_path / "run"), "--expect-verdict", "pass"], capture_output=True, text=True,
                          timeout=600, env={**__import__("os").environ, "LINKEDFTC_CACHE": str(loop_cache)})
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    windows = json.loads((tmp_path / "run" / "summary.json").read_text())["verdict"]["windows"]
    assert len(windows) == 5 and all(w["passed"] for w in windows)


@pytest.mark.slow
def test_verify_model_offset_chain_5_verifies_every_check(capsys):
    """Among them the energy balance, whose trajectories stop near the kinematic singularity that hinge
    offsets move inside |theta_i - theta_(i+1)| < pi/2 (energy.kinematic_angles), and the rule."""
    assert main(["verify", "--model", "offset-chain-5", "--json"]) == 0
    records = {r["id"]: r for r in json.loads(capsys.readouterr().out)}
    assert all(r["status"] == "verified" for r in records.values()), records
    assert "200 of 200 patterns agree" in records["redundancy"]["detail"]
