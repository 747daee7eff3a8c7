"""The verification, rendered (``linkedftc verify --html FILE`` / ``--markdown FILE``).

:func:`paper_report`: each printed equation of the paper (derivation.checks.paper.equations) against the
derivation, item by item and section by section, with both forms typeset, the status and,
for every erratum, what is consistent instead and the evidence.  :func:`model_report`: one
model's own derivation, M, E, B, A, S, the reduced dynamics (17)-(18) and the redundancy
table (21), typeset, with the model-independent checks (derivation.checks.chain.verify).
:func:`write` writes either as HTML or Markdown (derivation.rendering.document).
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

import sympy as sp

from ..checks.paper.verify import summary_line
from ..checks.records import STATUSES, Record
from ..derive import Derived
from . import document as rd

PRINTED, DERIVED, CONSISTENT = "printed (as transcribed)", "derived", "consistent form"
_CONSISTENT = re.compile(r"\s*Consistent form:\s*")
_EVIDENCE = re.compile(r"\.?\s*Evidence[^:]*:\s*")
_EV_ITEM = re.compile(r"(?<=\[yes\]);\s*|(?<=\[NO\]);\s*")


def erratum_parts(detail: str) -> tuple[str, str, list[str]]:
    """A non-verified detail as (what differs, the consistent form and why, evidence items)."""
    m = _CONSISTENT.search(detail)
    if not m:
        return detail, "", []
    what, rest = detail[:m.start()].strip(), detail[m.end():]
    e = _EVIDENCE.search(rest)
    if not e:
        return what, rest.strip(), []
    return what, rest[:e.start()].strip() + ".", [s.strip() for s in _EV_ITEM.split(rest[e.end():]) if s.strip()]


def record_item(r: Record, paper: bool = True) -> rd.Item:
    """One record: its typeset forms, its status and its detail (split for an erratum)."""
    forms = []
    if r.printed is not None:
        forms.append((PRINTED if paper else "checked", r.printed))
    if r.derived is not None:
        same = r.status == "erratum" and r.consistent is r.derived
        forms.append((f"{DERIVED} = the {CONSISTENT}" if same else DERIVED, r.derived))
    if r.consistent is not None and r.consistent is not r.derived:
        forms.append((CONSISTENT, r.consistent))
    item = rd.Item(r.id, r.equation, r.status, forms)
    if r.status == "verified":
        item.paras.append(("", r.detail))
        return item
    what, consistent, evidence = erratum_parts(r.detail)
    item.paras.append(("What differs:", what))
    if consistent:
        item.paras.append(("Consistent instead:", consistent))
    if evidence:
        item.paras.append(("Why (evidence from the rest of the paper and the derivation):", ""))
        item.bullets += evidence
    return item


def paper_report(sections: list[tuple[str, list[Record]]]) -> rd.Doc:
    """The paper check (derivation.checks.paper.verify.run_sections) as a document (the same for the same
    derivation: no time or path in it, so that a committed page changes only with the check)."""
    records = [r for _, recs in sections for r in recs]
    intro = [
        "Ma, Cocquempot, El Najjar and Jiang, Actuator failure compensation for two linked 2WD mobile "
        "robots based on multiple-model control, AMCS 27(4), 2017: each equation the paper prints, "
        "transcribed as SymPy in derivation/checks/paper/equations.py, against the derivation from first principles of "
        "the nominal model (derivation/, `linkedftc verify`).",
        f"{summary_line(records)}. verified: the printed item equals the derived one; erratum: "
        "the printed form is inconsistent with the rest of the paper, and the item says what is "
        "consistent instead and why; failed: the derivation disagrees and nothing in the paper explains it.",
        f"'{PRINTED}' is the item as derivation/checks/paper/equations.py writes it, in the paper's symbols (e_x, z_i, "
        "alpha_i ...; the comparison substitutes the derived expressions for them). Where an item is a "
        "relation between derived quantities, e.g. (40) or (43), the first form is the printed relation "
        "evaluated on the derived quantities. In B (16), '?' marks an entry the OCR garbles. "
        f"Typeset by SymPy {sp.__version__} (MathML in HTML, LaTeX in Markdown).",
    ]
    out = []
    for title, recs in sections:
        out.append(rd.Section(title, rd.anchor(title), [record_item(r) for r in recs]))
    return rd.Doc("The paper's printed equations against the derivation", intro, out, STATUSES)


# --- one model's derivation ----------------------------------------------------------------------
_MATRICES = (
    ("Lagrange's equations (15)-(16)", (
        ("M", "M(q), the inertia matrix"), ("E", "E(q, qdot), centrifugal and Coriolis forces"
                                                 " (with friction where the model has it)"),
        ("B", "B(q), the input matrix of the wheel torques tau"))),
    ("Constraints (12)-(14)", (
        ("A", "A(q), the no-slip constraints A(q) qdot = 0"),
        ("S", "S(q), the kinematics qdot = S(q) eta, with S^T A^T = 0"),
        ("Sdot", "Sdot, d/dt S along qdot = S eta"))),
    ("Reduced dynamics (17)-(18): M1bar eta_dot + M2bar eta + Ebar = Bbar tau", (
        ("M1bar", "M1bar = S^T M S"), ("M2bar", "M2bar = S^T M Sdot"), ("Ebar", "Ebar = S^T E"),
        ("Bbar", "Bbar = S^T B"))),
)


def _singular_set(text: str, model) -> object:
    """A closed-form singular set as typeset equations, else the text."""
    names = {s.name: s for s in (*model.q, *model.parameters)}
    try:
        eqs = [sp.Eq(*(sp.sympify(side, locals=names) for side in part.split("=")))
               for part in text.split(" or ")]
    except (sp.SympifyError, TypeError, ValueError, SyntaxError):
        return text
    return eqs[0] if len(eqs) == 1 else sp.Matrix(eqs)


def _redundancy_table(dv: Derived) -> rd.Table:
    rows = []
    for row in dv.redundancy:
        where = row.singular_set
        if row.compensable == "generic" and row.method == "closed form":
            where = _singular_set(where, dv.model)
        elif row.singular_points:
            where = (f"{row.total_points or len(row.singular_points)} singular point(s) found; e.g. relative "
                     f"angles {tuple(round(a, 4) for a in row.singular_points[0])} rad")
        rows.append([f"diag({', '.join(map(str, row.sigma))})", ", ".join(f"tau_{w}" for w in row.failed) or "none",
                     str(row.generic_rank), row.compensable, "-" if isinstance(where, str) and not where else where,
                     row.method])
    return rd.Table(["sigma", "failed", "generic rank of Bbar sigma", "compensable", "singular set", "method"],
                    rows, f"All {len(rows)} failure patterns sigma = diag(s_1r, s_1l, ...): (21) needs rank 2")


GROUP = 4  # this many consecutive checks of one kind and no typeset form are one table


def _kind(r: Record) -> str:
    """What a check says after its subject ('M1bar(q, p): generated CasADi = derived SymPy' ->
    'generated CasADi = derived SymPy'), '' when it has a typeset form or no subject."""
    if r.printed is not None or r.derived is not None or ": " not in r.equation:
        return ""
    return r.equation.split(": ", 1)[1]


def check_blocks(records: list[Record]) -> list:
    """The checks as cards, except that a run of at least :data:`GROUP` checks of one kind (the
    generated functions against SymPy) is one table, a row per check, anchored by its id."""
    out, k = [], 0
    while k < len(records):
        kind, j = _kind(records[k]), k + 1
        while kind and j < len(records) and _kind(records[j]) == kind:
            j += 1
        if kind and j - k >= GROUP:
            run = records[k:j]
            rows = [[rd.Code(r.id), r.equation.split(": ", 1)[0], rd.Status(r.status), r.detail] for r in run]
            out.append(rd.Table(["check", "subject", "status", "detail"], rows,
                                f"{kind}: {len(run)} checks, {summary_line(run).split(': ', 1)[1]}",
                                [r.id for r in run]))
            k = j
        else:
            out.append(record_item(records[k], paper=False))
            k += 1
    return out


def model_report(dv: Derived, records: list[Record]) -> rd.Doc:
    """A model's derivation and its model-independent checks as a document."""
    model = dv.model
    intro = [f"Model '{model.name}': {model.description}",
             f"{model.n_robots} robot(s); q = {list(model.q)}, eta = {list(model.eta)}, "
             f"tau = {list(model.tau)}. {summary_line(records)} of the model-independent checks.",
             f"Derived from the model description (derivation/description/model.py) by derivation/derive.py; "
             f"typeset by SymPy {sp.__version__} (MathML in HTML, LaTeX in Markdown). A matrix of more than 16 entries "
             "is listed entry by entry (non-zero entries only; one triangle of a symmetric one)."]
    params = rd.Table(["symbol", "name", "unit", "default", "bound", "meaning"],
                      [[p.symbol, rd.Code(p.name), rd.Unit(p.unit), f"{p.default:g}", p.bound, p.description]
                       for p in model.declarations], "Parameters (derivation/description/model.py)")
    sections = [rd.Section("Coordinates and parameters", "parameters", [params])]
    for title, keys in _MATRICES:
        items = [rd.Item(k, what, "", [(k, dv[k])]) for k, what in keys if k in dv.exprs]
        sections.append(rd.Section(title, rd.anchor(title), items))
    sections.append(rd.Section("Actuation redundancy (21)", "redundancy", [_redundancy_table(dv)]))
    sections.append(rd.Section("Model-independent checks (linkedftc verify --model)", "checks",
                               check_blocks(records)))
    return rd.Doc(f"The derivation of model '{model.name}'", intro, sections, STATUSES)


# --- output ---------------------------------------------------------------------------------------
FORMATS = {"html": rd.to_html, "markdown": rd.to_markdown}


def write(doc: rd.Doc, path: Path, fmt: str, force: bool = False) -> Path:
    """Write ``doc`` to ``path`` atomically (a temporary file in the same folder, then renamed);
    an existing ``path`` is replaced only with ``force``."""
    text = FORMATS[fmt](doc)
    path = Path(path)
    if path.exists() and not force:
        raise FileExistsError(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # as an ordinary file (mkstemp makes it private)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
