"""A small HTML table builder for the ``_repr_html_`` of the result objects (Jupyter).

Every cell and caption is escaped with :func:`html.escape`: a model name or a reason may
contain ``<``, ``&`` or quotes, and a notebook must show them as text.
"""

from __future__ import annotations

import html
from collections.abc import Iterable, Sequence
from typing import Any

__all__ = ["html_table", "html_pairs", "html_section"]

_STYLE = "border-collapse:collapse;font-family:monospace;text-align:right"


def _cell(value: Any, tag: str) -> str:
    return f"<{tag}>{html.escape(str(value), quote=True)}</{tag}>"


def html_table(rows: Iterable[Sequence[Any]], *, header: Sequence[Any] | None = None,
               caption: str | None = None, row_labels: Sequence[Any] | None = None) -> str:
    """An escaped ``<table>``.

    Parameters
    ----------
    rows : iterable of sequences
        Cell values (already formatted; anything else is passed through ``str``).
    header : sequence, optional
        Column headings (``<th>``); with ``row_labels`` it should start with the corner cell.
    caption : str, optional
        The table's caption.
    row_labels : sequence, optional
        A heading cell (``<th>``) in front of each row.

    Returns
    -------
    str
    """
    parts = [f'<table style="{_STYLE}">']
    if caption:
        parts.append(f"<caption>{html.escape(caption)}</caption>")
    if header is not None:
        parts.append("<thead><tr>" + "".join(_cell(h, "th") for h in header) + "</tr></thead>")
    parts.append("<tbody>")
    labels = list(row_labels) if row_labels is not None else None
    for k, row in enumerate(rows):
        head = _cell(labels[k], "th") if labels is not None else ""
        parts.append("<tr>" + head + "".join(_cell(c, "td") for c in row) + "</tr>")
    parts.append("</tbody></table>")
    return "".join(parts)


def html_pairs(pairs: Iterable[tuple[str, Any]], *, caption: str | None = None) -> str:
    """A two-column ``label | value`` table (values already formatted)."""
    items = list(pairs)
    return html_table([[v] for _, v in items], row_labels=[k for k, _ in items], caption=caption)


def html_section(*tables: str) -> str:
    """Tables (already HTML) one below the other in a ``<div>``."""
    return "<div>" + "".join(tables) + "</div>"
