"""Report figures: sparsity pictures of the fleet matrices.

Style and saving go through :mod:`symform._style` and :func:`symform.sim.plotting.save`
(fixed metadata and SVG hash salt), so every figure is byte-identical across runs.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import scipy.sparse as sps
from matplotlib.ticker import MaxNLocator

from symform.sim.plotting import save, style

__all__ = ["spy_plot"]


def spy_plot(matrix, title: str, stem: str | Path, names: list[str] | None = None,
             col_names: list[str] | None = None) -> list[Path]:
    """Sparsity picture of a (sparse or dense) matrix, e.g. the fleet's F, G, H (Eq 14).

    Every nonzero is a square cell; the figure's size follows the matrix's shape,
    so cells are square and labels legible for any shape.

    Parameters
    ----------
    matrix : array-like or scipy.sparse matrix
    title : str
    stem : path-like
        Output path without suffix; ``.png`` and ``.svg`` are written.
    names : list of str, optional
        Row labels (states for F and G, outputs for H), used when there are at most
        60 rows.
    col_names : list of str, optional
        Column labels (states for F and H, inputs for G), at most 60.

    Returns
    -------
    list of pathlib.Path
        The PNG and SVG files.
    """
    mat = matrix.tocsr() if sps.issparse(matrix) else sps.csr_matrix(matrix)
    rows, cols = mat.shape
    label_rows = names is not None and len(names) == rows and rows <= 60
    label_cols = col_names is not None and len(col_names) == cols and cols <= 60
    cell = 0.2 if max(rows, cols) <= 60 else 6.0 / max(rows, cols)  # inches per cell
    with style():
        fig, ax = plt.subplots(figsize=(max(cols * cell + 1.6, 3.2), rows * cell + 1.8))
        coo = mat.tocoo()
        ax.scatter(coo.col, coo.row, marker="s", s=(cell * 72 * 0.8) ** 2, color="tab:blue",
                   linewidths=0)
        ax.set_xlim(-0.5, cols - 0.5)
        ax.set_ylim(rows - 0.5, -0.5)
        ax.set_aspect("equal")
        ax.set_title(f"{title}\n{rows} x {cols}, {mat.nnz} nonzeros", fontsize=9)
        ax.xaxis.tick_top()
        if label_rows:
            ax.set_yticks(np.arange(rows), names, fontsize=6)
        if label_cols:
            ax.set_xticks(np.arange(cols), col_names, fontsize=6, rotation=90)
        else:
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        if not label_rows:
            ax.yaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xticks(np.arange(cols + 1) - 0.5, minor=True)
        ax.set_yticks(np.arange(rows + 1) - 0.5, minor=True)
        ax.grid(which="minor", color="0.9", linewidth=0.4)
        ax.tick_params(which="minor", length=0)
    return save(fig, stem)
