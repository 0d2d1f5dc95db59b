"""Bad input to the report layer: one-line SymformErrors that say what to change."""

from __future__ import annotations

import pytest

from symform.errors import SymformError
from symform.report.document import Document
from symform.report.html import latex_to_mathml, markdown_to_html
from symform.report.pdf import compile_pdf, compile_pdfs, latex_engine


def _one_line(exc: pytest.ExceptionInfo) -> str:
    message = str(exc.value)
    assert "\n" not in message
    return message


def test_no_latex_engine_is_one_clear_line(monkeypatch, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(SymformError, match="no LaTeX engine found") as exc:
        latex_engine()
    assert "apt-get install" in _one_line(exc)
    (tmp_path / "a.tex").write_text("\\documentclass{article}\\begin{document}x\\end{document}")
    with pytest.raises(SymformError, match="no LaTeX engine found"):
        compile_pdfs([tmp_path / "a.tex"])


def test_cli_derive_pdf_without_latex_fails_before_deriving(monkeypatch, tmp_path, capsys):
    import symform.report.derivations as derivations
    from symform.cli import main

    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setattr(derivations, "run_derivations",
                        lambda out: pytest.fail("derivations ran although --pdf cannot work"))
    assert main(["derive", "--out", str(tmp_path / "out"), "--pdf"]) == 2
    assert capsys.readouterr().err.startswith("error: no LaTeX engine found")


def test_missing_tex_file(tmp_path):
    with pytest.raises(SymformError, match="not found; run symform derive first"):
        compile_pdf(tmp_path / "nope.tex")


@pytest.mark.skipif(__import__("shutil").which("pdflatex") is None, reason="no pdflatex")
def test_latex_error_is_quoted_on_one_line(tmp_path):
    tex = tmp_path / "bad.tex"
    tex.write_text("\\documentclass{article}\n\\begin{document}\n\\nosuchmacro\n"
                   "\\end{document}\n")
    with pytest.raises(SymformError, match="LaTeX failed on .*Undefined control sequence") as e:
        compile_pdf(tex)
    _one_line(e)


def test_unparsable_formula_names_the_formula():
    with pytest.raises(SymformError, match=r"cannot convert the formula '\\\\frac\{1\}\{'") as e:
        latex_to_mathml("\\frac{1}{")
    _one_line(e)
    with pytest.raises(SymformError, match="fix the LaTeX of the report"):
        markdown_to_html("text $\\frac{1}{$ more\n", "T")


def test_table_row_of_the_wrong_length():
    with pytest.raises(SymformError, match="has 3 cells but the header has 2"):
        Document("T").table(["a", "b"], [[1, 2, 3]])
