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

from ..errors import GeneratedFilesError
from ..model import generated as gen

HELP = "list the generated models, their parameters and functions"


def setup_arguments(p: argparse.ArgumentParser) -> None:
    """The arguments of ``linkedftc models``."""
    p.add_argument("--json", action="store_true",
                   help="print a JSON list of {model, folder, description, robots, wheels, kinematic_law, "
                        "kinematic_law_reason, tracking_laws (name, doc, gains, states, tracked_point), "
                        "parameters (name, unit, default, bound, description), functions}")


def _origin(root, default: bool = False) -> str:
    if os.environ.get("LINKEDFTC_GENERATED") and not default:
        return "$LINKEDFTC_GENERATED"
    if gen.is_installed_copy(root):
        return "installed with linkedftc"
    return "the checkout's generated/" if root.resolve() == gen.CHECKOUT_FOLDER.resolve() else "generated files"


def describe(model: str, manifest: dict, folder) -> dict:
    """One model as the listing shows it: each parameter's name, unit, default, bound and
    description, as its manifest declares them."""
    chain = manifest.get("chain", {})
    return {
        "model": model,
        "folder": str(folder),
        "description": str(manifest.get("description", "")),
        "robots": chain.get("robots"),
        "wheels": chain.get("wheels", []),
        "kinematic_law": chain.get("kinematic_law"),
        "kinematic_law_reason": chain.get("kinematic_law_reason", ""),
        "tracking_laws": [{k: e.get(k) for k in ("name", "doc", "gains", "states", "tracked_point")}
                          for e in manifest.get("kinematic_laws", [])],
        "parameters": [{k: e[k] for k in ("name", "unit", "default", "bound", "description")}
                       for e in manifest["parameter_info"]],
        "functions": [f["name"] for f in manifest["functions"]],
        "casadi": manifest["casadi"],
    }


_BOUND_TEXT = {"positive": "> 0", "nonnegative": ">= 0", "real": "any"}


def _param_text(p: dict) -> str:
    unit = f" {p['unit']}" if p["unit"] else ""
    return f"    {p['name']:<6} = {p['default']:<8g}{unit:<11} {_BOUND_TEXT[p['bound']]:<5} {p['description']}"


def run(args: argparse.Namespace) -> int:
    """``linkedftc models``: the generated models with their laws and parameters (a broken one named, not fatal);
    the exit code."""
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
            print(f"\n{it['model']}  ({it['robots']} robots, wheels {' '.join(it['wheels'])}; "
                  f"{len(it['functions'])} functions, folder {it['folder']})")
            if it["description"]:
                print(f"  {it['description']}")
            laws = it["tracking_laws"]
            if not laws:
                print(f"  simulate: no: {it['kinematic_law_reason']}")
            for i, law in enumerate(laws):
                default = " (default)" if i == 0 and len(laws) > 1 else ""
                gains = ", ".join([*law["gains"], "k4"])
                print(f"  simulate: [controller] kinematic = \"{law['name']}\"{default}: tracks "
                      f"{law['tracked_point']}; gains {gains}")
            print(f"  parameters ({len(it['parameters'])}; name = default unit, bound, meaning; "
                  "the default applies when a scenario leaves one out):")
            for p in it["parameters"]:
                print(_param_text(p))
        print('\nuse one with model = "NAME" in a scenario, or --set model=NAME')
        other = gen.shadowed_folder()
        if other is not None:
            here = set(gen.available_models(root))
            names = [m for m in gen.available_models(other) if m not in here]
            if names:
                print(f"not read while $LINKEDFTC_GENERATED is set, in {other} ({_origin(other, default=True)}): "
                      f"{', '.join(names)}; unset LINKEDFTC_GENERATED to use them, or derive them into {root} "
                      f"(linkedftc derive --model NAME --out {root} --force)")
    for line in broken:
        print(line, file=sys.stderr)
    return 2 if broken else 0
