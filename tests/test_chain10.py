"""A chain of ten robots end to end (issue 19, "done when"): the shipped description chain-10 derives by the
structured route with the look-ahead law, verifies (checks/chain/structured_verify.py), and its scenarios
pass with a fault schedule the redundancy rule calls compensable."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from linkedftc.cli import main
from linkedftc.derivation.checks.chain.structured_verify import CHECKS, KANE_MAX_ROBOTS, run_structured_checks
from linkedftc.derivation.derive import derive
from linkedftc.derivation.description import model as mdl
from linkedftc.derivation.laws.flat_law import FLAT_MAX_ROBOTS
from linkedftc.derivation.laws.tracking_laws import law_names, skipped_laws
from linkedftc.model.generated import model_manifest
from linkedftc.model.patterns import compensability
from linkedftc.scenarios.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("n", range(3, 11))
def test_every_on_axle_chain_from_three_robots_has_the_look_ahead_law_and_the_flat_law_up_to_four(n):
    model = mdl.uniform_chain(n)
    assert law_names(model) == (("flat", "lookahead") if n <= FLAT_MAX_ROBOTS else ("lookahead",))
    assert [s["name"] for s in skipped_laws(model)] == ([] if n <= FLAT_MAX_ROBOTS else ["flat"])


def test_the_shipped_chain_10_is_structured_with_the_look_ahead_law_of_ten_robots():
    m = model_manifest("chain-10")
    assert m["derivation_route"]["route"] == "structured" and m["chain"]["robots"] == 10
    (law,) = m["kinematic_laws"]
    assert law["name"] == "lookahead" and len(law["zero_dynamics"]["links"]) == 9
    assert "every one of the 9 links is stable in forward motion" in law["zero_dynamics"]["conclusion"]
    assert m["skipped_laws"][0]["name"] == "flat" and "look-ahead law" in m["skipped_laws"][0]["why"]


def test_verify_model_chain_10_checks_the_structured_route_against_its_files(capsys):
    assert main(["verify", "--model", "chain-10", "--json"]) == 0
    records = {r["id"]: r for r in json.loads(capsys.readouterr().out)}
    assert all(r["status"] == "verified" for r in records.values()), records
    for rid in ("M-spd", "M1bar-spd", "StAt", "rank-A", "rank-S", "energy", "route-M1bar", "route-eta_dot",
                "casadi-functions", "casadi-eta_dot", "casadi-lookahead_eta_c", "redundancy"):
        assert rid in records
    assert "kane" not in records and "Kane's method" in records["route-eta_dot"]["detail"]


@pytest.mark.slow
def test_a_structured_chain_of_five_is_checked_by_kane_as_well():
    """chain-5 (not shipped: no generated files to compare) against Kane's method, the third route."""
    assert KANE_MAX_ROBOTS >= 5
    checks = [name for name in CHECKS if name != "CasADi files = derived now"]
    records = {r.id: r for r in run_structured_checks(derive(mdl.uniform_chain(5)), checks=checks)}
    assert records["kane"].status == "verified" and all(r.status == "verified" for r in records.values())


def test_a_wrong_structured_graph_fails_the_second_route():
    """The projection route is a check, not a restatement: a changed M (one body's mass doubled in M only)
    fails route-M1bar."""
    dv = derive(mdl.uniform_chain(5))
    st = dv.structured
    st.sx["M"] = st.sx["M"] * 1.01
    records = {r.id: r for r in run_structured_checks(dv, checks=["projection = virtual power"])}
    assert records["route-M1bar"].status == "failed" and records["route-eta_dot"].status == "failed"


@pytest.mark.parametrize("name", ["chain-10", "chain-10-noise-free"])
def test_the_scenarios_bank_and_schedule_are_always_compensable_by_the_rule(name):
    sc = load_scenario(name)
    manifest = model_manifest("chain-10")
    assert sc.model == "chain-10" and sc.law == "lookahead" and len(sc.failures) == 5
    assert "redundancy_rule" in manifest
    for pattern in sc.bank:
        assert compensability(pattern, manifest)[1] == "always", pattern.label
    assert [f.pattern.label for f in sc.failures] == [p.label for p in sc.bank]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["chain-10", "chain-10-noise-free"])
def test_simulate_chain_10_passes_its_verdict(name, tmp_path, loop_cache):
    """200 s, five windows: `linkedftc simulate NAME --expect-verdict pass` exits 0 (about 10 s each here,
    once the loop is compiled)."""
    proc = subprocess.run([sys.executable, "-m", "linkedftc", "simulate", name, "--no-plots", "--out",
                           str(tmp_path / "run"), "--expect-verdict", "pass"], capture_output=True, text=True,
                          timeout=600, env={**__import__("os").environ, "LINKEDFTC_CACHE": str(loop_cache)})
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    windows = summary["verdict"]["windows"]
    assert len(windows) == 5 and all(w["passed"] for w in windows)
