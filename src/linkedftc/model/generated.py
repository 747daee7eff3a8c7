"""Loading the CasADi functions that the derivation emitted into ``generated/``.

The files are found in ``$LINKEDFTC_GENERATED`` if set, else in the checkout's
``generated/`` when the runtime runs from a checkout (so ``make generate`` takes effect at
once), else in the copy the wheel installs as package data (``linkedftc/_generated``).

``load_model("nominal")`` returns a :class:`GeneratedModel` whose ``functions`` map the
contract names (``M``, ``eta_dot``, ``eta_c``, ...) to ``casadi.Function`` objects and whose
``chain`` (a :class:`~.chain.Chain`; :func:`model_chain` reads it from the manifest alone) holds every
size and name the runtime needs: coordinates q, quasi-velocities eta, wheels, torques,
measured signals, units, points, and whether the paper's kinematic law holds.  Every file is
checked against ``manifest.json`` (its SHA-256 and the CasADi version that wrote it) so that
a missing, corrupt or foreign file is reported with the file name and the command that
fixes it, never as a CasADi traceback.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass, field
from functools import cache, cached_property
from pathlib import Path, PurePosixPath

import casadi as ca

from ..errors import GeneratedFilesError
from .chain import Chain, chain_problem

#: The folder of the package linkedftc (this module is linkedftc/model/generated.py).
HERE = Path(__file__).resolve().parents[1]
#: generated/ as the wheel ships it: package data of linkedftc (pyproject maps generated/ there).
PACKAGED_FOLDER = HERE / "_generated"
#: The checkout (src/linkedftc/ lives two levels below it) and its generated/, which
#: `make generate` rewrites; an editable install keeps reading it.
CHECKOUT = HERE.parents[1]
CHECKOUT_FOLDER = CHECKOUT / "generated"
#: A parameter's bound in the manifest (``parameter_info``) -> the scenario check it implies.
PARAMETER_BOUNDS: dict[str, dict[str, float]] = {"positive": {"gt": 0.0}, "nonnegative": {"ge": 0.0}, "real": {}}


def running_from_checkout() -> bool:
    """True when this runtime is the checkout's src/linkedftc (editable install or PYTHONPATH)."""
    return HERE.parent.name == "src" and (CHECKOUT / "pyproject.toml").is_file() and (
        CHECKOUT / "derivation" / "derive.py").is_file()


#: Where the generated functions are read from when $LINKEDFTC_GENERATED is not set.
DEFAULT_FOLDER = CHECKOUT_FOLDER if running_from_checkout() else PACKAGED_FOLDER


def generated_root() -> Path:
    """``$LINKEDFTC_GENERATED`` if set, else the checkout's ``generated/`` or the installed copy."""
    env = os.environ.get("LINKEDFTC_GENERATED")
    return Path(env) if env else DEFAULT_FOLDER


def is_installed_copy(folder: Path) -> bool:
    """True for the generated files inside the installed package (never to be rewritten)."""
    folder = Path(folder).resolve()
    return folder == PACKAGED_FOLDER or PACKAGED_FOLDER in folder.parents


