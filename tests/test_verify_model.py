"""`linkedftc verify --model NAME`: the model-independent checks, for every shipped model, and
proof that each check fails on a deliberately wrong derivation."""

from __future__ import annotations

import dataclasses
import json

import pytest
import sympy as sp
from conftest import shipped_models

from linkedftc.derivation.description.model import MODELS

#: Models checked in the default run: those conftest's session `derived` gives in under ~25 s
#: (test_generated derives them too); offset-hitch and chain-3 are `slow`.
#: Every check's record ids, whatever the model (one casadi-<function> per generated function).
IDS = {"M-spd", "M1bar-spd", "StAt", "rank-A", "rank-S", "energy", "kane", "casadi-functions", "redundancy"}

_records: dict = {}


@pytest.fixture(scope="module")
def generic():
    from linkedftc.derivation.checks.chain import verify as verify_generic
    return verify_generic


def records_of(name, derived, generic):
    if name not in _records:
        _records[name] = generic.run_model_checks(derived(name))
    return _records[name]


@pytest.mark.parametrize("name", shipped_models())
def test_every_check_passes(name, derived, generic):
    from linkedftc.model.generated import load_model

    recs = records_of(name, derived, generic)
    failed = [f"{r.id}: {r.detail}" for r in recs if r.status != "verified"]
    assert not failed, "\n".join(failed)
    ids = [r.id for r in recs]
    assert len(ids) == len(set(ids))
    functions = [f["name"] for f in load_model(name).manifest["functions"]]
    assert set(ids) == IDS | {f"casadi-{f}" for f in functions}
    assert all(r.equation and r.detail for r in recs)


def _perturbed(dv, **changes):
    """``dv`` with some expressions replaced: ``changes[key] = f(expr) -> new expr``."""
    exprs = dict(dv.exprs)
    for key, f in changes.items():
        exprs[key] = f(exprs[key])
    return dataclasses.replace(dv, exprs=exprs)


def _bump(i: int, j: int, by):
    def f(m: sp.Matrix) -> sp.Matrix:
        m = m.copy()
        m[i, j] += by
        return m
    return f


def _relabel_never(dv):
    """The redundancy table with its first 'never' row relabelled 'always'."""
    table = list(dv.redundancy)
    k = next(i for i, r in enumerate(table) if r.compensable == "never" and sum(r.sigma) >= 2)
    table[k] = dataclasses.replace(table[k], compensable="always", generic_rank=2)
    return dataclasses.replace(dv, redundancy=table)


#: A wrong derivation -> the checks it must fail (names of CHECKS, ids that must fail).
WRONG = {
    "M not symmetric": (lambda dv: _perturbed(dv, M=_bump(0, 1, sp.Rational(1, 1000))),
                        ["M symmetric positive definite"], {"M-spd"}),
    "M1bar indefinite": (lambda dv: _perturbed(dv, M1bar=_bump(1, 1, -10**6)),
                         ["M1bar symmetric positive definite"], {"M1bar-spd"}),
    "S off the constraints": (lambda dv: _perturbed(dv, S=_bump(0, 1, sp.Rational(1, 1000))),
                              ["constraints"], {"StAt"}),
    "M1bar 0.1 % off": (lambda dv: _perturbed(dv, M1bar=lambda m: m * sp.Rational(1001, 1000)),
                        ["Kane's method", "energy balance", "CasADi = SymPy"],
                        {"kane", "energy", "casadi-M1bar", "casadi-eta_dot"}),
    "a force that does work": (lambda dv: _perturbed(dv, rhs=_bump(0, 0, dv.model.eta[0] / 1000)),
                               ["energy balance", "Kane's method"], {"energy", "kane"}),
    "a never pattern called always": (_relabel_never, ["redundancy"], {"redundancy"}),
}


@pytest.mark.parametrize("wrong", list(WRONG))
def test_checks_bite(wrong, derived, generic):
    make, checks, must_fail = WRONG[wrong]
    recs = generic.run_model_checks(make(derived("nominal")), checks=checks)
    failed = {r.id for r in recs if r.status == "failed"}
    assert must_fail <= failed, f"{wrong}: expected {must_fail} to fail, failed {failed}"


def test_cli_model_table_and_json(derived, generic, monkeypatch, capsys):
    from linkedftc.cli import main
    from linkedftc.derivation import derive as derive_module

    monkeypatch.setattr(derive_module, "derive", lambda name, **kw: derived(name))
    monkeypatch.setattr(generic, "run_model_checks", lambda dv, **kw: records_of(dv.model.name, derived, generic))
    assert main(["verify", "--model", "nominal"]) == 0
    out = capsys.readouterr().out
    recs = records_of("nominal", derived, generic)
    assert out.rstrip().splitlines()[-1] == f"{len(recs)} items: {len(recs)} verified, 0 erratum, 0 failed"
    assert all(r.id in out for r in recs)
    assert main(["verify", "--model", "nominal", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [d["id"] for d in data] == [r.id for r in recs]
    assert all(set(d) == {"id", "equation", "status", "detail"} for d in data)


def test_cli_model_exit_1_when_a_check_fails(derived, generic, monkeypatch, capsys):
    from linkedftc.cli import main
    from linkedftc.derivation import derive as derive_module

    make, checks, _ = WRONG["M not symmetric"]
    monkeypatch.setattr(derive_module, "derive", lambda name, **kw: make(derived(name)))
    run = generic.run_model_checks
    monkeypatch.setattr(generic, "run_model_checks", lambda dv, **kw: run(dv, checks=checks))
    assert main(["verify", "--model", "nominal"]) == 1
    assert capsys.readouterr().out.rstrip().endswith("1 failed")


def test_cli_unknown_model_is_one_line(capsys):
    from linkedftc.cli import main

    assert main(["verify", "--model", "no-such-model"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no-such-model" in err
    assert all(name in err for name in MODELS)


def test_a_chain_of_one_robot(generic):
    """The checks hold for a chain that is not shipped (N = 1, derived in about 2 s)."""
    from linkedftc.derivation.derive import derive
    from linkedftc.derivation.description.chain import ChainModel
    from linkedftc.derivation.description.model import robot

    dv = derive(ChainModel("one-robot", "a single robot", robots=(robot(1),)), check=False)
    recs = generic.run_model_checks(dv, checks=[n for n in generic.CHECKS if n != "CasADi = SymPy"])
    assert [r.status for r in recs] == ["verified"] * len(recs), [r.detail for r in recs if r.status != "verified"]
    assert {r.id for r in recs} == IDS - {"casadi-functions"}
