"""The derivation cache: a finished derivation (:class:`~..derive.Derived`), stored under a key of
everything it was made from, so that ``linkedftc verify --model NAME`` checks the emitted
functions without deriving the model a second time.

The key (:func:`derivation_key`) is the SHA-256 of

* the model description itself: ``repr`` of the :class:`~..description.chain.ChainModel` (its name, text,
  robots and links, every parameter's name, unit, default and bound), so that a changed default,
  bound, offset or friction is another entry;
* :func:`.emit.derivation_hash` (the sources of the derivation and the shipped descriptions), so
  that a changed derivation never passes with an old entry;
* the versions of SymPy, CasADi, NumPy and Python, and this module's :data:`FORMAT`.

An entry lives in the folder of the compiled-loop cache (``$LINKEDFTC_CACHE``, default
``~/.cache/linkedftc``; :func:`linkedftc.loop.cache.cache_dir`) as
``derivation-<model>-<key>.pickle`` with its record ``.json`` (key, size, SHA-256), written the
way the loop cache writes its libraries (:func:`linkedftc.loop.cache.install_entry`: the
entry, then its record, each atomically) while ``derivation-<model>-<key>.lock`` is held.  The
pickle holds the whole ``Derived`` (SymPy's own pickling, the fastest of the formats measured:
docs/choices.md); CasADi values in it (SX, MX, Function) travel as CasADi's serialisation
(``casadi.global_pickle_context``).  Pickle runs code when loaded: the folder must be as
private as the compiled loops it already holds (which are mapped as machine code).

An entry that does not match its record, does not unpickle, or holds another key or model is
ignored with one notice and derived again; a folder that cannot be written costs one notice
and the derivation is simply not kept.
"""

from __future__ import annotations

import contextlib
import hashlib
import pickle
import platform
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import casadi as ca
import numpy as np
import sympy as sp

from linkedftc.locks import FileLock
from linkedftc.loop.cache import CacheNotWritable, cache_dir, install_entry, verify_entry

from ..derive import Derived
from ..description.chain import ChainModel

#: The layout of an entry; a change makes every older entry another key.
FORMAT = 1
PREFIX = "derivation"

Log = Callable[[str], None]


def derivation_key(model: ChainModel) -> str:
    """The cache key of ``model``'s derivation (24 hex digits of a SHA-256, see the module)."""
    from . import emit  # emit imports the whole derivation; only the key needs it

    h = hashlib.sha256()
    for part in (f"format {FORMAT}", repr(model), emit.derivation_hash(), f"sympy {sp.__version__}",
                 f"casadi {ca.__version__}", f"numpy {np.__version__}", f"python {platform.python_version()}"):
        h.update(part.encode() + b"\0")
    return h.hexdigest()[:24]


def entry_path(model: ChainModel, key: str | None = None) -> Path:
    """Where ``model``'s derivation is cached (the file need not exist)."""
    return cache_dir() / f"{PREFIX}-{model.name}-{key or derivation_key(model)}.pickle"


@dataclass(frozen=True)
class Entry:
    """What an entry holds: the derivation and how it was made."""

    key: str
    model: str
    derived: Derived
    checked: bool  # whether derive() checked its identities (linkedftc derive does)
    seconds: float  # the derivation's time (sum of its steps)
    written: float  # time.time() when it was stored


class NotPicklable(Exception):
    """A derivation pickle cannot write (an expression nested deeper than the recursion limit,
    a value of a type pickle does not know): it is then simply not cached."""


def _dumps(entry: Entry) -> bytes:
    try:
        with ca.global_pickle_context():
            return pickle.dumps(entry, protocol=pickle.HIGHEST_PROTOCOL)
    except (RecursionError, pickle.PicklingError, TypeError, AttributeError) as exc:
        raise NotPicklable(f"{type(exc).__name__}: {str(exc)[:80]}") from None


def _loads(data: bytes) -> object:
    with ca.global_unpickle_context():
        return pickle.loads(data)


def _read(path: Path, key: str, model: ChainModel) -> tuple[Entry | None, str]:
    """(the entry, "") or (None, the problem): "missing", or what is damaged."""
    problem, _ = verify_entry(path, key)
    if problem is not None:
        return None, problem
    try:
        entry = _loads(path.read_bytes())
    except Exception as exc:  # a pickle from elsewhere may raise anything while it is rebuilt
        return None, f"it does not load ({type(exc).__name__}: {str(exc)[:80]})"
    if not isinstance(entry, Entry) or not isinstance(entry.derived, Derived):
        return None, "it holds something other than a derivation"
    if entry.key != key or entry.model != model.name or entry.derived.model != model:
        return None, "it holds the derivation of another description"
    return entry, ""


_HELD = threading.local()  # the entries whose lock this thread holds (``_HELD.paths``)


def _holding(path: Path) -> bool:
    return path in getattr(_HELD, "paths", set())


@contextlib.contextmanager
def _locked(path: Path):
    """Hold ``<entry>.lock`` (waiting for it): one writer per entry across processes and threads.
    A thread that holds it already (``obtain`` deriving, and derive's hook storing) just goes on."""
    if _holding(path):
        yield
        return
    lock = FileLock(path.with_suffix(".lock"))
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        lock.acquire(wait=True)
    except OSError as exc:
        raise CacheNotWritable(path.parent, exc) from None
    _HELD.paths = getattr(_HELD, "paths", set()) | {path}
    try:
        with lock:
            yield
    finally:
        _HELD.paths = _HELD.paths - {path}


