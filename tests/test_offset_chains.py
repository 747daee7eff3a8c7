"""Chains of three robots with hinge offsets (issue 17 item 5): they derive and verify.

Their heading-rate determinant D vanishes inside |theta_i - theta_{i+1}| < pi/2 (tan phi1 tan phi2
= -d1/e2), where S and Bbar are infinite; the redundancy analysis keeps to the region around the
straight chain (derivation/reduction/redundancy.py; docs/choices.md "Model descriptions as files").  The
region is checked fast; deriving and verifying such a chain takes minutes here, so those are slow.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from linkedftc.derivation.constraints.nonholonomic import constraint_matrix, heading_rate_determinant
from linkedftc.derivation.description import model as mdl
from linkedftc.derivation.description.reader import read_description
from linkedftc.derivation.reduction.redundancy import ADMISSIBLE, _Sampled

ROOT = Path(__file__).resolve().parents[1]


def offset_chain(e1: float = 0.15, e2: float = 0.15, **link2) -> mdl.ChainModel:
    return read_description({"robots": 3, "links": [{"e": e1}, {"e": e2, **link2}]}, "test", default_name="oc")


@pytest.fixture(scope="module")
def chains():
    """(model, its A) of the offset chain and of the shipped on-axle chain-3."""
    pairs = (("offset", offset_chain()), ("on-axle", mdl.MODELS["chain-3"]))
    return {name: (m, constraint_matrix(m)) for name, m in pairs}


def test_the_heading_rates_are_singular_inside_the_box_with_an_offset(chains):
    m, A = chains["offset"]
    D = heading_rate_determinant(A, m)
    phi1, phi2 = m.phi
    d1, d2 = (lk.d.symbol for lk in m.links)
    e2 = m.links[1].e.symbol
    inside = d1 * sp.cos(phi1) * sp.cos(phi2) + e2 * sp.sin(phi1) * sp.sin(phi2)  # 0 at tan phi1 tan phi2 = -d1/e2
    assert sp.simplify(sp.expand_trig(D + d2 * inside)) == 0
    on_axle, A0 = chains["on-axle"]
    D0 = heading_rate_determinant(A0, on_axle)
    ratio = D0 / (on_axle.links[0].d.symbol * on_axle.links[1].d.symbol * sp.cos(phi1) * sp.cos(phi2))
    assert sp.simplify(sp.expand_trig(ratio)) in (1, -1)  # zero only on the box's edge


def test_the_redundancy_grid_keeps_to_the_regular_region(chains):
    """The grid points kept are those with 1 + (e2/d1) tan phi1 tan phi2 > 0 (D's sign on the
    straight chain); an on-axle chain keeps the whole box, as before."""
    m, A = chains["offset"]
    dummy = sp.Matrix(2, 6, lambda i, j: sp.cos(m.phi[0]) + i + j)  # Bbar's values play no part here
    s = _Sampled(dummy, m, A)
    t1, t2 = np.tan(s.grid[:, 0]), np.tan(s.grid[:, 1])
    assert s.cut and np.array_equal(s.regular, 1 + 0.15 / 1.7 * t1 * t2 > 0)
    assert not s.regular_at(np.array([[1.45, -1.45]]))[0] and s.regular_at(np.array([[1.45, 1.45]]))[0]
    assert s.far_from_singular(np.zeros(2)) and not s.far_from_singular(np.array([1.4, -math.atan(11.3 / 5.8)]))
    on_axle, A0 = chains["on-axle"]
    s0 = _Sampled(dummy, on_axle, A0)
    assert not s0.cut and s0.regular.all() and s0.far.all() and np.max(np.abs(s0.grid)) == ADMISSIBLE


def verify(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "linkedftc", "verify", *args], capture_output=True, text=True,
                          cwd=ROOT, timeout=1800)


@pytest.mark.slow
def test_the_shipped_offset_chain_verifies():
    """offset-chain-3 (e1 = e2 = 0.15 m): M SPD, S^T A^T = 0, energy, Kane, CasADi = SymPy, redundancy."""
    res = verify("--model", "offset-chain-3")
    assert res.returncode == 0 and "Traceback" not in res.stderr, res.stdout[-3000:] + res.stderr[-3000:]
    assert "failed" not in res.stdout.splitlines()[-1] or " 0 failed" in res.stdout.splitlines()[-1]


@pytest.mark.slow
def test_a_negative_offset_with_a_massive_link_verifies(tmp_path):
    path = tmp_path / "oc-mass.toml"
    path.write_text("robots = 3\n[[links]]\ne = -0.15\n[[links]]\ne = -0.15\nmass = 5.0\ninertia = 1.2\n")
    res = verify("--description", str(path), "--json")
    assert "Traceback" not in res.stderr, res.stderr[-3000:]
    records = {r["id"]: r for r in json.loads(res.stdout)}
    # not derived into a generated folder: the CasADi comparison has nothing to load, and says so
    assert records.pop("casadi")["status"] == "failed" and res.returncode == 1
    assert {r["status"] for r in records.values()} == {"verified"}, records
    assert {"M-spd", "M1bar-spd", "StAt", "energy", "kane", "redundancy"} <= set(records)
