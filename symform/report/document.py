"""A small literate-document writer: one content, two outputs (Markdown and LaTeX).

Derivation scripts (``derivations/*.py``) and report builders add paragraphs,
equations, matrices and tables to a :class:`Document` and write it as
``<name>.md`` (Markdown with ``$$ ... $$`` display math, readable on GitHub) and
``<name>.tex`` (a standalone ``article`` that compiles with ``pdflatex``).

Output is deterministic: no dates, no absolute paths, SymPy's LaTeX printer with
fixed settings (:data:`LATEX_SETTINGS`) and fixed float formatting, ``\\n`` line
endings.

Text mini-syntax (used in :meth:`Document.text`): ``$...$`` inline math and
```code``` spans; everything else is plain text (escaped for LaTeX).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sympy as sp

from symform.errors import SymformError

__all__ = [
    "Document",
    "LATEX_SETTINGS",
    "DEFAULT_SYMBOL_NAMES",
    "latex",
    "format_number",
    "format_lower_bound",
    "format_upper_bound",
    "escape_cell",
]

#: Settings passed to :func:`sympy.latex` for every expression.
LATEX_SETTINGS: dict[str, object] = {
    "mat_str": "bmatrix",
    "mat_delim": "",
    "fold_short_frac": False,
    "inv_trig_style": "abbreviated",
    "ln_notation": False,
    "long_frac_ratio": None,
    "mul_symbol": None,
    "order": None,
}

#: LaTeX names for symform's symbol names (by name, so assumptions do not matter).
DEFAULT_SYMBOL_NAMES: dict[str, str] = {
    "theta_p": r"\theta_{p}",
    "d_perp": r"d_{\perp}",
    "dbar_x": r"\bar{d}_{x}",
    "dbar_y": r"\bar{d}_{y}",
    "dbar_z": r"\bar{d}_{z}",
    "dphi": r"\Delta\phi",
    "dtheta": r"\Delta\theta",
    "dpsi": r"\Delta\psi",
    "delta_r": r"\delta_{r}",
    "delta_s": r"\delta_{s}",
    "u_prop": r"u_{prop}",
}

_TEX_ESCAPES = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
    "|": r"\textbar{}",
    "<": r"\textless{}",
    ">": r"\textgreater{}",
}
_INLINE = re.compile(r"(\$[^$]+\$|`[^`]+`)")
_MD_CELL = re.compile(r"[|*_\\`]")
_CELL_KEEP = re.compile(r"(\$[^$]+\$|`[^`]+`|\[[^\]]*\]\([^)\s]*\))")


def format_number(value: float, fmt: str = "{:.4g}") -> str:
    """Format a float deterministically (``-0`` printed as ``0``, nan/inf spelled out)."""
    value = float(value)
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if value == 0.0:
        value = 0.0
    text = fmt.format(value)
    if re.fullmatch(r"-0(\.0*)?(e[+-]?0+)?", text):
        text = text[1:]
    return text


def _bound(value: float, digits: int, margin: float, down: bool) -> str:
    value = float(value)
    if not math.isfinite(value):
        return format_number(value)
    if value == 0.0:
        return "0"
    value *= (1.0 - margin) if down == (value > 0) else (1.0 + margin)
    exponent = math.floor(math.log10(abs(value))) - digits + 1
    scaled = value / 10.0**exponent
    # 1e-9 absorbs the representation error of value / 10**exponent at the boundary
    integer = math.floor(scaled + 1e-9) if down else math.ceil(scaled - 1e-9)
    return format_number(integer * 10.0**exponent, f"{{:.{digits}g}}")


#: Differences below this are rounding of the AD linearization (float64 arithmetic on
#: coefficients of order 1-10): printed as a bound, never as machine-dependent digits.
ROUNDING_LEVEL = 1e-12


def format_difference(value: float, level: float = ROUNDING_LEVEL) -> str:
    """A derived-minus-printed difference: ``0`` if exact, ``< 1e-12`` at rounding level.

    Differences at the rounding level depend on the machine's floating point (libm, BLAS,
    compiler), so their digits are never printed; larger ones are printed as ``%.2e``.

    Examples
    --------
    >>> format_difference(4.44e-16), format_difference(0.0), format_difference(0.01)
    ('< 1e-12', '0', '1.00e-02')
    """
    value = float(value)
    if value == 0.0:
        return "0"
    if abs(value) < level:
        return f"< {level:.0e}"
    return format_number(value, "{:.2e}")


def format_lower_bound(value: float, digits: int = 3, margin: float = 1e-3) -> str:
    """A lower bound of a solver-dependent quantity, printed machine-independently.

    Decay rates from a bisection and LMI optima carry the solver's tolerance in their
    last digits, which differ between machines (BLAS, CPU). The value is first lowered
    by the relative ``margin`` (the tolerance the verification supports) and then
    rounded *down* to ``digits`` significant digits, so the printed number is still
    a certified value (a smaller decay rate or ratio is certified by the same
    Lyapunov function) and does not depend on the solver's last digits.

    Examples
    --------
    >>> format_lower_bound(0.08285)
    '0.0827'
    >>> format_lower_bound(5.906e-05, digits=2, margin=0.01)
    '5.8e-05'
    """
    return _bound(value, digits, margin, down=True)


def format_upper_bound(value: float, digits: int = 3, margin: float = 1e-3) -> str:
    """An upper bound (e.g. an L2 gain from the bounded-real LMI), rounded *up*.

    See :func:`format_lower_bound`.

    Examples
    --------
    >>> format_upper_bound(14.82)
    '14.9'
    """
    return _bound(value, digits, margin, down=False)


def escape_cell(text: str) -> str:
    """Escape a table cell for Markdown: ``|`` splits cells, ``*``/``_``/``<`` mark up.

    Inline math (``$...$``), code spans and links ``[text](target)`` are left alone
    except for ``|`` in math and code, which Markdown tables split on even there.
    """
    out = []
    for piece in _CELL_KEEP.split(text):
        if not piece:
            continue
        if piece.startswith("[") and piece.endswith(")"):
            out.append(piece)  # a link [text](target), written by the report itself
        elif (piece.startswith("$") and piece.endswith("$")) or (
            piece.startswith("`") and piece.endswith("`")
        ):
            out.append(piece.replace("|", "\\vert " if piece.startswith("$") else "\\|"))
        else:
            out.append(_MD_CELL.sub(lambda m: "\\" + m.group(0), piece).replace("<", "&lt;"))
    return "".join(out)


def latex(expr, symbol_names: Mapping[str, str] | None = None) -> str:
    """LaTeX of a SymPy object (or a string, returned unchanged) with fixed settings.

    ``symbol_names`` maps symbol *names* to LaTeX; it extends
    :data:`DEFAULT_SYMBOL_NAMES`.
    """
    if isinstance(expr, str):
        return expr
    if not isinstance(expr, sp.MatrixBase):
        expr = sp.sympify(expr)
    names = dict(DEFAULT_SYMBOL_NAMES)
    names.update(symbol_names or {})
    settings = dict(LATEX_SETTINGS)
    chosen = {s: names[s.name] for s in expr.free_symbols if s.name in names}
    if chosen:
        settings["symbol_names"] = chosen
    return sp.latex(expr, **settings)


def _escape_tex(text: str) -> str:
    return "".join(_TEX_ESCAPES.get(ch, ch) for ch in text)


def _inline_tex(text: str) -> str:
    out = []
    for piece in _INLINE.split(text):
        if not piece:
            continue
        if piece.startswith("$") and piece.endswith("$"):
            out.append(piece)
        elif piece.startswith("`") and piece.endswith("`"):
            out.append(r"\texttt{" + _escape_tex(piece[1:-1]) + "}")
        else:
            out.append(_escape_tex(piece))
    return "".join(out)


def _numeric_matrix_latex(values: np.ndarray, fmt: str) -> str:
    rows = [" & ".join(format_number(v, fmt) for v in row) for row in values]
    return "\\begin{bmatrix}" + " \\\\ ".join(rows) + "\\end{bmatrix}"


@dataclass(frozen=True)
class _Block:
    kind: str
    payload: tuple


class Document:
    """A literate document written as Markdown and as standalone LaTeX.

    Parameters
    ----------
    title : str
    symbol_names : mapping str -> str, optional
        LaTeX names by symbol name (e.g. ``{"U": r"U_0"}``), added to
        :data:`DEFAULT_SYMBOL_NAMES` for every SymPy expression of the document.
    command : str or None
        The command that generates the document, named in the closing
        "Provenance" section with the symform release (library versions, which a
        fresh environment may resolve differently, are listed only in the HTML
        page). ``None`` leaves the section out.

    Examples
    --------
    >>> doc = Document("Kinematics")
    >>> doc.text("The rotation about $z$ is")
    >>> doc.equation(sp.Matrix([[1, 0], [0, 1]]), label="3")
    >>> doc.write(Path("reports/derivations"), "kinematics")  # doctest: +SKIP
    """

    def __init__(self, title: str, symbol_names: Mapping[str, str] | None = None,
                 command: str | None = "symform derive"):
        self.title = title
        self.symbol_names = dict(symbol_names or {})
        self.command = command
        self._blocks: list[_Block] = []

    def _closing_blocks(self) -> list[_Block]:
        if self.command is None:
            return []
        import symform

        return [_Block("heading", ("Provenance", 2)),
                _Block("text", (f"Generated with symform {symform.__version__} by "
                                f"`{self.command}`.",))]

    # ------------------------------------------------------------- content
    def heading(self, text: str, level: int = 2) -> None:
        """A section heading (level 2 = section, 3 = subsection)."""
        if level not in (2, 3, 4):
            raise SymformError(f"heading level must be 2, 3 or 4, got {level}")
        self._blocks.append(_Block("heading", (text, level)))

    def text(self, paragraph: str) -> None:
        """A paragraph; ``$...$`` is inline math, ```...``` is code."""
        self._blocks.append(_Block("text", (" ".join(paragraph.split()),)))

    def equation(self, expr, label: str | None = None, lhs=None) -> None:
        """A displayed equation.

        Parameters
        ----------
        expr : str (LaTeX) or SymPy object
        label : str, optional
            Shown as the equation tag, e.g. ``"Eq 3"``.
        lhs : str or SymPy object, optional
            Left-hand side; the equation is then ``lhs = expr``.
        """
        body = latex(expr, self.symbol_names)
        if lhs is not None:
            body = f"{latex(lhs, self.symbol_names)} = {body}"
        self._blocks.append(_Block("equation", (body, label)))

    def matrix(self, name: str, value, fmt: str = "{:.4g}", label: str | None = None) -> None:
        """``name = [matrix]``; numeric arrays are formatted with ``fmt``.

        Parameters
        ----------
        name : str
            LaTeX of the left-hand side.
        value : sympy.Matrix or array-like
        fmt : str
            Python format for numeric entries.
        """
        if isinstance(value, sp.MatrixBase):
            if value.free_symbols:
                body = latex(value, self.symbol_names)
            else:
                body = _numeric_matrix_latex(np.array(value.evalf(), dtype=float), fmt)
        else:
            arr = np.atleast_2d(np.asarray(value, dtype=float))
            body = _numeric_matrix_latex(arr, fmt)
        self.equation(body, label=label, lhs=name)

    def table(self, header: Sequence[str], rows: Sequence[Sequence[object]]) -> None:
        """A table; cells are converted with ``str`` (floats with :func:`format_number`)."""
        header = [str(h) for h in header]
        cells = []
        for row in rows:
            row = list(row)
            if len(row) != len(header):
                raise SymformError(
                    f"table row {row!r} has {len(row)} cells but the header has {len(header)}"
                )
            cells.append([format_number(c) if isinstance(c, float) else str(c) for c in row])
        self._blocks.append(_Block("table", (tuple(header), tuple(map(tuple, cells)))))

    def image(self, path: str, caption: str) -> None:
        """A figure, by its path relative to the document (PNG for Markdown and LaTeX)."""
        self._blocks.append(_Block("image", (str(path), caption)))

    def code(self, source: str, language: str = "python") -> None:
        """A verbatim code block."""
        self._blocks.append(_Block("code", (source.rstrip("\n"), language)))

    def identity(self, statement: str, residual, label: str | None = None) -> None:
        """Record a proven identity: ``statement`` whose residual simplifies to zero.

        Raises
        ------
        SymformError
            If ``residual`` is not zero (a derivation must not claim what it has not shown).
        """
        if isinstance(residual, sp.MatrixBase):
            zero = all(e == 0 for e in residual)
        else:
            zero = sp.sympify(residual) == 0
        if not zero:
            raise SymformError(
                f"identity {statement!r} not proven: residual {residual}; fix the derivation"
            )
        shown = latex(residual, self.symbol_names)
        self.text(f"Verified with SymPy: the residual of {statement} simplifies to")
        self.equation(shown, label=label)

    # --------------------------------------------------------------- output
    def markdown(self) -> str:
        """The document as Markdown (``$$`` display math)."""
        out = [f"# {self.title}", ""]
        for block in self._blocks + self._closing_blocks():
            kind, p = block.kind, block.payload
            if kind == "heading":
                out += ["#" * p[1] + " " + p[0], ""]
            elif kind == "text":
                out += [p[0], ""]
            elif kind == "equation":
                body, label = p
                tag = f" \\tag{{{label}}}" if label else ""
                out += ["$$", body + tag, "$$", ""]
            elif kind == "table":
                header, rows = p
                out.append("| " + " | ".join(map(escape_cell, header)) + " |")
                out.append("|" + "|".join("---" for _ in header) + "|")
                out += ["| " + " | ".join(map(escape_cell, r)) + " |" for r in rows]
                out.append("")
            elif kind == "code":
                out += [f"```{p[1]}", p[0], "```", ""]
            elif kind == "image":
                out += [f"![{p[1]}]({p[0]})", "", f"*{p[1]}*", ""]
        return "\n".join(out).rstrip("\n") + "\n"

    def latex(self) -> str:
        """The document as a standalone LaTeX article."""
        out = [
            r"\documentclass[11pt]{article}",
            r"\usepackage[margin=2cm]{geometry}",
            r"\usepackage{amsmath,amssymb}",
            r"\setcounter{MaxMatrixCols}{20}",
            *([r"\usepackage{graphicx}"] if any(b.kind == "image" for b in self._blocks)
              else []),
            r"\allowdisplaybreaks",
            r"\title{" + _inline_tex(self.title) + "}",
            r"\date{}",
            r"\begin{document}",
            r"\maketitle",
            "",
        ]
        commands = {2: "section*", 3: "subsection*", 4: "subsubsection*"}
        for block in self._blocks + self._closing_blocks():
            kind, p = block.kind, block.payload
            if kind == "heading":
                out += [f"\\{commands[p[1]]}{{{_inline_tex(p[0])}}}", ""]
            elif kind == "text":
                out += [_inline_tex(p[0]), ""]
            elif kind == "equation":
                body, label = p
                tag = f" \\tag{{{label}}}" if label else ""
                out += [r"\begin{equation*}", body + tag, r"\end{equation*}", ""]
            elif kind == "table":
                header, rows = p
                out.append(r"\begin{center}")
                out.append(r"\begin{tabular}{" + "l" * len(header) + "}")
                out.append(" & ".join(_inline_tex(h) for h in header) + r" \\ \hline")
                out += [" & ".join(_inline_tex(c) for c in r) + r" \\" for r in rows]
                out += [r"\end{tabular}", r"\end{center}", ""]
            elif kind == "code":
                out += [r"\begin{verbatim}", p[0], r"\end{verbatim}", ""]
            elif kind == "image":
                out += [r"\begin{figure}[h]", r"\centering",
                        r"\includegraphics[width=0.8\linewidth]{" + p[0] + "}",
                        r"\caption*{" + _inline_tex(p[1]) + "}", r"\end{figure}", ""]
        out.append(r"\end{document}")
        return "\n".join(out) + "\n"

    def write(self, out_dir: Path | str, name: str) -> list[Path]:
        """Write ``<out_dir>/<name>.md`` and ``<name>.tex``; return both paths."""
        out_dir = Path(out_dir)
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise SymformError(
                f"cannot create report directory {out_dir}: {exc.strerror}; choose a "
                "writable --out directory"
            ) from None
        md, tex = out_dir / f"{name}.md", out_dir / f"{name}.tex"
        md.write_text(self.markdown(), encoding="utf-8", newline="\n")
        tex.write_text(self.latex(), encoding="utf-8", newline="\n")
        return [md, tex]
