"""Derivation reports: up to date, byte-identical across runs, and the Document writer."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from symform.errors import SymformError
from symform.report.derivations import derivation_scripts, derivations_dir, run_derivations
from symform.report.document import Document, format_number, latex
from symform.report.provenance import normalise

COMMITTED = Path(__file__).resolve().parents[2] / "reports" / "derivations"
MINE = ("kinematics", "rigid_body_6dof", "separation_vector", "formation_error", "path_following",
        "path_following_3d")


@pytest.fixture(scope="module")
def generated(derivation_build) -> list[Path]:
    """The derivations of the session's one `symform derive` (tests/conftest.py)."""
    return derivation_build


def test_the_five_reports_are_generated(generated):
    names = {p.name for p in generated}
    for stem in MINE:
        assert {f"{stem}.md", f"{stem}.tex", f"{stem}.html"} <= names


def test_committed_reports_are_up_to_date(generated):
    stale = []
    for path in generated:
        committed = COMMITTED / path.name
        if not committed.exists():
            stale.append(path.name)
        elif committed.read_bytes() != path.read_bytes() and normalise(
                committed.read_text(encoding="utf-8")) != normalise(path.read_text("utf-8")):
            stale.append(path.name)
    assert not stale, (
        f"reports/derivations out of date: {stale}; run `symform derive` and commit the result"
    )


@pytest.mark.slow
def test_byte_identical_in_a_fresh_process_with_another_hash_seed(tmp_path):
    """SymPy's printing order can depend on the hash seed: regenerate the symbolic
    reports in a fresh interpreter with another seed (the slow numeric scripts of other
    layers are covered by the up-to-date test above)."""
    env = dict(os.environ, PYTHONHASHSEED="12345")
    stems = MINE + ("remus_models",)
    code = (
        "import sys; from symform.report.derivations import run_derivations; "
        "run_derivations(sys.argv[1], only=sys.argv[2:])"
    )
    subprocess.run([sys.executable, "-c", code, str(tmp_path), *stems], check=True, env=env)
    fresh = sorted(p.name for p in tmp_path.iterdir())
    assert fresh == sorted(f"{s}.{ext}" for s in stems for ext in ("md", "tex", "html"))
    for name in fresh:
        assert normalise((tmp_path / name).read_text("utf-8")) == normalise(
            (COMMITTED / name).read_text("utf-8")), name


def test_only_selects_scripts_and_rejects_unknown_names(tmp_path):
    paths = run_derivations(tmp_path, only=["formation_error"])
    assert [p.name for p in paths] == ["formation_error.md", "formation_error.tex",
                                       "formation_error.html"]
    with pytest.raises(SymformError, match=r"no derivation scripts named \['nope'\]"):
        run_derivations(tmp_path, only=["nope"])


def test_reports_explain_and_prove():
    text = (COMMITTED / "separation_vector.md").read_text()
    assert "\\tag{Eq 8}" in text and "Verified with SymPy" in text
    kin = (COMMITTED / "kinematics.md").read_text()
    assert "\\tag{Eq 3}" in kin and "\\tag{Eq 4}" in kin and "GimbalLockError" in kin
    tex = (COMMITTED / "path_following.tex").read_text()
    assert tex.startswith("\\documentclass") and tex.rstrip().endswith("\\end{document}")


def test_scripts_are_found_next_to_the_package():
    assert derivations_dir() == COMMITTED.parents[1] / "derivations"
    names = [p.stem for p in derivation_scripts()]
    assert names == sorted(names)
    assert set(MINE) <= set(names)


def test_missing_derivations_folder(tmp_path):
    with pytest.raises(SymformError, match="derivations folder .* not found"):
        run_derivations(tmp_path / "out", folder=tmp_path / "nowhere")


def test_empty_folder_and_script_without_main(tmp_path):
    scripts = tmp_path / "scripts"
    scripts.mkdir()
    with pytest.raises(SymformError, match="no derivation scripts"):
        run_derivations(tmp_path / "out", folder=scripts)
    (scripts / "broken.py").write_text("x = 1\n")
    with pytest.raises(SymformError, match="broken.py has no main"):
        run_derivations(tmp_path / "out", folder=scripts)


def test_failing_script_is_reported(tmp_path):
    scripts = tmp_path / "scripts"
    scripts.mkdir()
    (scripts / "_helper.py").write_text("raise RuntimeError('helpers are not run')\n")
    (scripts / "a.py").write_text(
        "from symform.report.document import Document\n"
        "def main(out_dir):\n    return Document('A').write(out_dir, 'a')\n"
    )
    (scripts / "b.py").write_text("def main(out_dir):\n    raise ValueError('boom')\n")
    with pytest.raises(SymformError, match="b.py failed: ValueError: boom"):
        run_derivations(tmp_path / "out", folder=scripts)
    (scripts / "b.py").unlink()
    paths = run_derivations(tmp_path / "out", folder=scripts)
    assert [p.name for p in paths] == ["a.md", "a.tex", "a.html"]


