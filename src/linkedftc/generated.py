"""Loading the CasADi functions that the derivation emitted into ``generated/``.

``load_model("nominal")`` returns a :class:`GeneratedModel` whose ``functions`` map the
contract names (``M``, ``eta_dot``, ``eta_c``, ...) to ``casadi.Function`` objects.  Every
file is checked against ``manifest.json`` (its SHA-256 and the CasADi version that wrote
it) so that a missing, corrupt or foreign file is reported with the file name and the
command that fixes it, never as a CasADi traceback.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import casadi as ca

from .errors import GeneratedFilesError

REGENERATE = "make generate"
#: The repository's generated/ (the runtime is used from a checkout: `make` installs it editable).
DEFAULT_FOLDER = Path(__file__).resolve().parents[2] / "generated"


def generated_root() -> Path:
    """``$LINKEDFTC_GENERATED`` if set, else the checkout's ``generated/``."""
    env = os.environ.get("LINKEDFTC_GENERATED")
    return Path(env) if env else DEFAULT_FOLDER


def model_folder(model: str, root: Path | None = None) -> Path:
    root = generated_root() if root is None else Path(root)
    return root if model == "nominal" else root / model


@dataclass(frozen=True)
class GeneratedModel:
    model: str
    folder: Path
    manifest: dict = field(repr=False)
    functions: dict[str, ca.Function] = field(repr=False)

    @property
    def parameters(self) -> tuple[str, ...]:
        return tuple(self.manifest["parameters"])

    def __getitem__(self, name: str) -> ca.Function:
        try:
            return self.functions[name]
        except KeyError:
            raise GeneratedFilesError(
                f"{self.folder}: no generated function '{name}' (have: {', '.join(self.functions)}); "
                f"run `{REGENERATE}`"
            ) from None


def _fail(path: Path, why: str) -> GeneratedFilesError:
    return GeneratedFilesError(f"{path}: {why}; run `{REGENERATE}` to regenerate generated/")


def read_manifest(folder: Path) -> dict:
    path = folder / "manifest.json"
    if not path.is_file():
        raise _fail(path, "missing (generated/ was never generated or is incomplete)")
    try:
        manifest = json.loads(path.read_text())
        manifest["functions"], manifest["files"], manifest["casadi"]  # noqa: B018 - shape check
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise _fail(path, f"corrupt manifest ({exc})") from None
    return manifest


def load_function(path: Path, manifest: dict, rel: str) -> ca.Function:
    if not path.is_file():
        raise _fail(path, "missing")
    expected = manifest["files"].get(rel)
    if expected is None or hashlib.sha256(path.read_bytes()).hexdigest() != expected:
        raise _fail(path, "corrupt or edited by hand (its SHA-256 does not match manifest.json)")
    try:
        return ca.Function.load(str(path))
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else "unreadable"
        raise _fail(path, f"CasADi cannot load it ({first})") from None


@cache
def _load(model: str, folder: Path) -> GeneratedModel:
    manifest = read_manifest(folder)
    if manifest["casadi"] != ca.__version__:
        why = f"these files were written by CasADi {manifest['casadi']}, but CasADi {ca.__version__} is installed"
        raise _fail(folder / "manifest.json", why)
    funcs = {}
    for spec in manifest["functions"]:
        rel = f"{spec['name']}.casadi"
        funcs[spec["name"]] = load_function(folder / rel, manifest, rel)
    return GeneratedModel(model, folder, manifest, funcs)


def load_model(model: str = "nominal", root: Path | None = None) -> GeneratedModel:
    """Load (once per process) the generated functions of ``model``."""
    return _load(model, model_folder(model, root).resolve())


def available_models(root: Path | None = None) -> list[str]:
    root = generated_root() if root is None else Path(root)
    names = ["nominal"] if (root / "manifest.json").is_file() else []
    names += sorted(p.parent.name for p in root.glob("*/manifest.json"))
    return names
