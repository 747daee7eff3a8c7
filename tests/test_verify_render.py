"""The verification, rendered: `linkedftc verify --html FILE` / `--markdown FILE`."""

from __future__ import annotations

import dataclasses
import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from html.parser import HTMLParser
from pathlib import Path

import pytest
import sympy as sp

from linkedftc.cli import main

MATHML = "{http://www.w3.org/1998/Math/MathML}math"
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def sections(paper_sections):
    return paper_sections


@pytest.fixture(scope="module")
def records(sections):
    return [r for _, recs in sections for r in recs]


@pytest.fixture(scope="module")
def render():
    from linkedftc.derivation.rendering import verification as verify_render

    return verify_render


@pytest.fixture(scope="module")
def paper_html(sections, render):
    from linkedftc.derivation.rendering import document as render_doc

    return render_doc.to_html(render.paper_report(sections))


class _Balanced(HTMLParser):
    """Every element closed, in order (html.parser, the way a browser's tokenizer sees it)."""

    VOID = {"meta", "br", "hr", "img", "link", "input"}

    def __init__(self):
        super().__init__()
        self.stack: list[str] = []

    def handle_starttag(self, tag, attrs):
        if tag not in self.VOID:
            self.stack.append(tag)

    def handle_startendtag(self, tag, attrs):  # <meta ... />: opens and closes itself
        pass

    def handle_endtag(self, tag):
        assert self.stack and self.stack[-1] == tag, f"</{tag}> closes <{self.stack[-1:]}>"
        self.stack.pop()


def _plain(text: str) -> str:
    """The visible text of ``text`` as the pages typeset it (derivation.rendering.prose)."""
    from linkedftc.derivation.rendering import prose as rt

    return "".join(ET.fromstring(f"<div>{rt.to_html(text)}</div>").itertext())


def _articles(html: str) -> dict[str, ET.Element]:
    root = ET.fromstring(html)
    return {a.get("id"): a for a in root.iter("article")}


def test_paper_report_well_formed_and_self_contained(paper_html):
    root = ET.fromstring(paper_html)  # well-formed XML, HTML entities included
    assert root.tag == "html" and root.find("head/style") is not None
    parser = _Balanced()
    parser.feed(paper_html)
    parser.close()
    assert parser.stack == []
    for offline in ("<script", "http://", "https://", "<link", "src="):
        assert offline not in paper_html.replace('xmlns="http://www.w3.org/1998/Math/MathML"', "")


def test_one_entry_per_record_with_both_forms_typeset(paper_html, records):
    arts = _articles(paper_html)
    assert list(arts) == [r.id for r in records]
    compared = [r for r in records if r.printed is not None and r.derived is not None]
    # every comparison of c.match / c.erratum (their detail says which way it went) carries both
    assert {r.id for r in records if r.detail.startswith(("printed = derived", "printed != derived"))} \
        <= {r.id for r in compared}
    for r in records:
        a = arts[r.id]
        assert r.status in a.get("class").split()
        maths = a.findall(f".//{MATHML}")
        if r in compared:
            labels = [th.text for th in a.iter("th")]
            assert "printed (as transcribed)" in labels and any(t.startswith("derived") for t in labels)
            notes = "".join(a.itertext())
            assert len(maths) >= 2 or "not typeset" in notes, r.id
        assert _plain(r.detail.split(". ")[0])[:40] in "".join(a.itertext())


def test_printed_form_is_the_transcription(records):
    """The printed form is in the paper's symbols (e_x, z_i, alpha_i), not the substituted one."""
    from linkedftc.derivation.checks.paper import equations as P

    by = {r.id: r for r in records}
    assert by["eq28"].printed == P.EQ28
    assert by["eq35-alpha1"].printed == P.EQ35_ALPHA1
    assert by["eq55"].printed == P.EQ55
    assert by["eq16-B"].printed[0, 0] == P.EQ16_B_LEGIBLE[(0, 0)]


def test_errata_carry_what_is_consistent_and_why(paper_html, records, render):
    arts = _articles(paper_html)
    errata = [r for r in records if r.status == "erratum"]
    assert len(errata) == 7
    for r in errata:
        text = " ".join("".join(arts[r.id].itertext()).split())
        what, consistent, evidence = render.erratum_parts(r.detail)
        assert consistent and "Consistent instead:" in text, r.id
        assert " ".join(_plain(consistent).split())[:60] in text
        assert all(e.endswith("[yes]") for e in evidence)
        assert all(" ".join(_plain(e).split()) in text for e in evidence)
    a = arts["eq35-alpha1"]
    assert "derived = the consistent form" in [th.text for th in a.iter("th")]
    assert len(arts["appA-A4-ey-2"].findall(f"table/tr/td//{MATHML}")) == 3  # printed, derived, corrected line


