"""The derivations' LaTeX compiles to PDF (``symform derive --pdf``)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from symform.report.pdf import compile_pdf, compile_pdfs

COMMITTED = Path(__file__).resolve().parents[2] / "reports" / "derivations"

needs_latex = pytest.mark.skipif(
    shutil.which("pdflatex") is None,
    reason="no pdflatex on the PATH (Debian: apt-get install texlive-latex-base "
           "texlive-latex-extra latexmk; CI installs them)")


def _copy(names, tmp_path: Path) -> list[Path]:
    return [Path(shutil.copy(COMMITTED / f"{n}.tex", tmp_path)) for n in names]


def _check(pdf: Path) -> None:
    assert pdf.read_bytes().startswith(b"%PDF-"), pdf
    assert not pdf.with_suffix(".log").exists()  # cleaned after a successful run


@needs_latex
def test_one_derivation_compiles(tmp_path):
    (tex,) = _copy(["kinematics"], tmp_path)
    _check(compile_pdf(tex))


@needs_latex
@pytest.mark.slow
def test_every_derivation_compiles_without_latex_errors(tmp_path):
    """-halt-on-error turns any LaTeX error (an undefined control sequence, a Unicode
    character LaTeX does not know) into a failure quoting LaTeX's message."""
    names = sorted(p.stem for p in COMMITTED.glob("*.tex"))
    assert len(names) >= 7
    pdfs = compile_pdfs(_copy(names, tmp_path))
    assert [p.stem for p in pdfs] == names
    for pdf in pdfs:
        _check(pdf)


@needs_latex
def test_cli_derive_pdf_compiles_what_derive_wrote(tmp_path, monkeypatch, capsys):
    import json

    import symform.report.derivations as derivations
    from symform.cli import main
    from symform.report.document import Document

    def one(out_dir, **_options):  # run_derivations(out, progress=...)
        doc = Document("A $x_1$ test")
        doc.equation("x = \\frac{1}{2}", label="1")
        return doc.write(out_dir, "one")

    monkeypatch.setattr(derivations, "run_derivations", one)
    assert main(["derive", "--out", str(tmp_path), "--pdf", "--json"]) == 0
    files = json.loads(capsys.readouterr().out)["files"]
    assert sorted(Path(f).name for f in files) == ["one.md", "one.pdf", "one.tex"]
    _check(tmp_path / "one.pdf")