def regenerate_hint(folder: Path) -> str:
    """The fix for a damaged ``folder`` of generated files, for the layout it belongs to."""
    folder = Path(folder).resolve()
    if folder == CHECKOUT_FOLDER.resolve() or CHECKOUT_FOLDER.resolve() in folder.parents:
        return "run `make generate` in the checkout to regenerate generated/"
    if is_installed_copy(folder):
        return "the installed linkedftc is damaged; reinstall it (pip install --force-reinstall linkedftc)"
    root = folder.parent if (folder.parent / "manifest.json").is_file() else folder
    hint = f"regenerate it with `linkedftc derive --out {root}` (needs pip install 'linkedftc[derive]')"
    return hint + (", or unset LINKEDFTC_GENERATED to use the installed files"
                   if os.environ.get("LINKEDFTC_GENERATED") else "")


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

    @cached_property
    def chain(self) -> Chain:
        """Sizes, names and units of the chain (:class:`~linkedftc.model.chain.Chain`)."""
        return Chain.from_manifest(self.manifest)

    # The chain's facts, each also ``chain.<name>``.
    coordinates = property(lambda self: self.chain.coordinates, doc="q's names: x, y, theta_N, ..., theta_1")
    eta_names = property(lambda self: self.chain.eta, doc="eta's names: v_N, omega_1")
    wheels = property(lambda self: self.chain.wheels, doc="the wheels in the order of sigma, tau and u")
    torques = property(lambda self: self.chain.torques, doc="tau's names, robot 1 first")
    measured_signals = property(lambda self: self.chain.measured_signals, doc="q then eta, as measured")
    signal_units = property(lambda self: self.chain.signal_units, doc="measured signal -> unit")
    n_robots = property(lambda self: self.chain.n_robots, doc="N, the robots of the chain")
    kinematic_law = property(lambda self: self.chain.kinematic_law, doc='"paper", or None: no tracking law')
    kinematic_law_reason = property(lambda self: self.chain.kinematic_law_reason, doc="why (not)")
    points = property(lambda self: self.chain.points, doc="the columns of the function points(q, p)")
    robot_parameters = property(lambda self: self.chain.robot_parameters, doc="per robot: its parameters' names")
    link_parameters = property(lambda self: self.chain.links, doc="per link: its parameters' names")

    @property
    def parameter_info(self) -> tuple[dict, ...]:
        """``{name, unit, default, bound, description}`` of each parameter of p, in order."""
        return tuple(self.manifest["parameter_info"])

    def __getitem__(self, name: str) -> ca.Function:
        try:
            return self.functions[name]
        except KeyError:
            raise GeneratedFilesError(
                f"{self.folder}: no generated function '{name}' (have: {', '.join(self.functions)}); "
                f"{regenerate_hint(self.folder)}"
            ) from None


def _fail(path: Path, why: str) -> GeneratedFilesError:
    return GeneratedFilesError(f"{path}: {why}; {regenerate_hint(path.parent)}")


def _safe_relative(rel: object) -> bool:
    """A manifest-listed file: a relative path with no ``..``, so it stays inside its folder."""
    if not isinstance(rel, str) or not rel or "\\" in rel:
        return False
    path = PurePosixPath(rel)
    return not path.is_absolute() and ".." not in path.parts and ":" not in path.parts[0]


def _shape_problem(m: object) -> str | None:
    """What is wrong with the structure of a parsed manifest (None when it is usable)."""
    if not isinstance(m, dict):
        return f"a JSON {type(m).__name__}, not an object"
    want = {"casadi": str, "parameters": list, "functions": list, "files": dict}
    for key, kind in want.items():
        if key not in m:
            return f"no '{key}' entry"
        if not isinstance(m[key], kind):
            return f"'{key}' is a {type(m[key]).__name__}, not a {kind.__name__}"
    if not all(isinstance(n, str) and n for n in m["parameters"]):
        return "'parameters' must list parameter names"
    if (why := _parameter_info_problem(m)) is not None:
        return why
    for spec in m["functions"]:
        if not (isinstance(spec, dict) and isinstance(spec.get("name"), str) and spec["name"].isidentifier()):
            return f"'functions' entry {str(spec)[:40]!r} has no valid 'name'"
    for rel, sha in m["files"].items():
        if not _safe_relative(rel):
            return f"'files' lists {rel!r}, which is not a path inside the folder"
        if not isinstance(sha, str):
            return f"'files' entry {rel!r} has no SHA-256 string"
    if (why := chain_problem(m)) is not None:
        return why
    rows = m.get("redundancy", [])
    row_types = {"sigma": str, "rank": int, "compensable": str, "singular_set": str}
    if not isinstance(rows, list) or not all(
            isinstance(r, dict) and all(isinstance(r.get(k), t) for k, t in row_types.items()) for r in rows):
        return "'redundancy' must list {sigma, rank, compensable, singular_set} entries"
    n_wheels = len(m["chain"]["wheels"])
    if rows and {len(r["sigma"]) for r in rows} != {n_wheels}:
        return f"'redundancy' sigma must have one digit per wheel ({n_wheels})"
    return None


