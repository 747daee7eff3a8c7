"""The runtime's layout: one subpackage per part, the parts in a declared order of layers, no
import cycle, and what the wheel and the compiled-loop cache must know about it.

The layers, bottom first (:data:`LAYERS`; docs/choices.md, "The runtime's layers"):

* the foundation: ``linkedftc`` (``__version__``), ``errors``, then ``interrupts``, ``locks`` and
  ``user_files``: no physics, no NumPy;
* ``model``: access to generated/ (the manifest, the chain, the CasADi functions);
* ``loop``: the closed loop of Fig. 2 (structure, step, compiled C, input stream, physics checks
  such as the feasibility of a reference and the torque that holds robots at rest), on plain data;
* ``scenarios``: the TOML files read into a ``Scenario``, and a scenario's numbers for the loop
  (``scenarios/loop_inputs.py``); its physics checks call the loop after reading;
* ``outputs``: what one run leaves (the result, its writers, the run folder, figures, reports);
* ``runs``: one run, a scenario through the loop into a result (``simulate``, the lane batch);
* ``batch``: sweeps, which run many;
* ``export`` (C and FMUs) and ``logs`` (bags, offline diagnosis), side by side: neither imports the other;
* ``commands``, then ``cli`` and ``__main__``: the command line.

A module may import modules of its own part, of the parts of the layers below and of the
foundation, never a part above it nor a part beside it in its layer.  The data flows one
way: the loop takes plain data (noise, a failure schedule, parameter vectors) and knows no
scenario, result or run.  Two imports by name are not read as imports (they load nothing
until used): ``linkedftc.__getattr__`` (the public names, ``_LAZY``) and ``cli``'s table of
commands.  Imports are read from the source (every ``import`` statement, those inside
functions and under ``if TYPE_CHECKING`` included, for the layers), so a cycle hidden behind an
import inside a function counts as one; only an import under ``if TYPE_CHECKING`` (never run)
may close a circle within one part, for an annotation of that part's own type.
"""

from __future__ import annotations

import ast
import fnmatch
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "linkedftc"
PARTS = ("model", "loop", "scenarios", "outputs", "runs", "batch", "export", "logs")
TOP = {"__init__", "__main__", "cli", "errors", "interrupts", "locks", "user_files", "commands", *PARTS}
#: The runtime's layers, bottom first: each a tuple of parts (subpackages or top modules, by
#: their name under linkedftc/; "__init__" is linkedftc itself) side by side.  A module imports
#: only its own part and parts of lower layers (see the module's docstring).
LAYERS = (
    ("__init__",), ("errors",), ("interrupts", "locks", "user_files"),
    ("model",), ("loop",), ("scenarios",), ("outputs",), ("runs",), ("batch",), ("export", "logs"),
    ("commands",), ("cli",), ("__main__",),
)
RANK = {part: i for i, layer in enumerate(LAYERS) for part in layer}


def _name(path: Path) -> str:
    parts = ("linkedftc", *path.relative_to(SRC).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_name(p): p for p in sorted(SRC.rglob("*.py")) if "__pycache__" not in p.parts}


def _type_only(tree: ast.Module) -> set[int]:
    """The ids of the import statements under ``if TYPE_CHECKING:`` (never run: for annotations)."""
    out: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            out |= {id(n) for stmt in node.body for n in ast.walk(stmt) if isinstance(n, ast.Import | ast.ImportFrom)}
    return out


def _imports(name: str, type_only: bool = True) -> set[str]:
    """The linkedftc modules that module ``name`` imports (``from .x import y`` names the module
    ``x.y`` when that is one, else ``x``); without ``type_only``, less those imported only under
    ``if TYPE_CHECKING:``."""
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skip = set() if type_only else _type_only(tree)
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "linkedftc"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join([*base, *([node.module] if node.module else [])])
            else:
                target = node.module or ""
            if target.split(".")[0] != "linkedftc":
                continue
            subs = {f"{target}.{a.name}" for a in node.names} & set(MODULES)
            out |= subs if subs and len(subs) == len(node.names) else {target} | subs
    return {m for m in out if m in MODULES and m != name}


