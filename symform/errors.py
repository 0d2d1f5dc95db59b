"""Exception hierarchy of symform.

Every error that symform raises on purpose is a :class:`SymformError`. The message
names the problem *and* what to change, so that the command line can print it on
one line (``error: <message>``) without a traceback.
"""

from __future__ import annotations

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
]


class SymformError(Exception):
    """Base class of every error raised deliberately by symform."""


class ModelError(SymformError, ValueError):
    """A symbolic or vehicle model is malformed (bad data, shapes, symbols)."""


class GimbalLockError(ModelError):
    """An Euler-angle transformation was evaluated at theta = +-90 deg (J2 singular)."""


class TrimError(SymformError):
    """A trim (equilibrium) could not be found or violates an input bound."""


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
