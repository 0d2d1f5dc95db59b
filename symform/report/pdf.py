"""Compile the derivations' LaTeX to PDF with the TeX engine on the PATH.

``latexmk -pdf`` is used when it is installed, else two runs of ``pdflatex``; both in
non-interactive mode, so a LaTeX error ends the run with its first ``!`` line in a
:class:`~symform.errors.SymformError` instead of waiting for input. Debian installs
them with ``apt-get install texlive-latex-base texlive-latex-extra latexmk``.
"""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Iterable
from pathlib import Path

from symform.errors import SymformError

__all__ = ["latex_engine", "compile_pdf", "compile_pdfs"]

_TIMEOUT = 300.0


def latex_engine() -> list[str]:
    """The command that compiles one ``.tex`` file (``latexmk`` or ``pdflatex``).

    Raises
    ------
    SymformError
        If neither is on the PATH.
    """
    if shutil.which("latexmk") and shutil.which("pdflatex"):
        return ["latexmk", "-pdf", "-interaction=nonstopmode", "-halt-on-error", "-quiet"]
    if shutil.which("pdflatex"):
        return ["pdflatex", "-interaction=nonstopmode", "-halt-on-error"]
    raise SymformError(
        "no LaTeX engine found: --pdf needs latexmk or pdflatex on the PATH (Debian: apt-get "
        "install texlive-latex-base texlive-latex-extra latexmk); or leave out --pdf"
    )


def _first_error(log: Path, output: str) -> str:
    text = log.read_text(encoding="utf-8", errors="replace") if log.exists() else output
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if line.startswith("!"):
            context = " ".join(s.strip() for s in lines[i:i + 3] if s.strip())
            return context[:300]
    return (lines[-1] if lines else "no output")[:300]


def compile_pdf(tex: Path | str) -> Path:
    """Compile ``tex`` into ``<stem>.pdf`` beside it and return the PDF path.

    Auxiliary files (``.aux``, ``.log``, ``.fls``, ``.fdb_latexmk``) are removed after
    a successful run.

    Raises
    ------
    SymformError
        If no engine is installed, or LaTeX reports an error (its message quoted).
    """
    tex = Path(tex)
    if not tex.is_file():
        raise SymformError(f"LaTeX file {tex} not found; run symform derive first")
    engine = latex_engine()
    runs = 1 if engine[0] == "latexmk" else 2
    for _ in range(runs):
        try:
            proc = subprocess.run([*engine, tex.name], cwd=tex.parent, capture_output=True,
                                  text=True, errors="replace", timeout=_TIMEOUT,
                                  stdin=subprocess.DEVNULL, check=False)
        except subprocess.TimeoutExpired:
            raise SymformError(f"LaTeX took longer than {_TIMEOUT:g} s on {tex.name}; "
                               "check the file for a loop") from None
        if proc.returncode != 0:
            reason = _first_error(tex.with_suffix(".log"), proc.stdout + proc.stderr)
            raise SymformError(f"LaTeX failed on {tex}: {reason}")
    pdf = tex.with_suffix(".pdf")
    if not pdf.is_file():
        raise SymformError(f"LaTeX wrote no PDF for {tex}")
    for suffix in (".aux", ".log", ".fls", ".fdb_latexmk", ".out"):
        tex.with_suffix(suffix).unlink(missing_ok=True)
    return pdf


def compile_pdfs(files: Iterable[Path | str]) -> list[Path]:
    """Compile every ``.tex`` among ``files``; return the PDFs in the same order."""
    tex_files = [Path(f) for f in files if Path(f).suffix == ".tex"]
    if tex_files:
        latex_engine()  # fail before the first file when there is no engine
    return [compile_pdf(t) for t in tex_files]