def test_markdown_has_latex_blocks(sections, render, records):
    from linkedftc.derivation.rendering import document as render_doc
    from linkedftc.derivation.rendering import formulas as rm

    md = render_doc.to_markdown(render.paper_report(sections))
    forms = [e for r in records for e in (r.printed, r.derived, r.consistent if r.consistent is not r.derived
                                          else None) if e is not None]
    blocks = sum(1 for e in forms if not rm.too_big(e) and not rm.is_listed(e))
    broken = sum(1 for e in forms if rm.is_listed(e) for _, v in rm.entries(e)[0]
                 if not rm.too_big(v) and len(rm.latex_lines(v)) > 1)  # a long entry: a block of its own
    assert md.count("\n$$\n") == 2 * (blocks + broken) and blocks > len(records)
    assert r"\cos{\left(e_{\theta} \right)}" in md  # (35) as printed, in the paper's symbols
    for r in records:
        assert f'<a id="{r.id}"></a>' in md
    tail = md.split('<a id="eq35-alpha1"></a>')[1].split("<a id=")[0]
    assert "**Consistent instead:**" in tail and "\\[yes\\]" in tail


def test_record_json_and_equality_unchanged(records):
    r = records[0]
    assert set(r.as_dict()) == {"id", "equation", "status", "detail"}
    assert dataclasses.replace(r, printed=None, derived=None) == r  # the expressions do not compare


def test_symbols_in_the_papers_notation():
    from linkedftc.derivation.rendering import formulas as rm

    th2dot, e_th_dot, Im1 = sp.symbols("theta2dot e_theta_dot Im1")
    assert rm.latex(th2dot) == r"\dot{\theta}_{2}"
    assert rm.latex(e_th_dot) == r"\dot{e}_{\theta}"
    assert rm.latex(Im1) == "I_{m1}"
    el = ET.fromstring(rm.mathml(th2dot))
    sub = el[0]
    assert sub.tag.endswith("msub") and sub[0].tag.endswith("mover") and sub[0][0].text == "\u03b8"


def test_large_matrices_listed_and_huge_expressions_named():
    from linkedftc.derivation.rendering import document as render_doc
    from linkedftc.derivation.rendering import formulas as rm

    a = sp.symbols("a0:25")
    M = sp.Matrix(5, 5, lambda i, j: a[min(i, j) * 5 + max(i, j)] if abs(i - j) < 2 else 0)
    listed, note = rm.entries(M)
    assert rm.is_listed(M) and len(listed) == 9 and "symmetric" in note and "entries are 0" in note
    huge = sum(sp.sin(s) * sp.cos(t) for s in a for t in a)  # 2499 operations
    assert rm.too_big(a[0] + a[1]) == "" and "not typeset" in rm.too_big(huge)
    html = render_doc.to_html(render_doc.Doc("t", [], [render_doc.Section("s", "s", [
        render_doc.Item("m", "a matrix", "verified", [("M", M), ("big", huge)])])]))
    root = ET.fromstring(html)
    assert len(root.findall(f".//td/div/{MATHML}")) == 9 and "not typeset" in html


# --- the prose typeset (derivation.rendering.prose) ---------------------------------------------------
ASCII_MATH = ("theta", "sigma", "Bbar", "M1bar", "e_theta", "tau_", "eta_", "alpha", "_dot", "kg m^2", "^2")


def _visible(el: ET.Element) -> str:
    """The text of ``el`` a reader sees as prose: outside <code> and outside MathML."""
    skip = {"code", MATHML}
    out = [el.text or ""] if el.tag not in skip else []
    for child in el:
        if child.tag not in skip:
            out.append(_visible(child))
        out.append(child.tail or "")
    return "".join(out)