#: Every import (the layers count them all, annotations' included).
GRAPH = {name: _imports(name) for name in MODULES}
#: The imports that run: a cycle through imports under ``if TYPE_CHECKING:`` never runs (an
#: annotation of a part's own type, e.g. ``Scenario`` in scenarios/physics.py), so only these
#: are searched for cycles; across parts the layers already rule a cycle out.
RUNTIME = {name: _imports(name, type_only=False) for name in MODULES}


def _part(module: str) -> str:
    """The part that holds ``module``: its first name under linkedftc ("__init__" for linkedftc)."""
    names = module.split(".")
    return names[1] if len(names) > 1 else "__init__"


def _closure(start: str) -> set[str]:
    seen, todo = set(), [start]
    while todo:
        for m in GRAPH[todo.pop()] - seen:
            seen.add(m)
            todo.append(m)
    return seen


def test_the_runtime_is_grouped_into_its_parts():
    top = {p.stem for p in SRC.iterdir() if p.name != "__pycache__" and (p.suffix == ".py" or p.is_dir())}
    assert top == TOP, "a module at the top of src/linkedftc that belongs in a part"
    for part in PARTS:
        assert (SRC / part / "__init__.py").is_file(), part
        # The parts' __init__ files import nothing: importing one module loads only what it needs.
        assert GRAPH[f"linkedftc.{part}"] == set(), part


def test_every_part_has_one_layer():
    placed = [part for layer in LAYERS for part in layer]
    assert len(placed) == len(set(placed)), "a part in two layers"
    assert set(placed) == TOP, f"a part without a layer (decide where it goes): {TOP ^ set(placed)}"


def _upward_imports(graph: dict[str, set[str]]) -> list[str]:
    """Each import of ``graph`` that reaches a part above its module's, or beside it in its layer."""
    return [f"{m} -> {d} ({_part(m)} imports {_part(d)}, layer {RANK[_part(d)]} >= {RANK[_part(m)]})"
            for m, deps in sorted(graph.items()) for d in sorted(deps)
            if _part(d) != _part(m) and RANK[_part(d)] >= RANK[_part(m)]]


def test_no_module_imports_a_part_above_its_own():
    bad = _upward_imports(GRAPH)
    assert not bad, "imports that run up the layers:\n  " + "\n  ".join(bad)


def test_the_layer_check_sees_an_upward_import():
    """The check above, on a graph with the imports this layout removed: each one is named."""
    old = {"linkedftc.loop.inputs": {"linkedftc.scenarios.faults"},
           "linkedftc.loop.simulation": {"linkedftc.outputs.result"},
           "linkedftc.export.fmu": {"linkedftc.logs.cdr"},  # beside it, in the same layer
           "linkedftc.scenarios.limits": {"linkedftc.loop.allocation"}}  # downward: allowed
    assert [line.split(" ")[0] for line in _upward_imports(old)] == [
        "linkedftc.export.fmu", "linkedftc.loop.inputs", "linkedftc.loop.simulation"]


def test_no_module_imports_one_that_imports_it_back():
    cycles = []
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        path.append(m)
        for n in sorted(RUNTIME[m]):
            if state.get(n) == 1:
                cycles.append(path[path.index(n):] + [n])
            elif n not in state:
                visit(n)
        path.pop()
        state[m] = 2

    for m in sorted(RUNTIME):
        if m not in state:
            visit(m)
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_this_graph_sees_the_imports():
    """The reader above is what the other tests rely on: check it against known edges."""
    assert "linkedftc.scenarios.tables" in GRAPH["linkedftc.batch.spec"]
    assert "linkedftc.model.generated" in GRAPH["linkedftc.commands.models"]  # from ..model import generated
    assert "linkedftc" in GRAPH["linkedftc.runs.simulation"]  # from .. import __version__
    assert "linkedftc.scenarios.loop_inputs" in GRAPH["linkedftc.outputs.result"]
    # an import for annotations only: a layer's import, not a runtime one
    assert "linkedftc.scenarios.scenario" in GRAPH["linkedftc.scenarios.physics"]
    assert "linkedftc.scenarios.scenario" not in RUNTIME["linkedftc.scenarios.physics"]


