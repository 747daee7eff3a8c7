"""The runtime reference at any derivative order (src/linkedftc/loop/reference.py, issue 9):
ref(K) against an independent route (the curves' closed forms in SymPy through the unicycle's
flatness, derivation/laws/flat_reference.py), against ref(2), and against central differences."""

from __future__ import annotations

import functools

import mpmath
import numpy as np
import pytest
import sympy as sp

from linkedftc.derivation.laws.flat_reference import reference_symbols, unicycle_signals
from linkedftc.loop import reference as ref

TS = sp.Symbol("t", real=True)
TIMES = np.array([0.0, 1.3, 7.9, 23.4, 61.0])
K_MAX = 5  # a chain of 4 robots
A, B, C = sp.symbols("a b c", positive=True)  # a kind's parameters, in REFERENCES' order


def _eight():
    """figure_eight's docstring: (Ax sin 2wt, Ay sin wt) rotated by -rot, rot = atan2(Ay, 2 Ax)."""
    Ax, Ay, w = A, B, C
    rot = sp.atan2(Ay, 2 * Ax)
    xs, ys = Ax * sp.sin(2 * w * TS), Ay * sp.sin(w * TS)
    return sp.cos(rot) * xs + sp.sin(rot) * ys, -sp.sin(rot) * xs + sp.cos(rot) * ys


CLOSED_FORMS = {  # (x_d(t), y_d(t)) in SymPy, written from the docstrings; circle (R, v), line (v, psi)
    "figure_eight": _eight,
    "circle": lambda: (A * sp.sin(B / A * TS), A * (1 - sp.cos(B / A * TS))),
    "line": lambda: (A * TS * sp.cos(B), A * TS * sp.sin(B)),
}
CASES = [("figure_eight", (9.0, 15.0, 0.075)), ("figure_eight", (4.0, 6.0, 0.25)), ("circle", (5.0, 1.0)),
         ("circle", (3.0, 0.8)), ("line", (1.3, 0.7))]


@functools.cache
def sympy_route(kind: str):
    """unicycle_signals(x_d, y_d, t, K_MAX) of the kind's closed form, theta_d replaced by its
    (cos, sin), as an mpmath function of (t, a, b, c).  The eight takes ~8 s, once."""
    xc, yc = CLOSED_FORMS[kind]()
    sig = list(unicycle_signals(xc, yc, TS, K_MAX))
    return sp.lambdify((TS, A, B, C), [*sig[:2], sp.cos(sig[2]), sp.sin(sig[2]), *sig[3:]], "mpmath")


def sympy_signals(kind: str, params) -> np.ndarray:
    f, p = sympy_route(kind), [mpmath.mpf(x) for x in (*params, 0.0)[:3]]
    with mpmath.workdps(30):
        return np.array([[float(e) for e in f(mpmath.mpf(t), *p)] for t in TIMES])


def _with_heading(sig: np.ndarray) -> np.ndarray:
    """theta_d (continuous at runtime, wrapped in SymPy) compared through its cosine and sine."""
    return np.column_stack([sig[:, :2], np.cos(sig[:, 2]), np.sin(sig[:, 2]), sig[:, 3:]])


def _close(got: np.ndarray, want: np.ndarray, rtol: float) -> None:
    """|got - want| <= rtol times the signal's largest magnitude over the times, + 1e-15 (zero signals)."""
    err = np.abs(got - want) - rtol * np.abs(want).max(axis=0)
    worst = np.unravel_index(err.argmax(), err.shape)
    assert err.max() <= 1e-15, f"time {TIMES[worst[0]]}, column {worst[1]}: {got[worst]!r} != {want[worst]!r}"


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c[0]}{c[1]}")
def test_order_5_matches_sympy_closed_form(case):
    kind, params = case
    got = ref.evaluate(kind, params, TIMES, order=K_MAX)
    assert got.shape == (len(TIMES), 5 + 2 * K_MAX)
    _close(_with_heading(got), sympy_signals(kind, params), 1e-9)


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c[0]}{c[1]}")
def test_lower_orders_are_prefixes_of_order_2(case):
    kind, params = case
    two = ref.evaluate(kind, params, TIMES, order=2)
    for K in (0, 1, 3, 4, 5):
        got = ref.evaluate(kind, params, TIMES, order=K)
        n = min(9, 5 + 2 * K)
        np.testing.assert_allclose(got[:, :n], two[:, :n], rtol=1e-12, atol=1e-14 * np.abs(two[:, :n]).max())


@pytest.mark.parametrize("kind, params", CASES[:2], ids=["paper", "fast"])
def test_each_derivative_is_the_rate_of_the_one_before(kind, params):
    h, t = 1e-4, np.array([2.1, 17.3])
    mid = ref.evaluate(kind, params, t, order=K_MAX)
    up, down = ref.evaluate(kind, params, t + h, order=K_MAX), ref.evaluate(kind, params, t - h, order=K_MAX)
    names = ref.ref_names(K_MAX)
    for k in range(1, K_MAX + 1):
        for base in ("v_d", "omega_d"):
            lower = names.index(base) if k == 1 else names.index(f"{base}_{'d' * (k - 2)}dot")
            higher = names.index(f"{base}_{'d' * (k - 1)}dot")
            central = (up[:, lower] - down[:, lower]) / (2 * h)
            allowed = 1e-6 * np.abs(mid[:, higher]).max() + 1e-15 * np.abs(mid[:, lower]).max() / h  # + rounding
            assert np.abs(central - mid[:, higher]).max() <= allowed, (base, k)


def test_ref_names_follow_the_derivation():
    assert ref.REF_NAMES == ref.ref_names(2) == ref.ref_names()
    assert ref.REF_NAMES == ("x_d", "y_d", "theta_d", "v_d", "omega_d", "v_d_dot", "omega_d_dot", "v_d_ddot",
                             "omega_d_ddot")
    for K in range(0, 6):
        names = ref.ref_names(K)
        assert len(names) == 5 + 2 * K == ref.reference_function("circle", K).size1_out(0)
        assert names == tuple(str(s) for s in reference_symbols(K))
    assert ref.ref_names(5)[-2:] == ("v_d_dddddot", "omega_d_dddddot")


@pytest.mark.parametrize("bad", [-1, 2.0, True, "3"])
def test_a_bad_order_is_refused_in_one_line(bad):
    with pytest.raises(ValueError, match="reference order must be an integer >= 0") as err:
        ref.evaluate("circle", (5.0, 1.0), [0.0], order=bad)
    assert "\n" not in str(err.value)
