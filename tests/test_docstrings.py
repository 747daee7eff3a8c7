"""Every public function and class of src/linkedftc has a docstring; the CLI-facing API documents
its parameters (after python-control's ``control/tests/docstrings_test.py``).

Public: a module-level function or class, or a method or property of a public class, whose name
does not start with ``_``.
"""

from __future__ import annotations

import argparse
import ast
import inspect
from pathlib import Path

import linkedftc
from linkedftc.cli import build_parser

SRC = Path(__file__).resolve().parents[1] / "src" / "linkedftc"


def _public_definitions() -> dict[str, bool]:
    """``path:qualname`` -> whether it has a docstring, for every public definition under SRC."""
    out: dict[str, bool] = {}

    def walk(body: list[ast.stmt], path: str, prefix: str) -> None:
        for node in body:
            definition = isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef)
            if definition and not node.name.startswith("_"):
                out[f"{path}:{prefix}{node.name}"] = ast.get_docstring(node) is not None
                if isinstance(node, ast.ClassDef):
                    walk(node.body, path, f"{prefix}{node.name}.")

    for p in sorted(SRC.rglob("*.py")):
        walk(ast.parse(p.read_text(encoding="utf-8")).body, p.relative_to(SRC).as_posix(), "")
    return out


def test_every_public_function_and_class_has_a_docstring():
    found = _public_definitions()
    assert len(found) > 300  # the walk sees the package
    missing = sorted(name for name, documented in found.items() if not documented)
    assert not missing, f"public names without a docstring: {missing}"


def test_every_option_of_the_command_line_has_a_help_text():
    """The CLI's parameters: every option and argument of every subcommand says what it is."""
    def undocumented(parser: argparse.ArgumentParser, path: str) -> list[str]:
        bad = []
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    bad += undocumented(sub, f"{path} {name}")
            elif not isinstance(action, argparse._HelpAction) and not action.help:
                bad.append(f"{path}: {action.dest}")
        return bad

    assert undocumented(build_parser(), "linkedftc") == []


def test_the_python_api_documents_each_parameter():
    """``linkedftc.simulate``, ``load_scenario``, ``sweep``...: each named parameter is in the docstring."""
    checked = 0
    for name in linkedftc.__all__:
        obj = getattr(linkedftc, name)
        if not inspect.isfunction(obj):
            continue
        doc = inspect.getdoc(obj) or ""
        params = [p.name for p in inspect.signature(obj).parameters.values()
                  if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]
        assert all(p in doc for p in params), f"linkedftc.{name}: parameters not in its docstring: " + \
            ", ".join(p for p in params if p not in doc)
        checked += 1
    assert checked >= 5
