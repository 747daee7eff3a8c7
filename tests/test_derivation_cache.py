"""The derivation cache (derivation/emission/derivation_cache.py): `linkedftc derive` keeps each derivation,
`linkedftc verify --model` checks the emitted functions against it instead of deriving again.

What must hold: the key changes with the description (a default, the text), the derivation's
code and the versions, so a stale derivation never passes; an entry round-trips whole (SymPy
and CasADi values); a damaged entry is ignored with one notice and rebuilt; two processes
never derive the same entry twice; a folder that cannot be written only costs a notice.
Every derivation here is of one robot (`single`, a few seconds).
"""

from __future__ import annotations

import dataclasses
import json
import os
import pickle
import subprocess
import sys
import threading
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from linkedftc.derivation.description.model import MODELS
from linkedftc.derivation.emission import derivation_cache as cache
from linkedftc.derivation.emission import emit

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def folder(tmp_path, monkeypatch) -> Path:
    """A private, empty cache folder ($LINKEDFTC_CACHE)."""
    out = tmp_path / "cache"
    monkeypatch.setenv("LINKEDFTC_CACHE", str(out))
    return out


@pytest.fixture(scope="module")
def single(derived):
    return derived("single")


def heavier(model, by: float = 2.0):
    """``model`` with robot 1's mass default multiplied by ``by`` (everything else the same)."""
    rb = model.robots[0]
    m = dataclasses.replace(rb.m, default=rb.m.default * by)
    return dataclasses.replace(model, robots=(dataclasses.replace(rb, m=m), *model.robots[1:]))


# --- the key ------------------------------------------------------------------------------------
def test_the_key_follows_the_description():
    model = MODELS["single"]
    key = cache.derivation_key(model)
    assert len(key) == 24 and int(key, 16) >= 0
    assert cache.derivation_key(dataclasses.replace(model)) == key  # another object, the same description
    assert cache.derivation_key(heavier(model)) != key
    assert cache.derivation_key(heavier(model, 1.0)) == key
    assert cache.derivation_key(dataclasses.replace(model, description=model.description + " ")) != key
    assert cache.derivation_key(MODELS["nominal"]) != key
    bound = dataclasses.replace(model.robots[0].a, bound="positive")  # a bound is an assumption of the symbol
    other = dataclasses.replace(model, robots=(dataclasses.replace(model.robots[0], a=bound),))
    assert cache.derivation_key(other) != key


def test_the_key_follows_the_derivation_code_and_the_versions(monkeypatch):
    model = MODELS["single"]
    key = cache.derivation_key(model)
    sources = emit.emitting_sources()
    assert any(p.name == "lagrange.py" for p in sources)

    class Edited(type(Path())):  # the file as it would read with one comment more
        def read_bytes(self):
            return super().read_bytes() + b"\n# one comment more\n"

    monkeypatch.setattr(emit, "emitting_sources", lambda: list(sources))
    assert cache.derivation_key(model) == key
    monkeypatch.setattr(emit, "emitting_sources", lambda: [Edited(p) if p.name == "lagrange.py" else p
                                                           for p in sources])
    assert cache.derivation_key(model) != key
    monkeypatch.undo()
    assert cache.derivation_key(model) == key
    monkeypatch.setattr(sp, "__version__", sp.__version__ + ".post1")
    assert cache.derivation_key(model) != key


def test_the_key_covers_every_module_derive_runs_and_is_the_same_in_another_process():
    """The key's derivation_hash reads emit.emitting_sources(): every linkedftc.derivation module
    that a fresh `import linkedftc.derivation.derive` loads must be among them (else a change to it
    would leave a stale derivation in the cache).  And the key holds no hash randomisation or
    object address: another process (another PYTHONHASHSEED) computes the same."""
    code = ("import sys, linkedftc.derivation.derive\n"
            "loaded = [m.__file__ for n, m in sys.modules.items() if n.startswith('linkedftc.derivation')]\n"
            "from linkedftc.derivation.emission import derivation_cache as c\n"
            "from linkedftc.derivation.description.model import MODELS\n"
            "print(c.derivation_key(MODELS['single'])); print('\\n'.join(loaded))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True,
                         env={**os.environ, "PYTHONHASHSEED": "12345"})
    key, *files = res.stdout.split()
    assert key == cache.derivation_key(MODELS["single"])
    loaded = {Path(line).resolve() for line in files}
    assert loaded, res.stderr
    missing = loaded - {p.resolve() for p in emit.emitting_sources()}
    assert not missing, f"derivation modules outside derivation_hash(): {sorted(map(str, missing))}"


