"""The prose of the verification typeset: the ASCII math inside a check's text (titles, details,
erratum notes, conditions, table cells) as MathML for HTML and LaTeX for Markdown.

The checks keep their text (``linkedftc verify`` prints it, ``--json`` carries it); only the
rendered pages typeset it.  :func:`spans` cuts a text into prose and math: a math span is a run
of symbol names in the paper's vocabulary (``theta1``, ``e_theta``, ``M1bar``, ``tau_1r``, Greek
names, one-letter names next to an operator), numbers, operators and brackets.  Each side of
a relation (``=``, ``!=``, ``<`` ...) is parsed by SymPy, unevaluated and in the printed order,
and typeset by :mod:`.formulas`; what SymPy cannot parse is typeset token by token.  In prose,
a minus is U+2212, a range of equations an en dash, and a path of the machine the page was made
on is written relative to the project (:func:`no_paths`).
"""

from __future__ import annotations

import html
import re
import warnings
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path

import sympy as sp
from sympy.parsing.sympy_parser import (
    convert_xor,
    implicit_application,
    implicit_multiplication,
    parse_expr,
    standard_transformations,
)
from sympy.printing.pretty.pretty_symbology import greek_unicode

from . import formulas as rm

MINUS, EN_DASH, TIMES = "\u2212", "\u2013", "\u00d7"
FUNCTIONS = {"sin", "cos", "tan", "atan2", "sqrt", "exp", "rank", "det", "diag", "max", "min", "grad"}
_GREEK = {n for n in greek_unicode if n.islower()} | {"Lambda", "Sigma", "Omega", "Delta", "Phi"}
_TOKEN = re.compile(r"""
    (?P<tag>(?<![\w)])\((?:[A-C]\d+|\d+|i{1,3}|iv)\)(?!\w)      # (16), (A4), (iii): a number, not math
           |(?<=Sec\.\ )\d+(?:\.\d+)*)                        # Sec. 4.1
  | (?P<ddt>d/dt\b|(?<=\w)\(s\))                          # d/dt, robot(s): prose
  | (?P<unit>(?:kg|N)(?:(?:[*/]|\ (?=m\b|s\b|m\^|rad\b))(?:kg|m|s|rad)(?:(?:\^|\*\*)-?\d+)?)+
            |(?<=\d\ )(?:m/s|s|m)\b)                          # kg m^2, N m s/rad, 0.76 m/s, 0.002 s
  | (?P<dim>\d+x\d+\b)                                  # 2x4: a size, not a product
  | (?P<num>\d+(?:\.\d+)?(?:e[-+]?\d+)?(?![_\d]))      # 0.148, 1e-12, the 2 of 2c
  | (?P<word>[A-Za-z](?:'+(?:_[A-Za-z0-9]+)*|[A-Za-z0-9]*(?:_[A-Za-z0-9]+)*))  # theta1, e_theta, x'_dot
  | (?P<op>!=|<=|>=|==|[-+*/^=<>|,])
  | (?P<paren>[()\[\]])
  | (?P<space>[ \t]+)
  | (?P<other>.)
""", re.X | re.S)
_RELATION = {"=": "=", "==": "=", "!=": "\u2260", "<": "<", ">": ">", "<=": "\u2264", ">=": "\u2265"}
_RELATION_TEX = {"=": "=", "==": "=", "!=": r"\neq", "<": "<", ">": ">", "<=": r"\leq", ">=": r"\geq"}
_OPS_NEXT = set("=+-*/^<>") | {"!=", "<=", ">=", "=="}


# --- which words are mathematics ---------------------------------------------------------------
_G = "|".join(sorted(_GREEK, key=len, reverse=True))
_HEAD = re.compile(rf"(?:{_G}|[A-Za-z]|Im|Ta)\d*'*")
_NUMBERED = re.compile(rf"(?:{_G}|[A-Za-z]|Im)\d+[a-z]?'*")
_ACCENTED = re.compile(rf"(?:{_G}|[A-Z]\d*|[a-z])(?:bar|d?dot)")


def is_symbol_word(word: str) -> bool:
    """Whether ``word`` names a symbol on its own (not an English word or a code name): e_theta,
    theta1, tau_1r, T_alpha11, M1bar, qdot, Greek names; a single letter is decided by its neighbours."""
    if "_" in word:
        head, *rest = word.split("_")
        return bool(_HEAD.fullmatch(head)) and all(p and (len(p) <= 4 or re.match(_G, p) or p == "tilde")
                                                   for p in rest)
    return bool(word in _GREEK or _NUMBERED.fullmatch(word) or _ACCENTED.fullmatch(word))


def _single(word: str) -> bool:
    return len(word) == 1 and word.isalpha() or len(word) == 2 and word[1] == "'"