def _entry_of(dv: Derived, key: str, checked: bool) -> Entry:
    return Entry(key, dv.model.name, dv, checked, float(sum(dv.timings.values())), time.time())


def store(dv: Derived, log: Log | None = None, checked: bool = True) -> Path | None:
    """Keep ``dv`` in the cache (replacing its entry); the entry's path, or None with one line to
    ``log`` when the folder cannot be written (the derivation itself stays valid)."""
    key = derivation_key(dv.model)
    path = entry_path(dv.model, key)
    if _holding(path):  # inside obtain(), which stores this derivation itself when derive() returns
        return path
    try:
        with _locked(path):
            install_entry(path, key, _dumps(_entry_of(dv, key, checked)))
    except CacheNotWritable as exc:
        if log:
            log(f"linkedftc: the derivation of '{dv.model.name}' is not cached: the cache folder {exc.folder} "
                f"cannot be written ({exc.reason}); set LINKEDFTC_CACHE to a writable folder to keep it")
        return None
    except NotPicklable as exc:
        if log:
            log(f"linkedftc: the derivation of '{dv.model.name}' is not cached: it cannot be pickled ({exc})")
        return None
    return path


def keep_derivations(notice: Log | None = None, timing: Log | None = None) -> None:
    """From now on, store every derivation this process finishes (``linkedftc derive`` calls it):
    registers :func:`store` in :data:`..derive.AFTER_DERIVE`.  ``notice`` gets the line of a folder
    that cannot be written, ``timing`` (if given) the seconds each store takes."""
    from .. import derive

    def hook(dv: Derived, checked: bool) -> None:
        t0 = time.perf_counter()
        path = store(dv, notice, checked)
        if timing and path is not None:
            timing(f"  {dv.model.name}: {'cached the derivation':<22} {time.perf_counter() - t0:6.2f} s ({path})")

    derive.AFTER_DERIVE["derivation cache"] = hook


def load(model: ChainModel, log: Log | None = None) -> Entry | None:
    """``model``'s cached derivation, or None when there is none or it is damaged (one line to
    ``log`` then, naming the file and the damage)."""
    key = derivation_key(model)
    path = entry_path(model, key)
    entry, problem = _read(path, key, model)
    if entry is None and problem != "missing" and log:
        log(f"linkedftc: the cached derivation {path} is damaged ({problem}); ignoring it")
    return _with_model(entry, model)


def _with_model(entry: Entry | None, model: ChainModel) -> Entry | None:
    """The entry on this process's ``model`` object (equal to the stored one: same symbols)."""
    return None if entry is None else replace(entry, derived=replace(entry.derived, model=model))


@dataclass(frozen=True)
class Obtained:
    """A derivation for the checks and where it came from."""

    derived: Derived
    cached: bool  # True: loaded from ``path``; False: derived now (and stored at ``path`` if not None)
    path: Path | None
    entry: Entry | None  # the loaded entry (cached) or None
    seconds: float  # loading or deriving


def obtain(model: ChainModel, derive: Callable[[], Derived], log: Log | None = None,
           fresh: bool = False) -> Obtained:
    """The cached derivation of ``model``; when there is none (or it is damaged, or ``fresh``),
    ``derive()`` once and store the result.  A second process asking for the same entry meanwhile
    waits for this one's derivation instead of deriving it too."""
    key = derivation_key(model)
    path = entry_path(model, key)
    t0 = time.perf_counter()
    if not fresh:
        entry = load(model, log)
        if entry is not None:
            return Obtained(entry.derived, True, path, entry, time.perf_counter() - t0)
    dv = None
    try:
        with _locked(path):
            if not fresh:
                entry, _ = _read(path, key, model)  # derived by another process while we waited
                if entry is not None:
                    entry = _with_model(entry, model)
                    return Obtained(entry.derived, True, path, entry, time.perf_counter() - t0)
            t0 = time.perf_counter()
            dv = derive()
            seconds = time.perf_counter() - t0
            install_entry(path, key, _dumps(_entry_of(dv, key, checked=False)))
            return Obtained(dv, False, path, None, seconds)
    except NotPicklable as exc:
        if log:
            log(f"linkedftc: the derivation of '{model.name}' is not cached: it cannot be pickled ({exc})")
        return Obtained(dv, False, None, None, seconds)
    except CacheNotWritable as exc:
        if log:
            log(f"linkedftc: the cache folder {exc.folder} cannot be written ({exc.reason}); the derivation "
                f"of '{model.name}' is not kept (set LINKEDFTC_CACHE to a writable folder)")
        if dv is None:
            t0 = time.perf_counter()
            dv = derive()
            seconds = time.perf_counter() - t0
        return Obtained(dv, False, None, None, seconds)


__all__ = ["derivation_key", "entry_path", "store", "keep_derivations", "load", "obtain", "Entry", "Obtained",
           "NotPicklable", "FORMAT"]