def test_titles_notes_and_conditions_typeset(paper_html):
    """No ASCII math left in the prose of the paper page: every title, erratum note and condition
    (Remark 1's rank(Bbar sigma), tan(theta1 - theta2) = -d/b2) is MathML, minus signs are U+2212."""
    root = ET.fromstring(paper_html)
    body = root.find("body")
    prose = _visible(body)
    leftover = [w for w in ASCII_MATH if w in prose]
    assert not leftover, leftover
    assert " - " not in prose and not re.search(r"(?<![\w-])-\d", prose)  # a minus is U+2212 in prose
    for mo in body.iter("{http://www.w3.org/1998/Math/MathML}mo"):
        assert mo.text != "-"
    arts = _articles(paper_html)
    assert arts["eq1"].find(f"h3/{MATHML}") is not None  # the title
    cross = arts["remark1-cross-pairs"]
    notes = [p for p in cross.iter("p")][:2]  # what differs, what is consistent instead
    assert len(notes) == 2 and all(p.find(MATHML) is not None for p in notes), "erratum notes typeset"
    text = "".join(cross.itertext())
    assert "tan(\u03b81\u2212\u03b82)=\u2212d" in text.replace(" ", "")  # tan(theta1 - theta2) = -d/b2
    assert "rank(B\u00af" in "".join(arts["remark1-fault-free"].itertext())  # B with its bar
    assert "\u2013" in "".join(root.find("body/nav").itertext())  # (1)\u2013(14): a range, an en dash


def test_spans_and_their_parse():
    from linkedftc.derivation.rendering import prose as rt

    assert rt.spans("(1) v2 = v1 cos(theta1 - theta2)") == [("text", "(1) "),
                                                           ("math", "v2 = v1 cos(theta1 - theta2)")]
    assert rt.spans("printed = derived, symbolically (is_zero of the difference)")[0][0] == "text"
    assert [p for k, p in rt.spans("a generic 2x4 M1bar^-1 Bbar sigma, e.g. A(q)") if k == "math"] == [
        "M1bar^-1 Bbar sigma", "A(q)"]  # an article and e.g. stay prose; a matrix name does not
    assert rt.math_latex("tan(theta1 - theta2) = -d/b2") == \
        r"\tan{\left(\theta_{1} - \theta_{2} \right)} = - \frac{d}{b_{2}}"
    assert rt.math_latex("eta_c = T_alpha^-1 (alpha_c - f_alpha)") == \
        r"\eta_{c} = T_{\alpha}^{-1} \left(\alpha_{c} - f_{\alpha}\right)"  # a matrix inverse, not 1/T
    assert rt.math_latex("v_d cos(e_theta) - v_d") == r"v_{d} \cos{\left(e_{\theta} \right)} - v_{d}"  # as printed
    assert rt.to_markdown("kg m^2 (a moment of inertia)", lambda t: t) == r"$\mathrm{kg\,m^{2}}$ (a moment of inertia)"
    assert rt.unit_html("N m s/rad") == "N\u2009m\u2009s/rad" and "<sup>2</sup>" in rt.unit_html("kg m^2")
    assert "\u2212" in rt.to_html("-66.2 deg") and "\u2013" in rt.to_html("(3)-(6)")


def test_no_machine_path_in_any_page(tmp_path):
    """A check's text may name a folder of this machine (verify_casadi: the generated files);
    the pages write it relative to the project."""
    from linkedftc.derivation.checks.records import Record
    from linkedftc.derivation.rendering import document as rd
    from linkedftc.derivation.rendering import prose as rt

    home = str(Path.home())
    for folder in (ROOT / "generated" / "friction", Path("/opt/elsewhere/cache/friction")):
        r = Record("casadi-functions", "the manifest lists every function", "verified",
                   f"25 functions in {folder}; emit writes 25")
        from linkedftc.derivation.rendering import verification as verify_render

        doc = rd.Doc("t", [f"made in {ROOT}"], [rd.Section("s", "s", verify_render.check_blocks([r]))])
        for page in (rd.to_html(doc), rd.to_markdown(doc)):
            assert str(ROOT) not in page and home + "/" not in page and "/opt/" not in page
    assert rt.no_paths(f"25 functions in {ROOT}/generated/friction;") == "25 functions in generated/friction;"