def spans(text: str) -> list[tuple[str, str]]:
    """``text`` as [(kind, piece)], kind 'text' or 'math', in order; the pieces add up to ``text``."""
    toks = [(m.lastgroup, m.group(0)) for m in _TOKEN.finditer(text)]
    n = len(toks)

    def neighbour(i: int, step: int) -> tuple[str, str]:
        j = i + step
        while 0 <= j < n and toks[j][0] == "space":
            j += step
        return toks[j] if 0 <= j < n else ("", "")

    math = [False] * n
    for i, (kind, tok) in enumerate(toks):
        if kind == "word":
            nxt, prv = neighbour(i, 1), neighbour(i, -1)
            if tok in FUNCTIONS:  # cos(x), cos^2(x), diag[...], and cos theta_d (applied to a symbol)
                math[i] = i + 1 < n and (toks[i + 1][1] in "([^" or toks[i + 1][0] == "space" and tok in _TRIG
                                         and nxt[0] == "word" and is_symbol_word(nxt[1]))
            elif is_symbol_word(tok):
                math[i] = True
            elif _single(tok):
                sentence = i + 1 < n and toks[i + 1][1] == "." and i + 2 < n and toks[i + 2][0] == "word"
                article = (tok in {"a", "A", "I"} or i > 0 and toks[i - 1][1].endswith("'")
                           or prv[1] in {"Appendix", "App"}  # Appendix B, App. C
                           or i > 1 and toks[i - 1][1] == "." and _single(toks[i - 2][1]))  # e.g.
                near_op = nxt[1] in _OPS_NEXT or prv[1] in _OPS_NEXT or (i + 1 < n and toks[i + 1][1] in "(^_")
                math[i] = near_op or not (sentence or article)
    out: list[tuple[str, str]] = []
    i = 0
    while i < n:
        if not math[i] and not (toks[i][0] in ("num", "paren") or toks[i][1] in ("-", "|")):
            out.append(("text", toks[i][1]))
            i += 1
            continue
        j, depth, end, has_math = i, 0, i, False  # grow a span from i
        while j < n:
            kind, tok = toks[j]
            if kind == "word" and not math[j] or kind in ("other", "dim", "tag", "unit", "ddt"):
                break
            if kind == "num" and j > i and toks[j - 1][0] == "space" and toks[j - 2][0] in ("word", "paren") \
                    and toks[j - 2][1] not in "([":
                break  # 'T + D 4.0e-11': a number after an operand starts the prose again
            if tok in "([":
                depth += 1
            elif tok in ")]":
                if depth == 0:
                    break
                depth -= 1
            elif tok == "," and depth == 0:
                break
            if kind != "space":
                has_math |= math[j]
                if depth == 0:
                    end = j + 1
            j += 1
        if not has_math or end == i:
            out.append(("text", toks[i][1]))
            i += 1
            continue
        while end > i and (toks[end - 1][0] == "space" or toks[end - 1][1] in ("-", "+", "=", "*", "/", "^")
                           or toks[end - 1][1] == "|" and sum(t[1] == "|" for t in toks[i:end]) % 2):
            end -= 1  # a trailing operator belongs to the prose (an odd | is not a bar pair)
        piece = "".join(t for _, t in toks[i:end])
        if end <= i or piece.count("|") % 2:
            out.append(("text", toks[i][1]))
            i += 1
            continue
        out.append(("math", piece))
        i = end
    return _merge(out)


def _merge(pieces: list[tuple[str, str]]) -> list[tuple[str, str]]:
    out: list[tuple[str, str]] = []
    for kind, piece in pieces:
        if out and out[-1][0] == kind == "text":
            out[-1] = (kind, out[-1][1] + piece)
        else:
            out.append((kind, piece))
    return out


# --- one math span -------------------------------------------------------------------------------
_TRIG = {"sin", "cos", "tan"}
_SYMPY_FUNCTIONS = {"sin": sp.sin, "cos": sp.cos, "tan": sp.tan, "sqrt": sp.sqrt, "exp": sp.exp,
                    "atan2": sp.atan2, "Abs": sp.Abs}
#: Bases of the names of vectors (with the matrices, their products keep their order).
_VECTORS = {"q", "eta", "tau", "sigma", "lambda"}


def _locals(names: set[str], calls: set[str]) -> dict[str, object]:
    """What each name of a span means to SymPy's parser: a symbol (non-commutative for a matrix
    or a vector: an upper-case name but I_m1, I_m2 and T), an applied function, or pi."""
    out: dict[str, object] = dict(_SYMPY_FUNCTIONS)
    out |= {n: sp.Function(n) for n in (FUNCTIONS - set(_SYMPY_FUNCTIONS)) | calls}
    for name in names - set(out):
        base, _, sub = rm.parts(name)
        vector = base in _VECTORS and not any(c.isdigit() for c in sub)  # eta_c, not sigma_2 or tau_1r
        matrix = name[0].isupper() and name not in {"Im1", "Im2", "T"} or vector
        out[name] = sp.Symbol(name, commutative=not matrix)
    out["pi"] = sp.pi
    return out