@pytest.mark.slow
def test_each_module_imports_alone():
    """In a fresh interpreter each, every module imports first (no import order it relies on)."""
    names = sorted(set(MODULES) - {"linkedftc.__main__"})  # __main__ runs the command line
    code = ("import subprocess, sys\n"
            "bad = [m for m in sys.argv[1:] if subprocess.run([sys.executable, '-c', 'import ' + m]).returncode]\n"
            "print(' '.join(bad))\n")
    res = subprocess.run([sys.executable, "-c", code, *names], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0 and res.stdout.strip() == "", res.stdout + res.stderr[-2000:]


def test_the_cache_key_covers_every_source_of_the_step():
    """compiled.SOURCES: every runtime module that composes the step function or its C code."""
    from linkedftc.loop.compiled import MANIFEST_KEYS, PACKAGE, SOURCES

    assert all((PACKAGE / s).is_file() for s in SOURCES) and "loop/loop.c" in SOURCES
    reached = {"linkedftc.loop.closed_loop", "linkedftc.loop.compiled"}
    reached |= _closure("linkedftc.loop.closed_loop") | _closure("linkedftc.loop.compiled")
    # Not shaping the code: the cache stores the library's bytes; the loader of generated/ is
    # covered by the manifest (its files' SHA-256 and the chain: MANIFEST_KEYS); errors and
    # locks hold no step code.  A new module needs a decision here.
    covered = {"linkedftc.loop.cache", "linkedftc.model.generated", "linkedftc.errors", "linkedftc.locks"}
    composing = {MODULES[m].relative_to(SRC).as_posix() for m in reached - covered}
    assert composing <= set(SOURCES), f"sources of the step missing from compiled.SOURCES: {composing - set(SOURCES)}"
    assert {"files", "chain", "measured_signals"} <= set(MANIFEST_KEYS)


def test_no_source_file_is_hidden_by_an_ignore_rule():
    """A part named like an ignored folder (runs/ of run folders) is still in the repository:
    every file of the runtime, tests and benchmarks is seen by git (a fresh clone has it)."""
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    files = [p.relative_to(ROOT).as_posix() for d in ("src", "tests", "benchmarks") for p in (ROOT / d).rglob("*")
             if p.is_file() and "__pycache__" not in p.parts and ".egg-info" not in p.as_posix()
             and p.suffix in (".py", ".toml", ".c", ".h", ".js")]
    res = subprocess.run(["git", "check-ignore", "--no-index", "--stdin"], cwd=ROOT, input="\n".join(files),
                         capture_output=True, text=True)
    assert res.stdout.strip() == "", f"ignored by .gitignore, so not committed: {res.stdout.split()}"


def test_pyproject_ships_every_package_and_its_data():
    tool = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    packages = {_name(p) for p in SRC.rglob("__init__.py") if "__pycache__" not in p.parts}
    assert packages <= set(tool["packages"]), f"not in [tool.setuptools] packages: {packages - set(tool['packages'])}"
    data = [p for p in SRC.rglob("*") if p.is_file() and p.suffix not in (".py", ".pyc")
            and "__pycache__" not in p.parts]
    assert {p.suffix for p in data} >= {".toml", ".c"}
    for p in data:
        package = next(q for q in p.parents if (q / "__init__.py").is_file())
        patterns = tool["package-data"].get(_name(package / "__init__.py"), [])
        rel = p.relative_to(package).as_posix()
        assert any(fnmatch.fnmatch(rel, pat) for pat in patterns), f"{p.relative_to(ROOT)} is not package data"


if __name__ == "__main__":  # pragma: no cover
    sys.exit(pytest.main([__file__, "-q"]))