def test_repetitive_checks_are_one_table():
    from linkedftc.derivation.checks.records import Record
    from linkedftc.derivation.rendering import document as rd
    from linkedftc.derivation.rendering import verification as verify_render

    recs = [Record("kane", "Kane's method", "verified", "max rel. error 2.6e-15")]
    recs += [Record(f"casadi-{f}", f"{f}(q, p): generated CasADi = derived SymPy", st,
                    "max rel. error < 1e-12 at 64 random points (tolerance 1e-09)")
             for f, st in (("M", "verified"), ("E", "verified"), ("M1bar", "failed"), ("Bbar", "verified"))]
    blocks = verify_render.check_blocks(recs)
    assert [type(b).__name__ for b in blocks] == ["Item", "Table"]
    assert blocks[1].ids == [r.id for r in recs[1:]] and "4 checks" in blocks[1].caption
    doc = rd.Doc("t", [], [rd.Section("checks", "checks", blocks)])
    root = ET.fromstring(rd.to_html(doc))
    rows = {tr.get("id"): tr for tr in root.iter("tr") if tr.get("id")}
    assert list(rows) == [r.id for r in recs[1:]]
    assert rows["casadi-M1bar"].find(".//span[@class='status failed']") is not None
    assert rows["casadi-M1bar"].find(f".//{MATHML}") is not None  # M1bar(q, p), typeset
    assert "4 verified, 1 failed" in "".join(root.find("body/nav").itertext())  # the rows are counted


def test_long_expressions_broken_into_rows(records):
    """No typeset row wider than render_math.WIDTH (estimated) where the expression can be broken;
    the LaTeX of a broken one is an aligned block whose rows each balance their brackets."""
    from linkedftc.derivation.rendering import formulas as rm

    by = {r.id: r for r in records}
    long_one = by["eq48-model"].printed  # a sum of about 1400 em on one line
    lines = rm.mathml_lines(long_one)
    assert len(lines) > 5
    html = rm.mathml(long_one)
    assert html.count("<mtr>") == len(lines)
    tex = rm.latex_display(long_one)
    assert tex.startswith("\\begin{aligned}") and tex.count("\\\\\n") == len(lines) - 1
    for row in tex.split("\\\\\n"):
        assert row.count("\\left") == row.count("\\right"), row
    x = sp.symbols("x0:40")
    e = x[0] * sum(x[1:30]) - sp.cos(sum(x[3:35])) ** 2 / x[2]
    for row in rm.mathml_lines(e, limit=12):
        assert "<mrow>" in row or "<msub>" in row
    assert len(rm.mathml_lines(e, limit=12)) > 4 and len(rm.mathml_lines(x[0] + x[1])) == 1


# --- the model reports --------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["nominal", "friction"])
def test_model_report(name, derived, render):
    from linkedftc.derivation.checks.chain import verify as verify_generic
    from linkedftc.derivation.rendering import document as render_doc

    dv = derived(name)
    records = verify_generic.run_model_checks(dv, checks=["constraints", "redundancy"])
    doc = render.model_report(dv, records)
    root = ET.fromstring(render_doc.to_html(doc))
    arts = _articles(render_doc.to_html(doc))
    for key in ("M", "E", "B", "A", "S", "M1bar", "M2bar", "Ebar", "Bbar"):
        assert arts[key].findall(f".//{MATHML}"), key
    assert [r.id for r in records] == [k for k in arts if k in {r.id for r in records}]
    tables = list(root.iter("table"))
    red = [t for t in tables if "failure patterns" in "".join(t.find("caption").itertext() if
                                                             t.find("caption") is not None else "")]
    assert len(red) == 1 and len(red[0].findall("tbody/tr")) == 16
    singular = [tr.findall("td")[4] for tr in red[0].findall("tbody/tr")]
    assert sum(td.find(MATHML) is not None for td in singular) == 4  # the four cross pairs' singular sets
    assert all(tr.find(f"td/{MATHML}") is not None for tr in red[0].findall("tbody/tr"))  # sigma, typeset
    names = "".join(root.itertext())
    assert all(p.name in names for p in dv.model.declarations)
    if name == "friction":
        assert "c_{1}" in render_doc.to_markdown(doc)


@pytest.mark.slow
def test_model_report_chain4(derived, render):
    from linkedftc.derivation.checks.chain import verify as verify_generic
    from linkedftc.derivation.rendering import document as render_doc

    dv = derived("chain-4")
    records = verify_generic.run_model_checks(dv, checks=["constraints"])
    html = render_doc.to_html(render.model_report(dv, records))
    arts = _articles(html)
    assert "non-zero entries" in "".join(arts["M"].itertext())  # 6x6: listed entry by entry
    assert len(list(ET.fromstring(html).iter("tr"))) > 256


# --- the command ------------------------------------------------------------------------------------
@pytest.fixture
def fast_paper(monkeypatch, sections):
    """`linkedftc verify` on the sections computed once (no new derivation)."""
    from linkedftc.derivation.checks.paper import verify

    monkeypatch.setattr(verify, "run_sections", lambda dv=None: sections)