@lru_cache(maxsize=4096)
def _parse_side(side: str):
    """One side of a relation as an unevaluated SymPy expression, or None."""
    text = re.sub(r"\|([^|]+)\|", r"Abs(\1)", side.strip())
    text = re.sub(r"\b(diag)\[([^\]]*)\]", r"\1(\2)", text)
    text = _power_of_function(text)
    if not text or "[" in text:  # M[2,2]: an index, typeset token by token
        return None
    text = re.sub(r"([A-Za-z])'", r"\1prime", text)  # x' -> xprime (typeset x')
    calls = set(re.findall(r"(?<![\w^])([A-Za-z][A-Za-z0-9_]*)\(", text)) - FUNCTIONS - set(_SYMPY_FUNCTIONS)
    names = set(re.findall(r"[A-Za-z][A-Za-z0-9]*(?:_[A-Za-z0-9]+)*", text)) - calls
    loc = _locals(names, calls)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            with sp.evaluate(False):
                expr = parse_expr(text, local_dict=loc, transformations=standard_transformations
                                  + (implicit_multiplication, implicit_application, convert_xor), evaluate=False)
            return _tidy(expr) if isinstance(expr, sp.Expr) and not expr.has(sp.Tuple) else None
    except Exception:  # noqa: BLE001 - SymPy's parser raises many kinds; the fallback typesets tokens
        return None


def _power_of_function(text: str) -> str:
    """cos^2(x) as cos(x)^2, which SymPy parses."""
    while m := re.search(r"\b(sin|cos|tan)\^(\d+)\(", text):
        depth, k = 1, m.end()
        while k < len(text) and depth:
            depth += {"(": 1, ")": -1}.get(text[k], 0)
            k += 1
        if depth:
            return text
        text = text[:m.start()] + m.group(1) + text[m.end() - 1:k] + "^" + m.group(2) + text[k:]
    return text


def _tidy(expr):
    """An unevaluated parse with its products evaluated (-d/b2, not (-1) d/b2) where no sum is a
    factor (which evaluation would expand); sums stay in the printed order."""
    if not expr.args or isinstance(expr, sp.Symbol | sp.Number):
        return expr
    args = [_tidy(a) for a in expr.args]
    if isinstance(expr, sp.Mul) and not any(isinstance(a, sp.Add) for a in args):
        if any(a.is_commutative is False for a in args):  # T_e e_tilde: a matrix keeps its place
            return sp.Mul(*args, evaluate=False)
        return sp.Mul(*args)
    if isinstance(expr, sp.Add):
        return sp.Add(*args, evaluate=False)
    with sp.evaluate(False):
        return expr.func(*args)


def _sides(span: str) -> list[str]:
    """``span`` split at its relations (outside brackets): [side, rel, side, rel, ...]."""
    out, depth, cur = [], 0, []
    for m in _TOKEN.finditer(span):
        tok = m.group(0)
        depth += tok in "([" and 1 or tok in ")]" and -1 or 0
        if depth == 0 and tok in _RELATION:
            out += ["".join(cur), tok]
            cur = []
        else:
            cur.append(tok)
    return out + ["".join(cur)]


def _tokens_mathml(side: str) -> str:
    """A side SymPy cannot parse, token by token (symbols in the paper's notation)."""
    out = []
    for m in _TOKEN.finditer(side):
        kind, tok = m.lastgroup, m.group(0)
        if kind == "space":
            continue
        if kind == "word":
            out.append(rm.symbol_mathml(tok) if tok not in FUNCTIONS else f"<mi>{tok}</mi>")
        elif kind == "num":
            out.append(f"<mn>{html.escape(tok)}</mn>")
        else:
            out.append(f"<mo>{html.escape({'-': MINUS, '*': chr(0xB7)}.get(tok, tok))}</mo>")
    return "<mrow>" + "".join(out) + "</mrow>"


def _tokens_latex(side: str) -> str:
    out = []
    for m in _TOKEN.finditer(side):
        kind, tok = m.lastgroup, m.group(0)
        if kind == "word":
            out.append(rm.latex(sp.Symbol(tok)) if tok not in FUNCTIONS else
                       "\\" + tok if tok in _TRIG else rf"\operatorname{{{tok}}}")
        elif kind != "space":
            out.append({"*": r"\cdot", "|": r"\vert", "[": r"\lbrack", "]": r"\rbrack"}.get(tok, tok))
    return " ".join(out)


