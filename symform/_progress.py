"""One progress helper for every long command.

``progress(enabled, total=..., description=...)`` is a context manager yielding an
``advance(n=1)`` / ``update(completed)`` handle. It draws a ``rich`` bar on stderr when
``enabled`` (the CLI passes ``not --json and stderr is a terminal``) and does nothing
otherwise, so library calls stay quiet by default.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

__all__ = ["Progress", "progress"]


@dataclass
class Progress:
    """Handle of one progress bar (a no-op when the bar is disabled)."""

    _bar: Any = None
    _task: Any = None

    def advance(self, n: float = 1) -> None:
        """Advance by ``n`` units."""
        if self._bar is not None:
            self._bar.advance(self._task, n)

    def update(self, completed: float | None = None, *, description: str | None = None,
               total: float | None = None) -> None:
        """Set the completed amount, the description or the total."""
        if self._bar is not None:
            kwargs: dict[str, Any] = {}
            if completed is not None:
                kwargs["completed"] = completed
            if description is not None:
                kwargs["description"] = description
            if total is not None:
                kwargs["total"] = total
            self._bar.update(self._task, **kwargs)

    def note(self, text: str) -> None:
        """Print a one-line note above the bar (stderr); silent when disabled."""
        if self._bar is not None:
            self._bar.console.print(text, markup=False, highlight=False)


@contextmanager
def progress(enabled: bool, *, total: float | None = None,
             description: str = "working") -> Iterator[Progress]:
    """A progress bar on stderr when ``enabled``, else a no-op handle.

    Parameters
    ----------
    enabled : bool
    total : float, optional
        Units of work (``None``: an indeterminate bar).
    description : str
        Shown left of the bar.
    """
    if not enabled:
        yield Progress()
        return
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        TextColumn,
        TimeElapsedColumn,
    )
    from rich.progress import Progress as RichProgress

    bar = RichProgress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                       TimeElapsedColumn(), console=Console(file=sys.stderr), transient=True)
    with bar:
        task = bar.add_task(description, total=total)
        yield Progress(bar, task)
