"""The runtime's layout: one subpackage per part, no import cycle, and what the wheel and the
compiled-loop cache must know about it.

The parts (``src/linkedftc/``): ``model`` (access to generated/), ``loop`` (the closed loop),
``scenarios``, ``batch`` (sweeps), ``outputs``, ``export`` (C and FMUs) and ``logs`` (bags, offline
diagnosis); ``cli``, ``commands``, ``errors``, ``interrupts``, ``locks`` and ``user_files`` stay at the top.
Imports are read from the source (every
``import`` statement, those inside functions included), so a cycle hidden behind an import
inside a function counts as one; only imports under ``if TYPE_CHECKING:`` (for annotations,
never run) are not edges.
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
PARTS = ("model", "loop", "scenarios", "batch", "outputs", "export", "logs")
TOP = {"__init__", "__main__", "cli", "errors", "interrupts", "locks", "user_files", "commands", *PARTS}


def _name(path: Path) -> str:
    parts = ("linkedftc", *path.relative_to(SRC).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_name(p): p for p in sorted(SRC.rglob("*.py")) if "__pycache__" not in p.parts}


def _imports(name: str) -> set[str]:
    """The linkedftc modules that module ``name`` imports (``from .x import y`` names the module
    ``x.y`` when that is one, else ``x``)."""
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for guard in [n for n in ast.walk(tree) if isinstance(n, ast.If) and ast.unparse(n.test) == "TYPE_CHECKING"]:
        guard.body = []  # imports only for the type checker: never run, so no edge of the import graph
    for node in ast.walk(tree):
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


GRAPH = {name: _imports(name) for name in MODULES}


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


def test_no_module_imports_one_that_imports_it_back():
    cycles = []
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        path.append(m)
        for n in sorted(GRAPH[m]):
            if state.get(n) == 1:
                cycles.append(path[path.index(n):] + [n])
            elif n not in state:
                visit(n)
        path.pop()
        state[m] = 2

    for m in sorted(GRAPH):
        if m not in state:
            visit(m)
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_this_graph_sees_the_imports():
    """The reader above is what the other tests rely on: check it against known edges."""
    assert "linkedftc.scenarios.tables" in GRAPH["linkedftc.batch.spec"]
    assert "linkedftc.model.generated" in GRAPH["linkedftc.commands.models"]  # from ..model import generated
    assert "linkedftc" in GRAPH["linkedftc.loop.simulation"]  # from .. import __version__
    assert "linkedftc.loop.inputs" in GRAPH["linkedftc.outputs.result"]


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