def _side_mathml(side: str) -> str:
    expr = _parse_side(side)
    return rm.mathml_body(expr, order="none") if expr is not None else _tokens_mathml(side)


def _side_latex(side: str) -> str:
    expr = _parse_side(side)
    return rm.latex(expr, order="none") if expr is not None else _tokens_latex(side)


def math_mathml(span: str) -> str:
    """An inline ``<math>`` of one math span (relations joined, each side typeset)."""
    parts = _sides(span)
    body = "".join(_side_mathml(p) if k % 2 == 0 else f"<mo>{html.escape(_RELATION[p])}</mo>"
                   for k, p in enumerate(parts) if k % 2 or p.strip())
    return f'<math xmlns="http://www.w3.org/1998/Math/MathML"><mrow>{body}</mrow></math>'


def math_latex(span: str) -> str:
    """The LaTeX of one math span."""
    parts = _sides(span)
    return " ".join(_side_latex(p) if k % 2 == 0 else _RELATION_TEX[p] for k, p in enumerate(parts)
                    if k % 2 or p.strip())


# --- prose ------------------------------------------------------------------------------------------
_PATH = re.compile(r"(?<![\w.])/(?:[\w.+-]+/)+[\w.+-]*")
_ROOTS = ("generated/", "derivation/", "src/", "docs/", "scenarios/", "tests/", "runs/")


def no_paths(text: str) -> str:
    """Absolute paths written relative to the project (``.../generated/friction`` ->
    ``generated/friction``), or by their last two parts: no page names the machine it was made on."""
    def rel(m: re.Match) -> str:
        path = m.group(0)
        for root in _ROOTS:
            k = path.rfind("/" + root)
            if k >= 0:
                return path[k + 1:]
        return "/".join(Path(path).parts[-2:])
    return _PATH.sub(rel, text)


def _prose(text: str) -> str:
    """Prose with true minus signs (-66.2 deg) and en dashes in ranges ((3)-(6), 2.1-2.2)."""
    text = re.sub(r"(?<=[\d)])-(?=[(\d])", EN_DASH, text)
    text = re.sub(r"(?<![\w)])-(?=\d)|(?<=\de)-(?=\d)", MINUS, text)
    text = re.sub(r"(?<= )-(?= )", MINUS, text)
    text = text.replace("<=", "\u2264").replace(">=", "\u2265").replace("!=", "\u2260")
    return re.sub(r"(?<=\d)x(?=\d)", TIMES, text)


def _prose_html(text: str) -> str:
    out, last = [], 0
    for m in _TOKEN.finditer(text):
        if m.lastgroup == "unit":
            out += [html.escape(_prose(text[last:m.start()]), quote=False), unit_html(m.group(0))]
            last = m.end()
    return "".join(out) + html.escape(_prose(text[last:]), quote=False)


def _prose_md(text: str, escape: Callable[[str], str]) -> str:
    out, last = [], 0
    for m in _TOKEN.finditer(text):
        if m.lastgroup == "unit":
            out += [escape(_prose(text[last:m.start()])), unit_latex(m.group(0))]
            last = m.end()
    return "".join(out) + escape(_prose(text[last:]))


def to_html(text: str) -> str:
    """``text`` as HTML: prose escaped (units typeset), its math as inline MathML."""
    return "".join(_prose_html(p) if k == "text" else math_mathml(p) for k, p in spans(no_paths(str(text))))


def to_markdown(text: str, escape: Callable[[str], str]) -> str:
    """``text`` as Markdown: prose through ``escape``, its math as ``$...$`` (LaTeX)."""
    out = []
    for kind, piece in spans(no_paths(str(text))):
        if kind == "text":
            out.append(_prose_md(piece, escape))
        else:
            lead = " " * (len(piece) - len(piece.lstrip()))
            out.append(f"{lead}${math_latex(piece.strip())}$")
    return "".join(out)


# --- units ------------------------------------------------------------------------------------------
def unit_html(unit: str) -> str:
    """A unit (``kg m^2``, ``N m s/rad``) in upright letters with superscripts: kg m², N m s/rad."""
    out = html.escape(unit.strip())
    out = re.sub(r"\^(-?\d+)", lambda m: f"<sup>{m.group(1).replace('-', MINUS)}</sup>", out)
    out = re.sub(r"\*\*(-?\d+)", lambda m: f"<sup>{m.group(1).replace('-', MINUS)}</sup>", out)
    return out.replace("*", "\u2009").replace(" ", "\u2009")


def unit_latex(unit: str) -> str:
    """A unit as LaTeX (``\\mathrm{kg\\,m^{2}}``)."""
    body = re.sub(r"(?:\^|\*\*)(-?\d+)", r"^{\1}", unit.strip()).replace("*", " ")
    return "" if not body else r"$\mathrm{" + body.replace(" ", r"\,") + "}$"
