"""The paper-vs-derivation verification (derivation.checks.paper.verify, `linkedftc verify`)."""

from __future__ import annotations

import dataclasses
import json
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]

#: Printed items known to be inconsistent with the rest of the paper.
EXPECTED_ERRATA = {
    "eq35-alpha1",  # alpha1 = v_d cos e_theta - v_d, should be v2 cos e_theta - v_d
    "remark1-cross-pairs",  # cross-robot pairs compensable only where tan(theta1 - theta2) != +/- d/b2
    "sec4.1-sigmas-compensable",  # the same qualification for sigma(3), sigma(4) of Section 4.1
    "sec4.1-sigma4-wording",  # wording of sigma(4) and sigma(5) swapped
    "sec4.1-sigma5-wording",
    "appA-A4-ey-2",  # v_d (sin cos - sin sin) for v_d (sin cos - cos sin) = 0
    "sec4.1-inertia-unit",  # kg/m^2 for kg m^2
}


@pytest.fixture(scope="module")
def verify_module():
    from linkedftc.derivation.checks.paper import verify

    return verify


@pytest.fixture(scope="module")
def records(paper_sections):
    """What run_verification(nominal) returns (it flattens run_sections), from the session's check."""
    return [r for _, recs in paper_sections for r in recs]


@pytest.fixture(scope="module")
def by_id(records):
    return {r.id: r for r in records}


def test_nothing_failed(records):
    failed = [f"{r.id}: {r.detail}" for r in records if r.status == "failed"]
    assert not failed, "\n".join(failed)


def test_records_are_well_formed(records, verify_module):
    ids = [r.id for r in records]
    assert len(ids) == len(set(ids)), "record ids must be unique"
    assert all(r.status in verify_module.STATUSES for r in records)
    assert all(r.equation and r.detail for r in records)
    with pytest.raises(dataclasses.FrozenInstanceError):
        records[0].status = "failed"


def test_expected_errata_found(records):
    errata = {r.id for r in records if r.status == "erratum"}
    assert errata == EXPECTED_ERRATA


@pytest.mark.parametrize(
    "rid",
    [
        "eq8-S", "eq13-A", "eq14", "eq16-E", "eq16-M", "eq16-B", "eq17", "eq18-M2bar",
        "remark1-fault-free", "remark1-single", "remark1-robot2-pair", "remark1-robot1-pair",
        "eq28", "eq29", "eq30", "eq36", "eq37", "eq38", "eq39", "appB-B1-4", "appB-B1-5",
        "appC-C1-1", "appC-C1-3", "appC-Talpha21", "appC-Talpha22", "appC-falpha2",
        "eq43", "eq46", "eq48-1", "eq48-2", "eq48-3", "eq49", "eq55", "eq55-model",
        "sec4.1-sigma1-wording", "sec4.1-sigma2-wording", "sec4.1-sigma3-wording",
        "sec4.1-sentence", "sec4.1-vd-nonzero", "sec4.1-omegad", "sec4.1-reference-path",
    ],
)
def test_key_items_verified(by_id, rid):
    assert by_id[rid].status == "verified", by_id[rid].detail


def test_errata_name_the_consistent_form(by_id):
    assert "v2 cos(e_theta) - v_d" in by_id["eq35-alpha1"].detail
    assert "66.2 deg" in by_id["remark1-cross-pairs"].detail
    assert "tau_1r, tau_2l fail" in by_id["sec4.1-sigma4-wording"].detail
    assert "tau_2r, tau_2l fail" in by_id["sec4.1-sigma5-wording"].detail


def test_status_comes_from_the_comparison(nominal, verify_module):
    import sympy as sp

    from linkedftc.derivation.description.model import theta1, theta2, v2

    c = verify_module._Checker(nominal)
    assert c.agree(v2 * sp.cos(theta1 - theta2) ** 2 + v2 * sp.sin(theta1 - theta2) ** 2, v2)[0]
    good, how = c.agree(v2 * (1 + 1e-7), v2)
    assert not good and "differs" in how
    rec = c.erratum("x", "x", v2 + 1, v2, "v2", [("evidence that does not hold", False)])
    assert rec.status == "failed"
    rec = c.erratum("x", "x", v2 + 1, v2, "v2", [("evidence that holds", True)])
    assert rec.status == "erratum"


def test_table_has_summary_line(records, verify_module, monkeypatch, capsys):
    from linkedftc.cli import main

    monkeypatch.setattr(verify_module, "run_verification", lambda: records)
    assert main(["verify"]) == 0
    out = capsys.readouterr().out
    n = {s: sum(r.status == s for r in records) for s in verify_module.STATUSES}
    summary = f"{len(records)} items: {n['verified']} verified, {n['erratum']} erratum, {n['failed']} failed"
    assert out.rstrip().splitlines()[-1] == summary
    assert all(r.id in out for r in records)


def _check_json(text: str, records) -> None:
    data = json.loads(text)
    assert isinstance(data, list) and len(data) == len(records)
    assert all(set(item) == {"id", "equation", "status", "detail"} for item in data)
    assert {item["id"] for item in data if item["status"] == "erratum"} == EXPECTED_ERRATA
    assert not [item for item in data if item["status"] == "failed"]


def test_cli_json(records, verify_module, monkeypatch, capsys):
    """`verify --json` on the session's check (the command's own derivation: test_cli_json_subprocess)."""
    from linkedftc.cli import main

    monkeypatch.setattr(verify_module, "run_verification", lambda: records)
    assert main(["verify", "--json"]) == 0
    _check_json(capsys.readouterr().out, records)


@pytest.mark.slow
def test_cli_json_subprocess(records):
    """The whole command in its own process: it derives and checks again (~55 s here)."""
    proc = subprocess.run(
        [sys.executable, "-m", "linkedftc", "verify", "--json"],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    _check_json(proc.stdout, records)