def _no_work(monkeypatch):
    from linkedftc.derivation.checks.paper import verify

    def refuse(*a, **k):
        raise AssertionError("a usage error must be found before any work")

    monkeypatch.setattr(verify, "run_sections", refuse)
    monkeypatch.setattr(verify, "run_verification", refuse)


@pytest.mark.parametrize("argv, says", [
    (["--html", "{tmp}/missing/out.html"], "does not exist"),
    (["--html", "{tmp}"], "is a folder"),
    (["--html", "{tmp}/exists.html"], "add --force"),
    (["--markdown", "{tmp}/exists.html"], "add --force"),
    (["--force"], "--force replaces"),
    (["--html", "{tmp}/a.out", "--markdown", "{tmp}/a.out"], "the same file"),
    (["--model", "no-such-model", "--html", "{tmp}/m.html"], "unknown model 'no-such-model'"),
])
def test_bad_input_is_one_line_exit_2(argv, says, tmp_path, monkeypatch, capsys):
    _no_work(monkeypatch)
    (tmp_path / "exists.html").write_text("keep")
    before = sorted(p.name for p in tmp_path.iterdir())
    code = main(["verify", *[a.format(tmp=tmp_path) for a in argv]])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and says in err, err
    assert "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert (tmp_path / "exists.html").read_text() == "keep"


def test_cli_writes_both_atomically(fast_paper, tmp_path, capsys, records):
    html, md = tmp_path / "v.html", tmp_path / "v.md"
    html.write_text("old")
    assert main(["verify", "--html", str(html), "--markdown", str(md), "--force"]) == 0
    out, err = capsys.readouterr()
    assert out.rstrip().splitlines()[-1].startswith(f"{len(records)} items:")  # the table as without --html
    assert f"wrote {html}" in err and f"wrote {md}" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.html", "v.md"]  # no temporary file left
    ET.fromstring(html.read_text(encoding="utf-8"))
    assert "$$" in md.read_text(encoding="utf-8")


def test_cli_json_stays_pure(fast_paper, tmp_path, capsys, records):
    import json

    assert main(["verify", "--json", "--markdown", str(tmp_path / "v.md")]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data == [r.as_dict() for r in records]


def test_cli_model_report(monkeypatch, derived, tmp_path, capsys):
    from linkedftc.derivation import derive
    from linkedftc.derivation.checks.chain import verify as verify_generic

    real = verify_generic.run_model_checks
    monkeypatch.setattr(derive, "derive", lambda name, check=True, log=None: derived(name))
    monkeypatch.setattr(verify_generic, "run_model_checks",
                        lambda dv, log=None: real(dv, checks=["constraints", "redundancy"]))
    out = tmp_path / "nominal.html"
    assert main(["verify", "--model", "nominal", "--html", str(out)]) == 0
    arts = _articles(out.read_text(encoding="utf-8"))
    assert {"M", "Bbar", "StAt", "redundancy"} <= set(arts)


@pytest.mark.slow
def test_cli_end_to_end(tmp_path):
    out = tmp_path / "verification.html"
    proc = subprocess.run([sys.executable, "-m", "linkedftc", "verify", "--html", str(out)], cwd=ROOT,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert len(_articles(out.read_text(encoding="utf-8"))) == int(proc.stdout.splitlines()[-1].split()[0])


# --- in a browser --------------------------------------------------------------------------------------
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def _ink_rows(html: str, path: Path) -> int:
    """Rows of the headless screenshot of ``html`` that hold any dark pixel."""
    from PIL import Image

    page = path.with_suffix(".html")
    page.write_text(html, encoding="utf-8")
    png = path.with_suffix(".png")
    subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                    "--window-size=900,700", f"--screenshot={png}", page.as_uri()],
                   capture_output=True, timeout=120, check=True)
    im = Image.open(png).convert("L")
    w, h = im.size
    px = im.load()
    return sum(any(px[x, y] < 128 for x in range(0, w, 2)) for y in range(h))


@pytest.mark.skipif(CHROMIUM is None, reason="needs a headless chromium")
def test_mathml_is_laid_out_in_chromium(tmp_path):
    """A fraction typeset as MathML stands taller than the product of the same letters: the
    browser lays the MathML out (as plain text both would be one line)."""
    from linkedftc.derivation.rendering import document as render_doc

    a, b = sp.symbols("alpha_e1 theta2dot")

    def page(expr):
        return render_doc.to_html(render_doc.Doc("t", [], [render_doc.Section("s", "s", [
            render_doc.Item("x", "x", "verified", [("form", expr)])])]))

    frac, prod = _ink_rows(page(a / b), tmp_path / "frac"), _ink_rows(page(a * b), tmp_path / "prod")
    assert prod > 0 and frac > prod + 8, (frac, prod)


