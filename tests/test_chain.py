"""The chain description (derivation/description/chain.py): what it refuses, its geometry, and a single robot
derived end to end against the textbook unicycle with an offset centre of mass."""

from __future__ import annotations

import pytest
import sympy as sp

from linkedftc.cli import main
from linkedftc.derivation.derive import derive
from linkedftc.derivation.description import model as mdl
from linkedftc.derivation.description.chain import ChainModel, DescriptionError, Link, heading
from linkedftc.derivation.description.parameters import Parameter


def length(name: str, default: float = 1.0, bound: str = "positive") -> Parameter:
    return Parameter(name, "m", default, bound, f"a length {name}")


def chain(*robots, links=(), name="test") -> ChainModel:
    return ChainModel(name, "a test chain", robots=tuple(robots), links=tuple(links))


@pytest.mark.parametrize("default", [0.0, -1.7])
def test_a_length_that_is_not_positive_is_refused(default):
    with pytest.raises(DescriptionError, match=r"parameter d: default .* is not positive"):
        length("d", default)


def test_a_length_declared_real_is_refused_naming_the_field():
    with pytest.raises(DescriptionError, match=r"links\[1\]\.d = Parameter 'd' has bound 'real'.*positive"):
        chain(mdl.robot(1), mdl.robot(2), links=[Link(d=length("d", 1.0, "real"))])


def test_a_repeated_name_is_refused_naming_both_fields():
    with pytest.raises(DescriptionError, match=r"'a1' is used by robots\[1\]\.a and by robots\[2\]\.a"):
        chain(mdl.robot(1), mdl.robot(1), links=[mdl.PAPER_LINK])


def test_wheel_friction_may_be_shared():
    c = mdl.friction("c", what="every wheel")
    m = chain(mdl.robot(1, friction=(c, c)), mdl.robot(2, friction=(c, c)), links=[mdl.PAPER_LINK])
    assert [p.name for p in m.declarations][-1] == "c" and m.friction_coefficients() == (c.symbol,) * 4


def test_links_must_match_the_robots():
    with pytest.raises(DescriptionError, match="3 robots need 2 links"):
        chain(mdl.robot(1), mdl.robot(2), mdl.robot(3), links=[mdl.PAPER_LINK])


def test_a_parameter_named_like_a_coordinate_is_refused():
    with pytest.raises(DescriptionError, match="collides with a coordinate"):
        chain(mdl.robot(1), mdl.robot(2), links=[Link(d=length("theta9"))])


def test_shipped_models_keep_the_contract():
    assert [p.name for p in mdl.MODELS["nominal"].declarations] == "a1 a2 b1 b2 r1 r2 m1 m2 Im1 Im2 d".split()
    for m in mdl.MODELS.values():
        assert len(m.q) == m.n_robots + 2 and len(m.eta) == 2 and len(m.tau) == 2 * m.n_robots
        assert [str(s) for s in m.q][:2] == ["x", "y"] and str(m.eta[1]) == "omega1"
        assert (m.kinematic_law == "paper") == (m.n_robots == 2 and m.on_axle)


def test_chain_points_follow_the_links():
    m = mdl.MODELS["chain-3"]
    th1, th2, th3 = m.theta
    d1, d2 = (lk.d.symbol for lk in m.links)
    P3 = sp.Matrix(m.q[:2])
    pts = m.points()
    assert pts["P3"] == P3
    assert sp.simplify(pts["P2"] - (P3 + d2 * heading(th3))) == sp.zeros(2, 1)
    assert sp.simplify(pts["P1"] - (P3 + d2 * heading(th3) + d1 * heading(th2))) == sp.zeros(2, 1)


def test_offset_hinge_lies_behind_the_axle():
    m = mdl.MODELS["offset-hitch"]
    e = m.links[0].e.symbol
    pts = m.points()
    assert sp.simplify(pts["P1"] - pts["H1"] - e * heading(m.theta[0])) == sp.zeros(2, 1)


@pytest.fixture(scope="module")
def single():
    return derive(chain(mdl.robot(1), name="single"))


def test_single_robot_is_the_offset_unicycle(single):
    """One robot, eta = [v1, omega1]: m v' - m a w^2 = (t_r + t_l)/r and
    (Im + m a^2) w' + m a v w = b (t_r - t_l)/r."""
    m = single.model
    a, b, r, mass, Im = (getattr(m.robots[0], k).symbol for k in ("a", "b", "r", "m", "Im"))
    v, w = m.eta
    th = m.theta[0]
    assert single["S"] == sp.Matrix([[sp.cos(th), 0], [sp.sin(th), 0], [0, 1]])
    assert sp.simplify(single["M1bar"] - sp.diag(mass, Im + mass * a**2)) == sp.zeros(2, 2)
    assert sp.simplify(single["M2bar"] * m.eta + single["Ebar"] - sp.Matrix([-mass * a * w**2, mass * a * v * w])) \
        == sp.zeros(2, 1)
    assert sp.simplify(single["Bbar"] - sp.Matrix([[1 / r, 1 / r], [b / r, -b / r]])) == sp.zeros(2, 2)


def test_every_pattern_of_a_single_robot_but_healthy_is_never_compensable(single):
    table = {"".join(map(str, r.sigma)): r.compensable for r in single.redundancy}
    assert table == {"11": "always", "10": "never", "01": "never", "00": "never"}


def test_a_description_refused_while_deriving_writes_nothing(tmp_path, monkeypatch, capsys):
    bad = chain(mdl.robot(1), name="bad")
    monkeypatch.setitem(mdl.MODELS, "bad", bad)
    import linkedftc.derivation.derive as drv

    def refuse(A, S, model):
        raise DescriptionError(f"model {model.name!r}: the chain does not have two degrees of freedom")

    monkeypatch.setattr(drv, "check_degrees_of_freedom", refuse)
    out = tmp_path / "gen"
    assert main(["derive", "--model", "bad", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "two degrees of freedom" in err[0] and "nothing was written" in err[0]
    assert not out.exists() or not any(out.iterdir())
    assert not list(tmp_path.glob(".*derive-*"))


def test_numeric_redundancy_agrees_with_the_closed_form(nominal):
    """The numeric characterisation (used for every chain but the paper's) finds, on the paper's
    chain, the classes and the singular sets tan(theta1 - theta2) = +-d/b2 of the closed form."""
    from linkedftc.derivation.reduction.redundancy import _numeric_table, all_patterns

    model = mdl.MODELS["nominal"]
    numeric = _numeric_table(nominal["Bbar"], model, all_patterns(4))
    defaults = {sp.Symbol(p.name): p.default for p in model.declarations}
    for exact, found in zip(nominal.redundancy, numeric, strict=True):
        assert (exact.sigma, exact.compensable) == (found.sigma, found.compensable)
        if exact.compensable == "generic":
            want = float(sp.sympify(exact.singular_set.split("= ")[1]).subs(defaults))
            assert len(found.singular_points) == 1
            assert abs(float(sp.tan(found.singular_points[0][0])) - want) < 1e-6
        assert "zoo" not in found.singular_set and "I" not in found.singular_set
