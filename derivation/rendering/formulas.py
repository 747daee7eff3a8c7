"""Expressions typeset for the rendered verification (derivation.rendering.verification).

Presentation MathML (SymPy's presentation printer, which Chromium >= 109 and Firefox lay out
natively, no script and no network) for HTML, LaTeX (``sympy.latex``) for Markdown pages,
which GitHub renders.  Both print the symbols in the paper's notation: ``theta2dot`` as
theta-dot with subscript 2, ``e_theta_dot`` as e-dot with subscript theta, ``Im1`` as I_m1.

A matrix with more than :data:`FULL_ENTRIES` entries, :data:`LIST_OPS` operations or :data:`WIDTH`
em is given as the list of its non-zero entries (the upper triangle only when it is symmetric); an
expression of more than :data:`MAX_OPS` operations is not typeset but named by its size
(:func:`too_big`).  Chromium does not break MathML lines: a displayed expression wider than
:data:`WIDTH` (:func:`width`, an estimate) is broken into left-aligned rows here (:class:`.lines._Lines`:
an ``mtable`` in MathML, an ``aligned`` block in LaTeX).  Minus signs are U+2212.

This module holds the displayed formula and the sizes; its parts, one concern each: :mod:`.names`
(the paper's notation of a symbol's name), :mod:`.printers` (SymPy's MathML and LaTeX printers in
that notation) and :mod:`.lines` (the estimated width and the line breaks).
"""

from __future__ import annotations

import sympy as sp

from .lines import WIDTH, latex_lines, mathml_lines, width
from .names import parts
from .printers import latex, mathml_body

__all__ = ["MAX_OPS", "FULL_ENTRIES", "LIST_OPS", "WIDTH", "entries", "is_listed", "latex", "latex_display",
           "latex_lines", "mathml", "mathml_body", "mathml_lines", "ops", "parts", "symbol_mathml", "too_big",
           "width"]

MAX_OPS = 600  # larger expressions are named by their size, not typeset
FULL_ENTRIES = 16  # larger matrices are listed entry by entry,
LIST_OPS = 200  # ... and so are those of more operations


def symbol_mathml(name: str) -> str:
    """A symbol name (theta2dot, M1bar, x') in the paper's notation, as MathML (no ``<math>``)."""
    return mathml_body(sp.Symbol(name.replace("'", "prime")))


def mathml(expr, display: bool = True) -> str:
    """``<math>`` element of ``expr`` (presentation MathML, namespaced, well-formed XML);
    ``display``: in display style (full-size fractions), still inline, so left-aligned.  A sum
    wider than :data:`WIDTH` is broken into aligned rows (:func:`rows`); Chromium has no MathML
    line breaking."""
    expr = sp.sympify(expr)
    mode = ' displaystyle="true"' if display else ""
    lines = mathml_lines(expr) if display and not isinstance(expr, sp.MatrixBase) else [mathml_body(expr)]
    if len(lines) == 1:
        body = lines[0]
    else:
        indent = '<mspace width="2em"/>'
        cells = "".join(f'<mtr><mtd columnalign="left" style="text-align: left">{indent if k else ""}{line}'
                        "</mtd></mtr>" for k, line in enumerate(lines))
        body = f'<mtable columnalign="left" displaystyle="true">{cells}</mtable>'
    return f'<math xmlns="http://www.w3.org/1998/Math/MathML"{mode}>{body}</math>'


def latex_display(expr) -> str:
    """LaTeX of a displayed ``expr``: one wider than :data:`WIDTH` as aligned rows."""
    expr = sp.sympify(expr)
    lines = latex_lines(expr) if not isinstance(expr, sp.MatrixBase) else [latex(expr)]
    if len(lines) == 1:
        return lines[0]
    return "\\begin{aligned}\n& " + " \\\\\n& \\quad ".join(lines) + "\n\\end{aligned}"


# --- size ---------------------------------------------------------------------------------------
def ops(expr) -> int:
    """Operations in a scalar or matrix expression (sum over the entries)."""
    if isinstance(expr, sp.MatrixBase):
        return sum(sp.count_ops(e) for e in expr)
    return int(sp.count_ops(sp.sympify(expr)))


def too_big(expr) -> str:
    """'' when ``expr`` is typeset, else what is shown instead (its size)."""
    n = ops(expr)
    if n <= MAX_OPS:
        return ""
    shape = f"{expr.shape[0]}x{expr.shape[1]} matrix" if isinstance(expr, sp.MatrixBase) else "expression"
    return f"a {shape} of {n} operations (more than {MAX_OPS}): not typeset"


def is_listed(expr) -> bool:
    """Whether ``expr`` is a matrix given entry by entry (:func:`entries`): more than
    :data:`FULL_ENTRIES` entries, :data:`LIST_OPS` operations or :data:`WIDTH` em."""
    return isinstance(expr, sp.MatrixBase) and len(expr) > 1 and (
        len(expr) > FULL_ENTRIES or ops(expr) > LIST_OPS or width(expr) > WIDTH)


def entries(M: sp.Matrix) -> tuple[list[tuple[str, sp.Expr]], str]:
    """The non-zero entries ('[i,j]' 1-based, value) of ``M`` and a note on what is left out."""
    sym = M.rows == M.cols and (M - M.T).is_zero_matrix
    out = [(f"[{i + 1},{j + 1}]", M[i, j]) for i in range(M.rows) for j in range(M.cols)
           if M[i, j] != 0 and not (sym and j < i)]
    zeros = sum(1 for e in M if e == 0)
    note = f"{M.rows}x{M.cols}: the {len(out)} non-zero entries" + (" on and above the diagonal "
                                                                    "(symmetric)" if sym else "")
    return out, note + (f"; {zeros} entries are 0" if zeros else "")