# --- an entry -----------------------------------------------------------------------------------
def test_an_entry_round_trips(single, folder):
    path = cache.store(single)
    assert path == cache.entry_path(single.model) and path.parent == folder and path.is_file()
    assert path.with_suffix(".json").is_file()
    entry = cache.load(MODELS["single"])
    dv = entry.derived
    assert entry.checked and entry.key == cache.derivation_key(single.model)
    assert dv.model is MODELS["single"]
    assert set(dv.exprs) == set(single.exprs)
    assert all(dv.exprs[k] == single.exprs[k] for k in single.exprs)
    assert dv.redundancy == single.redundancy and set(dv.laws) == set(single.laws)
    assert entry.seconds == pytest.approx(sum(single.timings.values()))


def test_casadi_values_round_trip(single, folder):
    """A derivation may hold CasADi SX graphs and Functions (large chains): they are kept too."""
    x = ca.SX.sym("x", 3)
    graph = ca.sin(x) * x[0] + ca.cos(x[1])
    f = ca.Function("f", [x], [graph])
    dv = dataclasses.replace(single, exprs={**single.exprs, "graph": graph, "f": f})
    cache.store(dv)
    got = cache.load(MODELS["single"]).derived
    point = ca.DM([0.3, -1.2, 2.0])
    assert isinstance(got["graph"], ca.SX) and isinstance(got["f"], ca.Function)
    assert np.allclose(np.array(got["f"](point)), np.array(f(point)), rtol=0, atol=1e-15)
    sym = ca.symvar(got["graph"])  # the loaded graph has its own symbols, named as before
    assert [s.name() for s in sym] == ["x_0", "x_1", "x_2"]
    value = ca.Function("v", [ca.vertcat(*sym)], [got["graph"]])(point)
    assert np.allclose(np.array(value), np.array(f(point)), rtol=0, atol=1e-15)


def test_another_description_finds_no_entry(single, folder):
    cache.store(single)
    lines = []
    assert cache.load(heavier(MODELS["single"]), lines.append) is None
    assert lines == []  # missing, not damaged: nothing to say


def _truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[:100])


def _garble_with_record(path: Path) -> None:
    """Bytes that match their record but are no pickle (written the way the cache writes)."""
    from linkedftc.loop.cache import install_entry

    install_entry(path, cache.derivation_key(MODELS["single"]), b"\x80\x05 not a pickle")


def _another_model_inside(path: Path) -> None:
    """A whole entry of another description, under this key (copied over by hand)."""
    from linkedftc.loop.cache import install_entry

    entry = pickle.loads(path.read_bytes())
    other = dataclasses.replace(entry, derived=dataclasses.replace(entry.derived, model=heavier(MODELS["single"])))
    install_entry(path, entry.key, pickle.dumps(other))


DAMAGE = {
    "cut short": (_truncate, "bytes"),
    "record removed": (lambda p: p.with_suffix(".json").unlink(), "no record"),
    "no pickle": (_garble_with_record, "does not load"),
    "another description": (_another_model_inside, "another description"),
}


@pytest.mark.parametrize("damage", DAMAGE)
def test_a_damaged_entry_is_ignored_with_a_notice_and_rebuilt(single, folder, damage):
    spoil, why = DAMAGE[damage]
    path = cache.store(single)
    spoil(path)
    lines = []
    assert cache.load(MODELS["single"], lines.append) is None
    assert len(lines) == 1 and "damaged" in lines[0] and str(path) in lines[0] and why in lines[0], lines
    calls = []
    got = cache.obtain(MODELS["single"], lambda: calls.append(1) or single, lines.append)
    assert calls == [1] and not got.cached and got.path == path and got.derived is single
    again = cache.obtain(MODELS["single"], lambda: pytest.fail("derived a second time"))
    assert again.cached and again.derived.exprs["M"] == single["M"] and not again.entry.checked


def test_one_derivation_for_two_callers(single, folder):
    """While one caller derives (holding the entry's lock) a second waits and loads its result."""
    started, release, results = threading.Event(), threading.Event(), {}

    def slow():
        started.set()
        release.wait(30)
        return single

    first = threading.Thread(target=lambda: results.setdefault("first", cache.obtain(MODELS["single"], slow)))
    first.start()
    assert started.wait(30)
    second = threading.Thread(target=lambda: results.setdefault(
        "second", cache.obtain(MODELS["single"], lambda: pytest.fail("derived twice"))))
    second.start()
    second.join(0.5)
    assert second.is_alive()  # waiting for the lock
    release.set()
    first.join(30)
    second.join(30)
    assert not results["first"].cached and results["second"].cached


