"""Exception hierarchy of symform.

Every error that symform raises on purpose is a :class:`SymformError`. The message
names the problem *and* what to change, so that the command line can print it on
one line (``error: <message>``) without a traceback.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

__all__ = [
    "SymformError",
    "ModelError",
    "GimbalLockError",
    "TrimError",
    "SpecError",
    "SolverError",
    "CertificateError",
    "SimulationError",
    "SweepError",
    "ResourceLimitError",
    "InputTypeError",
    "CompilerError",
]


class SymformError(Exception):
    """Base class of every error raised deliberately by symform."""


class ModelError(SymformError, ValueError):
    """A symbolic or vehicle model is malformed (bad data, shapes, symbols)."""


class GimbalLockError(ModelError):
    """An Euler-angle transformation was evaluated at theta = +-90 deg (J2 singular)."""


class TrimError(SymformError):
    """A trim (equilibrium) could not be found or violates an input bound.

    Parameters
    ----------
    message : str
        The one-line message; when a hint applies it ends with ``hint_python``.
    bounds : sequence of dict, optional
        The active input bounds, each ``{"name", "side", "value", "unit"}`` (value in
        the model's unit: ``N`` for thrust, ``rad`` for fin angles).
    hint_python, hint_cli : str, optional
        The same advice phrased for Python (``dive_angle=None``) and for the command
        line (``--dive-angle free``); the CLI prints :meth:`cli_message`.
    """

    def __init__(self, message: str = "", *, bounds: Sequence[Mapping[str, Any]] = (),
                 hint_python: str | None = None, hint_cli: str | None = None) -> None:
        super().__init__(message)
        self.bounds = tuple(dict(b) for b in bounds)
        self.hint_python = hint_python
        self.hint_cli = hint_cli

    def cli_message(self, message: str | None = None, *, hint: bool = True) -> str:
        """``message`` (default: this error's) with the Python hint phrased for the CLI,
        or dropped with ``hint=False`` (a command without the flag it would advise)."""
        text = str(self) if message is None else message
        if self.hint_python and self.hint_cli:
            text = text.replace(self.hint_python, self.hint_cli if hint else "")
        return text


class SpecError(SymformError, ValueError):
    """A fleet specification, command-line option or argument is invalid."""


class SolverError(SymformError):
    """A numerical solver (CARE, LMI, integrator) failed or the problem is ill-posed."""


class CertificateError(SymformError):
    """A certificate could not be computed (distinct from an honest 'not certified')."""


class SimulationError(SymformError):
    """A simulation could not be run with the given settings."""


class SweepError(SymformError):
    """A Monte Carlo sweep could not be run (scheduler, store, parameters)."""


class ResourceLimitError(SymformError):
    """Work refused before it started: its memory, steps, runs or workers exceed a limit."""


class InputTypeError(SpecError, TypeError):
    """An argument of the public API has the wrong type (a string where a number belongs, ...)."""


class CompilerError(SymformError):
    """No C compiler is available, or it failed on generated code."""
