"""The closed-loop step for W runs at once: C emitted from the step's CasADi instruction list.

The scalar loop (:mod:`.compiled`) compiles CasADi's own C code of the step.  The lane loop
evaluates the same instruction list with every work variable a vector of W doubles (GCC's
``vector_size`` extension), one lane per run, in structure-of-arrays layout: nonzero ``i`` of
an input or output, lane ``l``, at ``base[i * W + l]``.  Branches of the step (the switching
rule, the allocation's cases) are already arithmetic in the instruction list
(``OP_IF_ELSE_ZERO``), so they become masks; the stops are per-lane state in ``lanes.c``.

Bit-identity with the scalar loop: +, -, *, / and the comparisons are the same IEEE operations
in a vector; contraction into FMA is switched off (``-ffp-contract=off``); every other call
(sin, cos, atan2, sqrt, fmin, ...) is, with ``math="exact"``, the scalar libm call per lane,
so each lane's numbers equal the scalar loop's bit for bit; the sin and cos of one value are
one ``sincos`` call, as GCC makes them in the scalar loop.  ``math="vector"`` calls glibc's
libmvec for sin and cos instead (a few ulp apart from libm; docs/choices.md states the bound
measured on the paper's runs).

An instruction the registries below do not know raises :class:`LaneUnsupported`: the caller
then runs the scalar loop (nothing is approximated).
"""

from __future__ import annotations

import math

import casadi as ca

#: Names of CasADi's operation codes (ca.OP_ADD -> "OP_ADD"), for messages.
OP_NAMES = {getattr(ca, n): n for n in dir(ca) if n.startswith("OP_")}


class LaneUnsupported(Exception):
    """The step holds an instruction the lane emitter cannot reproduce exactly (e.g. OP_CALL of
    an MX step): the scalar loop runs it instead."""


def _mask(cond: str) -> str:
    """A comparison of vectors (lanes -1 / 0) as doubles 1.0 / 0.0, like C's (a < b) in a double."""
    return f"__builtin_convertvector(-({cond}), vd)"


#: Operations that are plain vector arithmetic: the same IEEE operation in every lane as the
#: scalar C that CasADi prints for them (casadi_sq(x) = x*x, (2.*x), (1./x), (!x), (a&&b), ...).
VECTOR_OPS = {
    ca.OP_ADD: lambda a, b: f"{a}+{b}",
    ca.OP_SUB: lambda a, b: f"{a}-{b}",
    ca.OP_MUL: lambda a, b: f"{a}*{b}",
    ca.OP_DIV: lambda a, b: f"{a}/{b}",
    ca.OP_NEG: lambda a: f"-{a}",
    ca.OP_TWICE: lambda a: f"2.0*{a}",
    ca.OP_SQ: lambda a: f"{a}*{a}",
    ca.OP_INV: lambda a: f"1.0/{a}",
    ca.OP_LT: lambda a, b: _mask(f"{a}<{b}"),
    ca.OP_LE: lambda a, b: _mask(f"{a}<={b}"),
    ca.OP_EQ: lambda a, b: _mask(f"{a}=={b}"),
    ca.OP_NE: lambda a, b: _mask(f"{a}!={b}"),
    ca.OP_NOT: lambda a: _mask(f"{a}==0.0"),
    ca.OP_AND: lambda a, b: _mask(f"({a}!=0.0)&({b}!=0.0)"),
    ca.OP_OR: lambda a, b: _mask(f"({a}!=0.0)|({b}!=0.0)"),
    # (c ? x : 0): NaN is true in C, and so is NaN != 0
    ca.OP_IF_ELSE_ZERO: lambda c, x: f"(vd)((vl){x}&({c}!=0.0))",
    ca.OP_FABS: lambda a: f"(vd)((vl){a}&LF_ABS_MASK)",
}

#: Operations evaluated lane by lane with the scalar C function that CasADi's code calls.
SCALAR_CALLS = {
    ca.OP_SIN: "sin", ca.OP_COS: "cos", ca.OP_TAN: "tan", ca.OP_ASIN: "asin", ca.OP_ACOS: "acos",
    ca.OP_ATAN: "atan", ca.OP_SINH: "sinh", ca.OP_COSH: "cosh", ca.OP_TANH: "tanh", ca.OP_EXP: "exp",
    ca.OP_LOG: "log", ca.OP_SQRT: "sqrt", ca.OP_FLOOR: "floor", ca.OP_CEIL: "ceil", ca.OP_ERF: "erf",
    ca.OP_SIGN: "lf_sign", ca.OP_ATAN2: "atan2", ca.OP_FMIN: "fmin", ca.OP_FMAX: "fmax", ca.OP_POW: "pow",
    ca.OP_CONSTPOW: "pow", ca.OP_FMOD: "fmod",
}

#: glibc libmvec variants (x86-64 vector ABI: b = SSE, d = AVX2, e = AVX-512) used by math="vector".
VECTOR_LIBM = {ca.OP_SIN: "sin", ca.OP_COS: "cos"}
_ABI_LETTER = {2: "b", 4: "d", 8: "e"}


def _constant(v: float) -> str:
    if math.isnan(v):
        return "__builtin_nan(\"\")"
    if math.isinf(v):
        return "__builtin_inf()" if v > 0 else "(-__builtin_inf())"
    return float(v).hex()


def _call(name: str, args: list[str], width: int, math_mode: str, op: int) -> str:
    if math_mode == "vector" and op in VECTOR_LIBM and width in _ABI_LETTER:
        return f"_ZGV{_ABI_LETTER[width]}N{width}v_{VECTOR_LIBM[op]}({args[0]})"
    return f"LF_MAP{len(args)}({name}, {', '.join(args)})"


