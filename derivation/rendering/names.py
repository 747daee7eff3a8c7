"""The paper's notation of a symbol's name, read from the name SymPy prints: ``theta2dot`` is
theta with a dot and the subscript 2, ``e_theta_dot`` e-dot with subscript theta, ``Im1`` I_m1,
``M1bar`` M-bar with subscript 1 (the reduced matrices), ``e_tilde`` e-tilde.  Shared by the
MathML and LaTeX printers (:mod:`.printers`) and the widths of :mod:`.lines`.
"""

from __future__ import annotations

import re

import sympy as sp
from sympy.printing.conventions import split_super_sub
from sympy.printing.latex import translate as latex_translate
from sympy.printing.pretty.pretty_symbology import greek_unicode

_DOT = re.compile(r"_?(d*dot)$")  # theta2dot, e_x_dot, omega_d_ddot
_SPLIT_BASE = {"Im": ("I", "m"), "Ta": ("T", "alpha")}  # Im1 -> I_m1 (the paper's), Ta11 -> T_alpha11
_GREEK = re.compile("|".join(sorted((n for n in greek_unicode if n.islower()), key=len, reverse=True)))

#: accent suffix -> (its MathML character, its LaTeX command)
ACCENTS = {"bar": ("\u00af", "bar"), "_tilde": ("~", "tilde")}  # M1bar, e_tilde: (MathML, LaTeX)


def accent(name: str) -> tuple[str, str]:
    """A name without its accent suffix (M1bar, Bbar: the reduced matrices; e_tilde) and the
    accent ('bar', '_tilde' or '')."""
    for suffix in ACCENTS:
        if name.endswith(suffix) and len(name) > len(suffix):
            return name[:-len(suffix)], suffix
    return name, ""


def bar(name: str) -> tuple[str, bool]:
    """A name without its 'bar' and whether it had one."""
    base, acc = accent(name)
    return (base, True) if acc == "bar" else (name, False)


def parts(name: str) -> tuple[str, int, str]:
    """(base, number of dots, subscript) of a symbol name, in SymPy's words (e.g. 'theta');
    an accent suffix ('bar', '_tilde') is :func:`accent`'s."""
    name = accent(name)[0]
    dots, m = 0, _DOT.search(name)
    if m and m.start() > 0:
        dots, name = len(m.group(1)) - 2, name[:m.start()]
    base, sups, subs = split_super_sub(name)
    if any(s.startswith("dot") for s in subs):  # eta_c_dot1: a dotted entry of a vector
        dots = 1
        subs = [s[3:] if s.startswith("dot") else s for s in subs]
    prefix = ""
    if base in _SPLIT_BASE:
        base, prefix = _SPLIT_BASE[base]
    return base, dots, prefix + "".join(subs + sups)


def unicode_sub(sub: str) -> str:
    """Greek names inside a subscript (e_theta) as their letters."""
    return _GREEK.sub(lambda m: greek_unicode[m.group(0)], sub)


def latex_name(sym: sp.Symbol) -> str:
    """The LaTeX of a symbol in the paper's notation (accents, dots, a Greek subscript)."""
    base, dots, sub = parts(sym.name)
    prime = base.endswith("prime") and len(base) > 5
    base = base[:-5] if prime else base
    out = latex_translate(base) if len(base) > 1 else base
    acc = accent(sym.name)[1]
    out = f"\\{ACCENTS[acc][1]}{{{out}}}" if acc else out
    out += "'" if prime else ""
    if dots:
        out = "\\" + "d" * (dots - 1) + "dot{" + out + "}"
    if sub:
        out += "_{" + _GREEK.sub(lambda m: "\\" + m.group(0) + " ", sub).strip() + "}"
    return out


def is_named(expr) -> bool:
    """An applied undefined function named like a symbol (M(q), M1bar(q), V1(z)), not rank(...)."""
    from sympy.core.function import AppliedUndef

    name = type(expr).__name__
    return isinstance(expr, AppliedUndef) and (len(name) <= 2 or bar(name)[1] or "_" in name or name in greek_unicode
                                               or name[0].isupper() and any(c.isdigit() for c in name))
