"""CasADi functions to C that an embedded build accepts: C99, only <math.h>, no dynamic memory,
no mutable globals, clean under ``-std=c99 -Wall -Wextra -Werror -pedantic``.

CasADi's code generator (``casadi.CodeGenerator``) already emits self-contained C for SX
functions: scalar locals, ``static const`` sparsity patterns, helpers such as ``casadi_sq``, and
no allocation.  Two things are adapted here: the entry points take ``iw``, ``w`` and ``mem`` even
where they do not use them (``-Wextra``'s unused-parameter warnings, fatal with ``-Werror``),
which get ``(void)`` casts; and the result is checked (:func:`rule_problems`) for what the
rules forbid, so that a future CasADi that emits a global or a ``malloc`` is refused rather than
shipped.
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

import casadi as ca

#: The signature of every function CasADi generates (the entry points and their bodies).
_ENTRY = re.compile(r"^((?:static )?int \w+\(const casadi_real\*\* arg, casadi_real\*\* res, casadi_int\* iw, "
                    r"casadi_real\* w, int mem\)\s*\{)", re.M)
_RELEASE = re.compile(r"^(void \w+_release\(int mem\)\s*\{)", re.M)
#: What the rules forbid in emitted C: allocation, other headers, writable file-scope data.
_FORBIDDEN = {
    "dynamic memory": re.compile(r"\b(malloc|calloc|realloc|free|alloca)\s*\("),
    "a header other than <math.h>": re.compile(r"#\s*include\s*(?:<(?!math\.h>)|\"(?!linkedftc_\w+\.h\"))"),
    "a mutable global": re.compile(r"^(?:static\s+)?(?!const\b)(?:casadi_real|casadi_int|double|float|int|long|char)"
                                   r"\s+\w+(?:\[[^\]]*\])*\s*(?:=[^;]*)?;", re.M),
}


def c_source(functions: list[ca.Function], name: str) -> str:
    """The C of ``functions`` in one translation unit ``name`` (its internal symbols prefixed with
    the file's stem), adapted and checked as the module says."""
    with tempfile.TemporaryDirectory(prefix="linkedftc-export-") as tmp:
        cg = ca.CodeGenerator(name, {"with_header": False, "with_export": False, "verbose": False})
        for fn in functions:
            cg.add(fn)
        cg.generate(tmp + os.sep)
        text = (Path(tmp) / name).read_text()
    text = _ENTRY.sub(r"\1\n  (void)arg; (void)res; (void)iw; (void)w; (void)mem;", text)
    text = _RELEASE.sub(r"\1\n  (void)mem;", text)
    problems = rule_problems(text)
    if problems:
        raise RuntimeError(f"CasADi {ca.__version__} emitted C that breaks the export's rules: {'; '.join(problems)}")  # type: ignore[attr-defined]  # not in CasADi's stubs
    return text


def rule_problems(text: str) -> list[str]:
    """What in C ``text`` breaks the rules (empty: none), each with its first offending line."""
    out = []
    for what, pattern in _FORBIDDEN.items():
        match = pattern.search(text)
        if match:
            line = text[:match.start()].count("\n") + 1
            out.append(f"{what} at line {line}: {text.splitlines()[line - 1].strip()[:80]}")
    return out


def work_sizes(fn: ca.Function) -> dict[str, int]:
    """The sizes of the work arrays ``fn``'s C needs (at least 1 each: C has no empty arrays)."""
    return {"arg": max(1, fn.sz_arg()), "res": max(1, fn.sz_res()), "iw": max(1, fn.sz_iw()),
            "w": max(1, fn.sz_w())}