def vector_libm_symbols(step: ca.Function, width: int) -> list[str]:
    """The libmvec functions math="vector" calls for ``step`` at ``width`` lanes."""
    ops = {step.instruction_id(k) for k in range(step.n_instructions())}
    letter = _ABI_LETTER.get(width)
    return [f"_ZGV{letter}N{width}v_{VECTOR_LIBM[op]}" for op in sorted(ops & set(VECTOR_LIBM))] if letter else []


def sincos_pairs(step: ca.Function) -> dict[int, tuple[bool, tuple[int, int]]]:
    """The sin and cos instructions of one value (a work variable between two writes), to be
    computed by one ``sincos`` as GCC does in the scalar loop (-fno-math-errno): instruction
    -> (whether it comes first, (the sin's index, the cos's index))."""
    version: dict[int, int] = {}
    seen: dict[tuple, dict[int, int]] = {}  # (work variable, version) -> {op: instruction}
    for k in range(step.n_instructions()):
        op, ins, outs = step.instruction_id(k), step.instruction_input(k), step.instruction_output(k)
        if op in (ca.OP_SIN, ca.OP_COS):
            seen.setdefault((ins[0], version.get(ins[0], 0)), {}).setdefault(op, k)
        if op != ca.OP_OUTPUT:
            for o in outs:
                version[o] = version.get(o, 0) + 1
    out = {}
    for ks in seen.values():
        if ca.OP_SIN in ks and ca.OP_COS in ks:
            s_at, c_at = ks[ca.OP_SIN], ks[ca.OP_COS]
            out[s_at] = (s_at < c_at, (s_at, c_at))
            out[c_at] = (c_at < s_at, (s_at, c_at))
    return out


def emit_lane_step(step: ca.Function, width: int, math_mode: str = "exact") -> str:
    """C source of ``static inline void lf_lane_step(arg, res)`` for ``width`` lanes.

    ``arg`` = {X, P, t, U}, ``res`` = {X_next, log, flags}, each in lane layout (nonzero i,
    lane l at [i * width + l]); ``step`` is the SX function of
    :func:`~linkedftc.loop.closed_loop.build_step`.
    """
    if not step.is_a("SXFunction"):
        raise LaneUnsupported(f"the step is a {step.class_name()}, not an SX function")
    n_w = step.sz_w()
    body = []
    fused = {} if math_mode == "vector" else sincos_pairs(step)
    for k in range(step.n_instructions()):
        op, ins, outs = step.instruction_id(k), step.instruction_input(k), step.instruction_output(k)
        if k in fused:
            first, (s_at, c_at) = fused[k]
            if first:
                body.append(f"vd s{s_at}, c{s_at}; LF_SINCOS(w{ins[0]}, s{s_at}, c{s_at});")
            body.append(f"w{outs[0]}={'s' if op == ca.OP_SIN else 'c'}{s_at};")
        elif op == ca.OP_INPUT:
            body.append(f"w{outs[0]}=LF_LOAD(arg[{ins[0]}]+{ins[1] * width});")
        elif op == ca.OP_OUTPUT:
            body.append(f"LF_STORE(res[{outs[0]}]+{outs[1] * width}, w{ins[0]});")
        elif op == ca.OP_CONST:
            body.append(f"w{outs[0]}=LF_ZERO+{_constant(step.instruction_constant(k))};")
        elif op in VECTOR_OPS:
            body.append(f"w{outs[0]}={VECTOR_OPS[op](*(f'w{i}' for i in ins))};")  # type: ignore[operator]
        elif op in SCALAR_CALLS:
            args = [f"w{i}" for i in ins]
            if op == ca.OP_CONSTPOW or op == ca.OP_POW:
                args = args[:2]
            body.append(f"w{outs[0]}={_call(SCALAR_CALLS[op], args, width, math_mode, op)};")
        else:
            raise LaneUnsupported(f"instruction {OP_NAMES.get(op, op)} of the step has no lane form")
    decl = "  vd " + ", ".join(f"w{i}" for i in range(n_w)) + ";\n" if n_w else ""
    libmvec = "".join(f"vd {s}(vd);\n" for s in vector_libm_symbols(step, width)) if math_mode == "vector" else ""
    return (f"#define LF_W {width}\n" + LANE_PRELUDE + libmvec +
            "static inline void lf_lane_step(const double* restrict const* arg, double* restrict const* res) {\n"
            + decl + "\n".join("  " + line for line in body) + "\n}\n")


#: Types and helpers of the emitted step (LF_W is defined before it).
LANE_PRELUDE = r"""
#define _GNU_SOURCE
#include <math.h>
#include <string.h>
typedef double vd __attribute__((vector_size(8 * LF_W)));
typedef long long vl __attribute__((vector_size(8 * LF_W)));
#define LF_ZERO ((vd){0})
#define LF_ABS_MASK ((vl){0} + 0x7fffffffffffffffLL)
static inline vd LF_LOAD(const double* p) { vd v; memcpy(&v, p, sizeof v); return v; }
static inline void LF_STORE(double* p, vd v) { memcpy(p, &v, sizeof v); }
static inline double lf_sign(double x) { return x<0 ? -1 : x>0 ? 1 : x; }
#define LF_MAP1(f, a) ({ vd r_; for (int l_ = 0; l_ < LF_W; ++l_) r_[l_] = f((a)[l_]); r_; })
#define LF_SINCOS(a, s, c) do { for (int l_ = 0; l_ < LF_W; ++l_) { double s_, c_; sincos((a)[l_], &s_, &c_); \
  (s)[l_] = s_; (c)[l_] = c_; } } while (0)
#define LF_MAP2(f, a, b) ({ vd r_; for (int l_ = 0; l_ < LF_W; ++l_) r_[l_] = f((a)[l_], (b)[l_]); r_; })
"""