def _parameter_info_problem(m: dict) -> str | None:
    """``parameter_info``: for each name of ``parameters``, in order, its unit, default and bound."""
    info = m.get("parameter_info")
    if info is None:
        return "no 'parameter_info' entry (the units, defaults and bounds of the parameters)"
    if not isinstance(info, list) or [e.get("name") if isinstance(e, dict) else None for e in info] != m["parameters"]:
        return "'parameter_info' must hold one {name, unit, default, bound, description} entry per name of 'parameters'"
    for e in info:
        default, bound = e.get("default"), e.get("bound")
        if not (isinstance(e.get("unit"), str) and isinstance(e.get("description"), str)):
            return f"'parameter_info' entry {e['name']!r} needs a 'unit' and a 'description' string"
        if bound not in PARAMETER_BOUNDS:
            return f"'parameter_info' entry {e['name']!r} has bound {bound!r}, not one of {', '.join(PARAMETER_BOUNDS)}"
        if not (isinstance(default, (int, float)) and not isinstance(default, bool) and math.isfinite(default)
                and _within(default, bound)):
            return f"'parameter_info' entry {e['name']!r} has default {default!r}, not a finite {bound} number"
    return None


def _within(value: float, bound: str) -> bool:
    limits = PARAMETER_BOUNDS[bound]
    return value > limits.get("gt", -math.inf) and value >= limits.get("ge", -math.inf)


def read_manifest(folder: Path) -> dict:
    """``folder/manifest.json``, checked for its structure (one GeneratedFilesError line if not)."""
    path = Path(folder) / "manifest.json"
    if not path.is_file():
        raise _fail(path, "missing (generated/ was never generated or is incomplete)")
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise _fail(path, f"corrupt manifest ({type(exc).__name__}: {' '.join(str(exc).split())})") from None
    if (why := _shape_problem(manifest)) is not None:
        raise _fail(path, f"corrupt manifest ({why})")
    return manifest


@cache
def _manifest_at(folder: Path) -> dict:
    return read_manifest(folder)


def model_manifest(model: str) -> dict:
    """The manifest of ``model`` in the generated root, read once per folder and process."""
    return _manifest_at(model_folder(model).resolve())


@cache
def _chain_at(folder: Path) -> Chain:
    return Chain.from_manifest(_manifest_at(folder))


def model_chain(model: str) -> Chain:
    """The :class:`~linkedftc.model.chain.Chain` of ``model`` (from its manifest alone, no function loaded)."""
    return _chain_at(model_folder(model).resolve())


def load_function(path: Path, manifest: dict, rel: str) -> ca.Function:
    if not path.is_file():
        raise _fail(path, "missing")
    expected = manifest["files"].get(rel)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise _fail(path, f"cannot read it ({exc.strerror or type(exc).__name__})") from None
    if expected is None or hashlib.sha256(data).hexdigest() != expected:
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
        why = (f"these files were written by CasADi {manifest['casadi']}, but CasADi {ca.__version__} is installed "
               f"(pip install 'casadi=={manifest['casadi']}', or regenerate them)")
        raise _fail(folder / "manifest.json", why)
    funcs = {}
    for spec in manifest["functions"]:
        rel = f"{spec['name']}.casadi"
        funcs[spec["name"]] = load_function(folder / rel, manifest, rel)
    return GeneratedModel(model, folder, manifest, funcs)


def load_model(model: str = "nominal", root: Path | None = None) -> GeneratedModel:
    """Load (once per process) the generated functions of ``model``."""
    return _load(model, model_folder(model, root).resolve())


def shadowed_folder() -> Path | None:
    """The default folder of generated models (the checkout's generated/ or the installed copy)
    while ``$LINKEDFTC_GENERATED`` points elsewhere: its models exist but are not read (None otherwise)."""
    env = os.environ.get("LINKEDFTC_GENERATED")
    if not env or Path(env).resolve() == DEFAULT_FOLDER.resolve() or not (DEFAULT_FOLDER / "manifest.json").is_file():
        return None
    return DEFAULT_FOLDER


def available_models(root: Path | None = None) -> list[str]:
    """The models in ``root`` (``nominal`` first); an error when it holds none at all."""
    root = generated_root() if root is None else Path(root)
    names = ["nominal"] if (root / "manifest.json").is_file() else []
    names += sorted(p.parent.name for p in root.glob("*/manifest.json"))
    if not names:
        where = "$LINKEDFTC_GENERATED" if os.environ.get("LINKEDFTC_GENERATED") and root == generated_root() else ""
        raise GeneratedFilesError(f"{root}{' (' + where + ')' if where else ''}: no generated models here "
                                  f"(no manifest.json); {regenerate_hint(root)}")
    return names
