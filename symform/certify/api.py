"""``certify`` and ``certify_spec``: the entry points used by the CLI and the reports."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.sparse as sps

from symform._checks import check_options
from symform.certify._args import (
    CertifySpecError,
    CertifyTypeError,
    as_closed_loop,
    check_matrix,
    check_name,
)
from symform.certify.certificate import Certificate
from symform.certify.composite import certify_composite
from symform.certify.monolithic import certify_monolithic
from symform.errors import InputTypeError

__all__ = ["METHODS", "AUTO_MONOLITHIC_MAX_STATES", "certify", "certify_spec"]

METHODS = ("auto", "monolithic", "composite", "robust", "region")

#: ``method="auto"`` uses the monolithic LMI up to this many states (about 5 followers of
#: the paper's 6-state model); the dense SDP grows like n^6 (see benchmarks/results).
AUTO_MONOLITHIC_MAX_STATES = 36


#: Keyword options each method accepts (``auto`` passes on those of the method it picks).
OPTIONS = {
    "monolithic": ("alpha", "rel_tol", "max_iter"),
    "composite": ("alpha", "max_iter", "chain_design", "max_transient_bound"),
    "robust": ("alpha", "rel_tol", "labels", "extras"),
}
OPTIONS["auto"] = tuple(sorted(set(OPTIONS["monolithic"]) | set(OPTIONS["composite"])))
#: Options of ``certify_spec(spec, method="region")`` (see ``certify_region``).
OPTIONS["region"] = ("alpha", "vehicle", "index", "steps")

#: Options of ``certify_spec(spec, method="robust")`` (see ``certify_spec_robust``).
ROBUST_SPEC_OPTIONS = ("speeds", "speed_points", "headings_deg", "search", "search_speeds",
                       "search_steps", "lateral_separation", "envelope_proof")


def _method(method: str) -> str:
    return check_name(method, "certify method", METHODS)


def _options(options: dict, method: str, where: str) -> None:
    try:
        check_options(options, OPTIONS[method], f"{where}(method={method!r})")
    except InputTypeError as exc:
        raise CertifyTypeError(str(exc)) from None


def certify(closed_loop, method: str = "auto", *, solver: str = "clarabel",
            vertices: Sequence | None = None, progress: bool = False,
            **options) -> Certificate:
    """Lyapunov stability certificate of the closed-loop fleet (Eq 17).

    Parameters
    ----------
    closed_loop : ClosedLoopFleet, Design, or a square matrix
        The closed loop. A bare matrix only works with ``method="monolithic"``/``"auto"``.
    method : {"auto", "monolithic", "composite", "robust", "region"}
        ``auto``: monolithic for fleets up to :data:`AUTO_MONOLITHIC_MAX_STATES` states
        (or any non star/chain coupling), composite otherwise.
    solver : {"clarabel", "scs"}
        LMI solver for the monolithic and robust methods.
    vertices : sequence of closed loops, optional
        For ``method="robust"``: the closed loops at the envelope's grid points (see
        :func:`symform.certify.robust.certify_robust`).
    **options
        Passed on to the method: ``alpha`` (a fixed decay rate, ``> 0``; ``alpha <= 0`` raises
        :class:`~symform.errors.SpecError` since it would prove nothing about stability),
        ``max_iter``, ``rel_tol`` (monolithic, robust), ``chain_design`` (composite),
        ``labels`` and ``extras`` (robust). Unknown options raise
        :class:`~symform.errors.InputTypeError`.

    Returns
    -------
    Certificate
        ``certified`` only if the independent numpy check passed with a decay rate ``> 0``.

    Raises
    ------
    SpecError, InputTypeError
        Bad method, options or closed loop (all :class:`~symform.errors.SymformError`).
    ResourceLimitError
        A monolithic LMI too large for the memory budget (use ``method="composite"``).
    """
    method = _method(method)
    if method == "region":
        raise CertifySpecError("method='region' certifies one vehicle's nonlinear loop of a "
                               "spec: use certify_spec(spec, method='region')")
    _options(options, method, "certify")
    if closed_loop is None or isinstance(closed_loop, (str, bytes, bool, int, float, complex)):
        raise CertifyTypeError(
            f"cannot certify {closed_loop!r:.40}: pass a ClosedLoopFleet "
            "(design(fleet).closed_loop or ClosedLoopFleet.from_blocks), a Design or a square "
            "matrix")
    if isinstance(closed_loop, (list, tuple)) and method != "robust":
        closed_loop = check_matrix(closed_loop)
    if method == "robust":
        from symform.certify.robust import certify_robust

        if vertices is None:
            raise CertifySpecError("method='robust' needs the envelope: pass vertices=[...] "
                                   "or use certify_spec(spec, method='robust')")
        return certify_robust(vertices, solver=solver, progress=progress, **options)
    if isinstance(closed_loop, np.ndarray) or sps.issparse(closed_loop):
        if method == "composite":
            raise CertifySpecError(
                "the composite certificate needs the fleet's blocks; pass a ClosedLoopFleet "
                "(ClosedLoopFleet.from_blocks for numpy blocks), not a bare matrix")
        closed_loop = check_matrix(closed_loop)
        return certify_monolithic(closed_loop, solver=solver, progress=progress,
                                  **_for("monolithic", options))
    blocks = as_closed_loop(closed_loop)
    if method == "auto":
        small = blocks.n_states <= AUTO_MONOLITHIC_MAX_STATES
        method = "monolithic" if small or blocks.topology == "general" else "composite"
        options = _for(method, options)
    if method == "monolithic":
        cert = certify_monolithic(blocks, solver=solver, progress=progress, **options)
    else:
        cert = certify_composite(blocks, progress=progress, **options)
    return cert.with_extras(**{"n_followers": blocks.n_followers, "topology": blocks.topology,
                               **cert.extras})


def _for(method: str, options: dict) -> dict:
    """The options that ``method`` accepts (``auto`` may be given both methods' options)."""
    return {k: v for k, v in options.items() if k in OPTIONS[method]}


def certify_spec(spec, method: str = "auto", progress: bool = False, *,
                 solver: str = "clarabel", **options) -> Certificate:
    """Certify the design of a fleet spec (what ``symform certify`` runs).

    Parameters
    ----------
    spec : symform.fleet.spec.FleetSpec
    method : {"auto", "monolithic", "composite", "robust", "region"}
        ``robust`` certifies the spec's gains over the default envelope (speeds 1.0-2.0 m/s
        around the design speed, relative headings up to the largest certified one).
    progress : bool
        Show progress bars on stderr (the CLI: when stderr is a terminal).
    solver : {"clarabel", "scs"}
        LMI solver (every method; the composite certificate's small LMIs use it too where
        it solves any).
    **options
        As for :func:`certify` (``alpha > 0`` only); for ``robust`` the options of
        :func:`symform.certify.robust.certify_spec_robust`.

    Raises
    ------
    SpecError, InputTypeError
        Not a FleetSpec, bad method, unknown options, ``alpha <= 0``.
    """
    method = _method(method)
    if not (hasattr(spec, "design") and hasattr(spec, "followers")):
        raise CertifyTypeError(f"certify_spec needs a FleetSpec (symform.fleet.spec), got "
                               f"{type(spec).__name__} {spec!r:.40}")
    if method == "robust":
        try:
            check_options(options, ROBUST_SPEC_OPTIONS, "certify_spec(method='robust')")
        except InputTypeError as exc:
            raise CertifyTypeError(str(exc)) from None
    else:
        _options(options, method, "certify_spec")
        if "alpha" in options:
            from symform.certify._args import check_alpha

            check_alpha(options["alpha"], "certify_spec")
    if method == "robust":
        from symform.certify.robust import certify_spec_robust

        return certify_spec_robust(spec, progress=progress, solver=solver, **options)
    if method == "region":
        from symform.certify.region import certify_region

        cert = certify_region(spec, solver=solver, **options)
        return cert.with_extras(model=spec.model)
    design = spec.design()
    cert = certify(design.closed_loop, method=method, progress=progress, solver=solver,
                   **options)
    return cert.with_extras(model=spec.model, speed=float(spec.speed))

