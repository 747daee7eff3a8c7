"""List the models the runtime can simulate: the generated folders it finds, with their parameters.

Each model is a folder of generated functions (generated/ for ``nominal``, generated/NAME for a
variant) described by its manifest.json; a scenario picks one with ``model = "NAME"`` and sets
its parameters in ``[parameters]`` (those it leaves out take the default shown).  The folder
is $LINKEDFTC_GENERATED if set, else the checkout's generated/, else the installed copy.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from .. import generated as gen
from ..errors import GeneratedFilesError
from ..scenario import PAPER_PARAMETERS

HELP = "list the generated models, their parameters and functions"


def setup_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true",
                   help="print a JSON list of {model, folder, description, parameters, functions}")


def _origin(root) -> str:
    if os.environ.get("LINKEDFTC_GENERATED"):
        return "$LINKEDFTC_GENERATED"
    if gen.is_installed_copy(root):
        return "installed with linkedftc"
    return "the checkout's generated/" if root.resolve() == gen.CHECKOUT_FOLDER.resolve() else "generated files"


def describe(model: str, manifest: dict, folder) -> dict:
    """One model as the listing shows it; units and defaults from the manifest when it has them."""
    units = manifest.get("units") if isinstance(manifest.get("units"), dict) else {}
    defaults = manifest.get("defaults") if isinstance(manifest.get("defaults"), dict) else PAPER_PARAMETERS
    params = []
    for name in manifest["parameters"]:
        entry = {"name": name, "default": defaults.get(name)}
        if name in units:
            entry["unit"] = units[name]
        params.append(entry)
    return {
        "model": model,
        "folder": str(folder),
        "description": str(manifest.get("description", "")),
        "parameters": params,
        "functions": [f["name"] for f in manifest["functions"]],
        "casadi": manifest["casadi"],
    }


def _param_text(p: dict) -> str:
    value = "required" if p["default"] is None else f"{p['default']:g}"
    return f"{p['name']}={value}" + (f" {p['unit']}" if p.get("unit") else "")


def run(args: argparse.Namespace) -> int:
    root = gen.generated_root()
    items, broken = [], []
    for model in gen.available_models(root):
        folder = gen.model_folder(model, root)
        try:
            items.append(describe(model, gen.read_manifest(folder), folder))
        except GeneratedFilesError as exc:
            broken.append(f"linkedftc models: error: {exc}")
    if args.json:
        print(json.dumps(items, indent=2))
    else:
        print(f"models in {root} ({_origin(root)}):")
        for it in items:
            print(f"\n{it['model']}  ({len(it['functions'])} functions, folder {it['folder']})")
            if it["description"]:
                print(f"  {it['description']}")
            print(f"  parameters ({len(it['parameters'])}, default when a scenario leaves one out): "
                  + " ".join(_param_text(p) for p in it["parameters"]))
        print('\nuse one with model = "NAME" in a scenario, or --set model=NAME')
    for line in broken:
        print(line, file=sys.stderr)
    return 2 if broken else 0