def test_an_unwritable_folder_costs_one_notice(single, tmp_path, monkeypatch):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("LINKEDFTC_CACHE", str(blocker / "cache"))
    lines = []
    assert cache.store(single, lines.append) is None
    got = cache.obtain(MODELS["single"], lambda: single, lines.append)
    assert got.derived is single and got.path is None and not got.cached
    assert len(lines) == 2 and all("cannot be written" in s and "LINKEDFTC_CACHE" in s for s in lines)


class _TooDeep:
    """Pickles as an expression nested deeper than the recursion limit does."""

    def __reduce_ex__(self, protocol):
        raise RecursionError("maximum recursion depth exceeded while pickling an object")


@pytest.mark.parametrize("value, why", [(_TooDeep(), "RecursionError"), (lambda q: q, "Can't pickle")],
                         ids=["too deep", "a lambda"])
def test_a_derivation_that_does_not_pickle_is_not_cached(single, folder, value, why):
    """One line, no entry; the derivation is used all the same."""
    dv = dataclasses.replace(single, exprs={**single.exprs, "odd": value})
    lines = []
    assert cache.store(dv, lines.append) is None
    got = cache.obtain(MODELS["single"], lambda: dv, lines.append)
    assert got.derived is dv and got.path is None and not list(folder.glob("*.pickle"))
    assert len(lines) == 2 and all("cannot be pickled" in s and why in s for s in lines), lines


# --- the commands -------------------------------------------------------------------------------
@pytest.fixture
def quick_checks(monkeypatch):
    """verify --model runs two of its checks only (this file tests where the derivation comes from)."""
    from linkedftc.derivation.checks.chain import verify as verify_generic

    real = verify_generic.run_model_checks
    monkeypatch.setattr(verify_generic, "run_model_checks",
                        lambda dv, log=None: real(dv, log=log, checks=["constraints", "redundancy"]))


def test_verify_uses_what_derive_cached_and_notices_a_changed_default(tmp_path, folder, monkeypatch, capsys,
                                                                     quick_checks):
    """`derive --description FILE` caches; `verify --description FILE` checks that derivation;
    after a mass default changes in the file, verify derives again (saying so) and caches that."""
    from linkedftc.cli import main
    from linkedftc.derivation import derive
    from linkedftc.derivation.description import model as mdl

    def forget():  # a process reads one description per name: each command here is a new process
        mdl.MODELS.pop("my-one", None)
        mdl.SOURCES.pop("my-one", None)

    monkeypatch.setattr(derive, "AFTER_DERIVE", {})  # `derive` registers the cache for this test only
    text = (ROOT / "derivation/models/single.toml").read_text()
    desc = tmp_path / "my-one.toml"
    desc.write_text(text)
    try:
        _verify_after_derive(main, derive, desc, text, folder, monkeypatch, capsys, forget)
    finally:
        forget()


def _verify_after_derive(main, derive, desc, text, folder, monkeypatch, capsys, forget):
    assert main(["derive", "--description", str(desc), "--out", str(desc.parent / "gen")]) == 0
    forget()
    capsys.readouterr()
    entries = sorted(folder.glob("derivation-my-one-*.pickle"))
    assert len(entries) == 1
    real = derive.derive
    monkeypatch.setattr(derive, "derive", lambda *a, **k: pytest.fail("verify derived a cached model"))
    assert main(["verify", "--description", str(desc)]) == 0
    out, err = capsys.readouterr()
    assert "cached derivation loaded in" in out and "`linkedftc derive`" in out and entries[0].name in out
    assert "deriving" not in err

    forget()
    desc.write_text(text.replace("m = 30.0", "m = 45.0"))
    calls = []
    monkeypatch.setattr(derive, "derive", lambda *a, **k: calls.append(a) or real(*a, **k))
    assert main(["verify", "--description", str(desc)]) == 0
    out, err = capsys.readouterr()
    assert len(calls) == 1
    assert "deriving model 'my-one' (no cached derivation" in err
    assert "derived in" in out and "cached as derivation-my-one-" in out
    assert len(list(folder.glob("derivation-my-one-*.pickle"))) == 2

    forget()
    assert main(["verify", "--description", str(desc), "--json"]) == 0
    out, err = capsys.readouterr()
    assert len(calls) == 1 and [d["id"] for d in json.loads(out)] == ["StAt", "rank-A", "rank-S", "redundancy"]
    assert err.startswith("linkedftc verify: model 'my-one': cached derivation loaded in")
    assert len(err.splitlines()) == 1

    forget()
    assert main(["verify", "--description", str(desc), "--rederive"]) == 0
    assert len(calls) == 2 and "deriving model 'my-one' (--rederive)" in capsys.readouterr().err


def test_rederive_without_a_model_is_one_line(capsys):
    from linkedftc.cli import main

    assert main(["verify", "--rederive"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--rederive applies to --model NAME or --description FILE" in err[0]
