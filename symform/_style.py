"""One figure style for every layer (sim figures, report figures).

Lives at the package root so that ``symform.sim`` and ``symform.report`` both use it
without ``sim`` importing ``report`` (the import direction is symbolic -> numeric ->
fleet -> certify/sim -> report -> cli).

* reproducible output: fixed SVG hash salt, text as paths, no date or software
  string in the metadata (see :func:`symform.sim.plotting.save`);
* publication quality: 200 dpi PNG, constrained layout (labels never overlap a
  neighbouring panel), one font family and size;
* :func:`finish` applies the rules that depend on the content, e.g. integer ticks
  on the count axis of a histogram.
"""

from __future__ import annotations

import matplotlib

__all__ = ["RC", "DPI", "style", "finish"]

#: Resolution of every PNG.
DPI = 200

#: The rc parameters of every figure.
RC: dict[str, object] = {
    "svg.hashsalt": "symform-sim",
    "svg.fonttype": "path",
    "path.simplify": True,
    "figure.dpi": 100,
    "savefig.dpi": DPI,
    "figure.constrained_layout.use": True,
    "font.family": "DejaVu Sans",
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "axes.grid": False,
    "image.cmap": "viridis",
}


def style():
    """``matplotlib.rc_context`` with :data:`RC`: create and save figures inside it."""
    return matplotlib.rc_context(RC)


def _is_histogram(ax) -> bool:
    from matplotlib.container import BarContainer

    bars = [c for c in ax.containers if isinstance(c, BarContainer)]
    if not bars:
        return False
    heights = [p.get_height() for c in bars for p in c.patches]
    return all(float(h).is_integer() for h in heights)


def finish(fig) -> None:
    """Content-dependent finishing before saving: integer ticks on count axes."""
    from matplotlib.ticker import MaxNLocator

    for ax in fig.axes:
        if _is_histogram(ax):
            ax.yaxis.set_major_locator(MaxNLocator(integer=True))