# ---------------------------------------------------------------- Document
def test_document_markdown_and_latex():
    x = sp.Symbol("theta_p", real=True)
    doc = Document("Title_with 50%")
    doc.heading("Step")
    doc.text("Inline $a_1$ math and `code_x` and a_b & c.")
    doc.equation(x**2, label="Eq 1", lhs="y")
    doc.matrix("K", np.array([[1.0, -0.0, 1 / 3]]), fmt="{:.3f}")
    doc.table(["name", "value"], [["k", 0.5]])
    md, tex = doc.markdown(), doc.latex()
    assert "$$\ny = \\theta_{p}^{2} \\tag{Eq 1}\n$$" in md
    assert "K = \\begin{bmatrix}1.000 & 0.000 & 0.333\\end{bmatrix}" in md
    assert "| k | 0.5 |" in md
    assert "\\texttt{code\\_x}" in tex and "a\\_b \\& c." in tex and "$a_1$" in tex
    assert "\\title{Title\\_with 50\\%}" in tex
    assert "\\begin{tabular}{ll}" in tex


def test_document_write_is_deterministic(tmp_path):
    def make():
        d = Document("T")
        d.equation(sp.Matrix([[sp.Symbol("a") + sp.Symbol("b"), 2.5]]))
        return d

    a = make().write(tmp_path / "one", "t")
    b = make().write(tmp_path / "two", "t")
    assert [p.read_bytes() for p in a] == [p.read_bytes() for p in b]
    assert a[0].suffix == ".md" and a[1].suffix == ".tex"


def test_document_identity_refuses_unproven_claims():
    doc = Document("T")
    doc.identity("ok", sp.zeros(2, 1))
    with pytest.raises(SymformError, match="not proven"):
        doc.identity("wrong", sp.Matrix([0, sp.Symbol("x")]))
    with pytest.raises(SymformError, match="not proven"):
        doc.identity("wrong", sp.Symbol("x") - 1)


def test_document_bad_table_and_heading():
    doc = Document("T")
    with pytest.raises(SymformError, match="header has 2"):
        doc.table(["a", "b"], [[1, 2, 3]])
    with pytest.raises(SymformError, match="heading level"):
        doc.heading("x", level=7)


def test_format_number_and_latex():
    assert format_number(-0.0) == "0"
    assert format_number(-1e-20, "{:.3f}") == "0.000"
    assert format_number(float("nan")) == "nan"
    assert format_number(2.0 / 3.0) == "0.6667"
    assert latex("\\alpha") == "\\alpha"
    assert latex(sp.Symbol("dbar_x")) == "\\bar{d}_{x}"


def test_table_cells_are_escaped():
    doc = Document("T", command=None)
    doc.table(["a | b", "c"], [["x|y", "*bold* <b>"], ["$|v|$", "[l_1](d/l_1.md) u_0"]])
    md = doc.markdown()
    assert "| a \\| b | c |" in md
    assert "| x\\|y | \\*bold\\* &lt;b> |" in md
    assert "| $\\vert v\\vert $ | [l_1](d/l_1.md) u\\_0 |" in md
    from symform.report.html import markdown_to_html

    page = markdown_to_html(md, "T")
    rows = page.split("<tbody>")[1].split("</tbody>")[0].split("</tr>")[:-1]
    assert [r.count("<td>") for r in rows] == [2, 2]
    assert "<td>x|y</td>" in page and "<td>*bold* &lt;b&gt;</td>" in page
    assert '<a href="d/l_1.html">l_1</a> u_0' in page
    tex = doc.latex()
    assert "x\\textbar{}y" in tex and "\\textless{}b\\textgreater{}" in tex


def test_solver_dependent_numbers_do_not_depend_on_the_last_digits():
    from symform.report.document import format_lower_bound, format_upper_bound

    # the LMI ratio of certify_paper_design on two machines (issue 14)
    assert format_lower_bound(5.906e-05, 2, 0.01) == format_lower_bound(5.899e-05, 2, 0.01)
    assert format_lower_bound(0.08285) == "0.0827" and float("0.0827") <= 0.08285
    assert format_upper_bound(14.82) == "14.9" and format_upper_bound(-2.0) == "-1.99"
    assert format_lower_bound(-2.0) == "-2.01" and format_lower_bound(0.0) == "0"
    text = (COMMITTED / "certify_paper_design.md").read_text(encoding="utf-8")
    assert "5.906e-05" not in text and "$\\ge$ 5.8e-05" in text


def test_every_formula_of_the_committed_reports_converts_to_mathml():
    from symform.report.html import latex_to_mathml, math_fragments

    reports = [*COMMITTED.glob("*.md"), *COMMITTED.parent.glob("*.md")]
    assert len(reports) >= 8
    count = 0
    for md in reports:
        for tex, display in math_fragments(md.read_text(encoding="utf-8")):
            assert "<math" in latex_to_mathml(tex, display), (md.name, tex)
            count += 1
    assert count > 100
    with pytest.raises(SymformError, match="cannot convert the formula"):
        latex_to_mathml("\\frac{1}{")


def test_committed_html_has_no_raw_latex():
    for page in [*COMMITTED.glob("*.html"), *COMMITTED.parent.glob("*.html")]:
        text = page.read_text(encoding="utf-8")
        assert "$$" not in text and "\\begin{" not in text, page.name
        assert "<math" in text, page.name
