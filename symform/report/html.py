"""Offline HTML rendering of the Markdown reports, with the math as MathML.

Each ``$$ ... $$`` block and each inline ``$...$`` is converted to MathML by
``latex2mathml`` (no MathJax/KaTeX, no network: every browser renders MathML
natively). Display equations scroll horizontally when they are wider than the
page, and their ``\\tag{...}`` is shown at the right. Relative links to ``.md``
reports point to their ``.html`` pages.
"""

from __future__ import annotations

import html
import re

import markdown
from latex2mathml.converter import convert

from symform.errors import SymformError

__all__ = ["markdown_to_html", "latex_to_mathml", "math_fragments"]

_BLOCK_MATH = re.compile(r"\$\$(.+?)\$\$", re.DOTALL)
_INLINE_MATH = re.compile(r"(?<![\\$])\$([^$\n]+?)\$")
_TAG = re.compile(r"\\tag\{([^{}]*)\}")
_MD_LINK = re.compile(r'href="(?![a-z][a-z0-9+.-]*:|/|#)([^"]*?)\.md(#[^"]*)?"')

_STYLE = """
body { font-family: sans-serif; max-width: 62em; margin: 2em auto; padding: 0 1em;
       line-height: 1.45; color: #222; }
div.math { display: flex; align-items: center; gap: 1em; margin: 0.8em 0; }
div.math > .formula { flex: 1 1 auto; overflow-x: auto; overflow-y: hidden; padding: 0.2em 0; }
div.math > .tag { flex: 0 0 auto; color: #555; white-space: nowrap; }
math { font-size: 1.05em; }
table { border-collapse: collapse; margin: 0.6em 0; display: block; overflow-x: auto; }
td, th { border: 1px solid #ccc; padding: 2px 6px; vertical-align: top; }
th { background: #f3f3f3; }
img { max-width: 100%; height: auto; }
pre { background: #f6f6f6; padding: 0.6em; overflow-x: auto; }
"""


def latex_to_mathml(tex: str, display: bool = False) -> str:
    """MathML for one LaTeX formula.

    Raises
    ------
    SymformError
        If the converter cannot parse the formula (quoted, shortened, in the message).
    """
    try:
        return convert(tex, display="block" if display else "inline")
    except Exception as exc:  # latex2mathml raises several exception types
        shown = " ".join(tex.split())
        shown = shown if len(shown) <= 80 else shown[:77] + "..."
        raise SymformError(
            f"cannot convert the formula {shown!r} to MathML ({type(exc).__name__}: {exc}); "
            "fix the LaTeX of the report"
        ) from None


def math_fragments(text: str) -> list[tuple[str, bool]]:
    """Every formula of a Markdown text as ``(latex, is_display)``, in order of kind."""
    blocks = [(m.group(1).strip(), True) for m in _BLOCK_MATH.finditer(text)]
    rest = _BLOCK_MATH.sub("", text)
    return blocks + [(m.group(1), False) for m in _INLINE_MATH.finditer(rest)]


def _display(tex: str) -> str:
    tags = _TAG.findall(tex)
    body = _TAG.sub("", tex).strip()
    tag = f'<span class="tag">({html.escape(tags[-1])})</span>' if tags else ""
    return f'<div class="math"><div class="formula">{latex_to_mathml(body, True)}</div>{tag}</div>'


def markdown_to_html(text: str, title: str) -> str:
    """Convert report Markdown to a standalone, deterministic, offline HTML page."""
    placeholders: list[str] = []

    def keep(fragment: str) -> str:
        placeholders.append(fragment)
        return f"\x00MATH{len(placeholders) - 1}\x00"

    text = _BLOCK_MATH.sub(lambda m: "\n\n" + keep(_display(m.group(1).strip())) + "\n\n", text)
    text = _INLINE_MATH.sub(lambda m: keep(latex_to_mathml(m.group(1))), text)
    body = markdown.markdown(text, extensions=["tables", "fenced_code"], output_format="html")
    body = re.sub(r"(<p>)?\x00MATH(\d+)\x00(</p>)?",
                  lambda m: (m.group(1) or "") + placeholders[int(m.group(2))]
                  + (m.group(3) or "")
                  if not (m.group(1) and m.group(3)) else placeholders[int(m.group(2))],
                  body)
    body = _MD_LINK.sub(lambda m: f'href="{m.group(1)}.html{m.group(2) or ""}"', body)
    return (
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
        "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
        f"<title>{html.escape(title)}</title>\n<style>{_STYLE}</style>\n</head>\n<body>\n"
        f"{body}\n</body>\n</html>\n"
    )
