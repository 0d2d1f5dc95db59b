"""Linear models produced by :meth:`NumericModel.linearize` and its batch variant.

``x_dot ~ A (x - x0) + B (u - u0)``, ``y ~ C (x - x0) + D (u - u0)`` at a trim
point ``(x0, u0)``; the matrices come from CasADi automatic differentiation of the
nonlinear right-hand side (for the paper's 3DOF REMUS this is Eq 19).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from symform._format import fmt, fmt_complex, format_matrix
from symform.errors import SpecError

# ``format_matrix`` is re-exported: it lived here before the shared formatting module.
__all__ = ["LinearModel", "BatchLinearization", "format_matrix"]


@dataclass(eq=False)
class LinearModel:
    """A linearization of a numeric model at one trim point.

    Attributes
    ----------
    A, B, C, D : numpy.ndarray
        State, input, output and feedthrough matrices (Eq 19 for the paper's model).
    states, inputs, outputs : list of str
        Names of the rows/columns.
    trim : Trim
        The operating point (``.x``, ``.u``).
    name : str
        Name of the vehicle model.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: list[str]
    inputs: list[str]
    outputs: list[str]
    trim: Any
    name: str = ""

    @property
    def nx(self) -> int:
        return self.A.shape[0]

    @property
    def nu(self) -> int:
        return self.B.shape[1]

    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of ``A``, sorted by real then imaginary part."""
        ev = np.linalg.eigvals(self.A)
        return ev[np.lexsort((ev.imag, ev.real))]

    def to_control(self):
        """The model as a python-control ``StateSpace`` with named signals."""
        import control

        return control.ss(
            self.A, self.B, self.C, self.D,
            states=list(self.states), inputs=list(self.inputs), outputs=list(self.outputs),
            name=self.name or None,
        )

    def to_scipy(self):
        """The model as a ``scipy.signal.StateSpace`` (continuous time)."""
        from scipy import signal

        return signal.StateSpace(self.A, self.B, self.C, self.D)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict with the contract keys ``states inputs trim(x, u) A B``."""
        trim = self.trim.to_dict() if hasattr(self.trim, "to_dict") else {
            "x": np.asarray(self.trim[0]).tolist(), "u": np.asarray(self.trim[1]).tolist()
        }
        return {
            "model": self.name,
            "states": list(self.states),
            "inputs": list(self.inputs),
            "outputs": list(self.outputs),
            "trim": trim,
            "A": self.A.tolist(),
            "B": self.B.tolist(),
            "C": self.C.tolist(),
            "D": self.D.tolist(),
            "eigenvalues": [[float(e.real), float(e.imag)] for e in self.eigenvalues()],
        }

    def format_table(self) -> str:
        """Readable text: the trim point, A, B and the eigenvalues of A."""
        lines = [f"linearization of {self.name or 'model'}"]
        if hasattr(self.trim, "format_table"):
            lines.append(self.trim.format_table())
        lines.append("")
        lines.append(format_matrix("A", self.A, self.states, self.states))
        lines.append("")
        lines.append(format_matrix("B", self.B, self.states, self.inputs))
        if self.outputs != self.states or not np.array_equal(self.C, np.eye(self.nx)):
            lines.append("")
            lines.append(format_matrix("C", self.C, self.outputs, self.states))
            lines.append("")
            lines.append(format_matrix("D", self.D, self.outputs, self.inputs))
        lines.append("")
        ev = ", ".join(fmt_complex(e) for e in self.eigenvalues())
        lines.append(f"eigenvalues of A: {ev}")
        return "\n".join(lines)

    def _condition(self) -> str:
        speed = getattr(self.trim, "speed", None)
        return f" at u={fmt(speed, 4)} m/s" if speed is not None else ""

    def __repr__(self) -> str:
        ev = self.eigenvalues()
        top = f", max Re(lambda) = {fmt(float(ev.real.max()), 3)} 1/s" if ev.size else ""
        return (f"<LinearModel {self.name or 'model'}{self._condition()}: {self.nx} states, "
                f"{self.nu} inputs{top}>")

    def _repr_html_(self) -> str:
        """Jupyter: ``A`` and ``B`` with state/input labels and the eigenvalues of ``A``."""
        from symform._html import html_section, html_table

        def matrix(M: np.ndarray, rows: list[str], cols: list[str], name: str) -> str:
            cells = [[fmt(v) for v in row] for row in np.atleast_2d(M)]
            return html_table(cells, header=[name, *cols], row_labels=rows)

        parts = [
            html_table([], caption=f"linearization of {self.name or 'model'}"
                       f"{self._condition()}: x_dot = A dx + B du"),
            matrix(self.A, self.states, self.states, "A"),
            matrix(self.B, self.states, self.inputs, "B"),
        ]
        if self.outputs != self.states or not np.array_equal(self.C, np.eye(self.nx)):
            parts.append(matrix(self.C, self.outputs, self.states, "C"))
            parts.append(matrix(self.D, self.outputs, self.inputs, "D"))
        parts.append(html_table([[fmt_complex(e)] for e in self.eigenvalues()],
                                header=["eigenvalues of A (1/s)"]))
        return html_section(*parts)


@dataclass(frozen=True)
class BatchLinearization:
    """Linearizations at N operating points, as stacked arrays.

    Attributes
    ----------
    A : numpy.ndarray, shape (N, nx, nx)
    B : numpy.ndarray, shape (N, nx, nu)
    X : numpy.ndarray, shape (N, nx)
        Operating-point states.
    U : numpy.ndarray, shape (N, nu)
        Operating-point inputs.
    states, inputs : list of str
    name : str
    """

    A: np.ndarray
    B: np.ndarray
    X: np.ndarray
    U: np.ndarray
    states: list[str]
    inputs: list[str]
    name: str = ""
    trims: list | None = field(default=None, repr=False)

    def __len__(self) -> int:
        return self.A.shape[0]

    def __getitem__(self, i: int) -> LinearModel:
        n = len(self)
        if not -n <= i < n:
            raise SpecError(f"index {i} out of range for a batch of {n} linearizations")
        nx = self.A.shape[1]
        trim = self.trims[i] if self.trims is not None else (self.X[i], self.U[i])
        return LinearModel(
            A=self.A[i], B=self.B[i], C=np.eye(nx), D=np.zeros((nx, self.B.shape[2])),
            states=list(self.states), inputs=list(self.inputs), outputs=list(self.states),
            trim=trim, name=self.name,
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "model": self.name,
            "states": list(self.states),
            "inputs": list(self.inputs),
            "X": self.X.tolist(),
            "U": self.U.tolist(),
            "A": self.A.tolist(),
            "B": self.B.tolist(),
        }

    def format_table(self) -> str:
        return (
            f"{len(self)} linearizations of {self.name or 'model'} "
            f"({len(self.states)} states, {len(self.inputs)} inputs)"
        )
