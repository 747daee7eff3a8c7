"""The derivation's layout (issue 18.3): one subpackage per stage of its pipeline, each importing only
the stages before it.

``derivation/`` is installed as ``linkedftc.derivation``.  Its stages, in the order data flows
through them:

* ``description`` — what a model is: TOML descriptions, the catalogue, chain geometry, parameters;
* ``symbolic`` — small SymPy helpers shared by the stages (one module);
* ``mechanics`` — M(q), E(q, qdot), B(q) from the Lagrangian (15)-(16);
* ``constraints`` — A(q), S(q) and S^T A^T = 0 (7)-(14);
* ``reduction`` — S^T M S, S^T M Sdot, S^T E, S^T B (17)-(18), constraint forces, redundancy (21);
* ``laws`` — the kinematic tracking laws and their zero dynamics;
* ``derive`` — the pipeline: one model through every stage above (one module);
* ``emission`` — generated/: CasADi functions, C code, the manifest;
* ``checks`` — the paper check (``checks/paper``) and the checks of any chain (``checks/chain``);
* ``rendering`` — the verification typeset as HTML and Markdown.

Imports are read from the source, those inside functions included.
"""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DERIVATION = ROOT / "derivation"
STAGES = ("description", "symbolic", "mechanics", "constraints", "reduction", "laws", "derive", "emission",
          "checks", "rendering")
#: The stages that are one module rather than a folder.
MODULES = {"symbolic", "derive"}


def _sources() -> list[Path]:
    return [p for p in sorted(DERIVATION.rglob("*.py")) if "__pycache__" not in p.parts]


def _stage(path: Path) -> str:
    rel = path.relative_to(DERIVATION).parts
    return rel[0] if len(rel) > 1 else rel[0].removesuffix(".py")


def _imported_stages(path: Path) -> set[str]:
    """The stages ``path`` imports (relative imports, and absolute ones of linkedftc.derivation)."""
    package = list(path.relative_to(DERIVATION).parts[:-1])
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = package[: len(package) - node.level + 1]
            target = [*base, *(node.module.split(".") if node.module else [])]
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("linkedftc.derivation"):
            target = node.module.split(".")[2:]
        else:
            continue
        out |= {target[0]} if target else {a.name for a in node.names}
    return out - {_stage(path), "__init__"}


def test_the_top_holds_only_the_stages():
    top = {p.name.removesuffix(".py") for p in DERIVATION.iterdir()
           if p.name != "__pycache__" and (p.suffix == ".py" or p.is_dir())}
    assert top == {*STAGES, "__init__", "models"}, "a module at the top of derivation/ that belongs in a stage"
    for stage in set(STAGES) - MODULES:
        assert (DERIVATION / stage / "__init__.py").is_file(), stage
    assert not list((DERIVATION / "models").glob("*.py")), "models/ holds description files only"


def test_no_stage_imports_a_later_one():
    late = []
    for path in _sources():
        stage = _stage(path)
        if stage == "__init__":
            continue
        for other in _imported_stages(path):
            assert other in STAGES, f"{path.relative_to(ROOT)} imports {other!r}, which is not a stage"
            if STAGES.index(other) > STAGES.index(stage):
                late.append(f"{path.relative_to(ROOT)} ({stage}) imports {other}")
    assert not late, "\n".join(late)


def test_every_subpackage_is_in_the_wheel():
    tool = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]
    packages = {"linkedftc.derivation." + ".".join(p.parent.relative_to(DERIVATION).parts)
                for p in DERIVATION.rglob("__init__.py") if p.parent != DERIVATION and "__pycache__" not in p.parts}
    assert packages <= set(tool["packages"]), sorted(packages - set(tool["packages"]))


def test_subpackages_import_nothing_on_their_own():
    """Each stage's ``__init__`` is a docstring: importing one module loads only what it needs."""
    for init in DERIVATION.rglob("__init__.py"):
        if init.parent == DERIVATION or "__pycache__" in init.parts:
            continue
        body = ast.parse(init.read_text(encoding="utf-8")).body
        assert len(body) == 1 and isinstance(body[0], ast.Expr), init.relative_to(ROOT)