ARTIFACTS = Path(os.environ.get("LINKEDFTC_TEST_ARTIFACTS", Path(__file__).parent / "artifacts"))
#: What overflows a page: the page itself, an element that has to scroll, or one past the right edge
#: whose parent is not (so that each overflow is named once).
OVERFLOW = """(() => {
  const W = document.documentElement.clientWidth, out = [];
  for (const e of document.querySelectorAll('body *')) {
    const r = e.getBoundingClientRect(), p = e.parentElement.getBoundingClientRect();
    const scrolls = e.scrollWidth > e.clientWidth + 1 && getComputedStyle(e).overflowX !== 'visible';
    if (scrolls || (r.right > W + 1 && p.right <= W + 1))
      out.push([e.tagName, (e.closest('article, tr[id]') || {}).id || '', Math.round(r.right), e.scrollWidth]);
  }
  return {width: W, page: document.documentElement.scrollWidth, wide: out,
          maths: document.querySelectorAll('math').length};
})()"""


def _look(monkeypatch, tmp_path, pages: dict[str, str]) -> dict[str, dict]:
    """Each page at 1400 px in headless Chromium: what overflows it; screenshots to ARTIFACTS."""
    import browser

    monkeypatch.setattr(browser, "PAGE_INFO", OVERFLOW)
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    out = {}
    with browser.Chromium(tmp_path / "profile") as b:
        for name, html in pages.items():
            path = tmp_path / f"{name}.html"
            path.write_text(html, encoding="utf-8")
            page = b.open(path, width=1400)
            (ARTIFACTS / f"{name}.png").write_bytes(page.screenshot)
            assert page.errors == [], page.errors
            out[name] = page.info
    return out


def _fits(info: dict) -> None:
    assert info["page"] <= info["width"] and info["wide"] == [], info["wide"][:10]


@pytest.mark.skipif(CHROMIUM is None, reason="needs a headless chromium")
def test_pages_fit_1400px_in_chromium(monkeypatch, tmp_path, paper_html, derived, render):
    """The paper page and the friction model's page at 1400 px: nothing wider than the page and
    nothing that has to scroll (long expressions broken into rows); screenshots in tests/artifacts/."""
    from linkedftc.derivation.checks.chain import verify as verify_generic
    from linkedftc.derivation.rendering import document as render_doc

    dv = derived("friction")  # the model's matrices; its slow checks in the slow test below
    friction = render_doc.to_html(render.model_report(dv, verify_generic.run_model_checks(
        dv, checks=["constraints", "redundancy"])))
    seen = _look(monkeypatch, tmp_path, {"verification-paper": paper_html, "verification-friction": friction})
    for info in seen.values():
        _fits(info)
    assert seen["verification-paper"]["maths"] > 500


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="needs a headless chromium")
@pytest.mark.parametrize("name", ["friction", "chain-3"])
def test_model_page_with_every_check_fits_1400px(name, monkeypatch, tmp_path, derived, render):
    """`verify --model friction` and `--model chain-3` pages (every check) at 1400 px, no machine
    path in them, the CasADi checks one table; screenshots in tests/artifacts/."""
    from linkedftc.derivation.checks.chain import verify as verify_generic
    from linkedftc.derivation.rendering import document as render_doc

    dv = derived(name)
    doc = render.model_report(dv, verify_generic.run_model_checks(dv))
    html, md = render_doc.to_html(doc), render_doc.to_markdown(doc)
    assert str(ROOT) not in html + md and str(Path.home()) + "/" not in html + md
    assert "casadi-M1bar" in html and '<article class="item verified" id="casadi-M1bar"' not in html
    _fits(_look(monkeypatch, tmp_path, {f"verification-{name}": html})[f"verification-{name}"])


def test_committed_page_is_current(sections, render):
    """docs/verification.md is what `linkedftc verify --markdown` writes for this derivation."""
    from linkedftc.derivation.rendering import document as render_doc

    page = ROOT / "docs" / "verification.md"
    assert page.read_text(encoding="utf-8") == render_doc.to_markdown(render.paper_report(sections)), (
        "docs/verification.md is stale; regenerate it with: "
        "linkedftc verify --markdown docs/verification.md --force")
