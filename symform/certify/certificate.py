"""The :class:`Certificate` result object returned by every certify method.

A certificate is a Lyapunov function ``V(zeta) = zeta^T P zeta`` for the closed loop
``zeta_dot = F_c zeta`` (Eq 17) with ``V_dot <= -2 alpha V``; ``alpha`` is the certified
decay rate. ``certified`` is only ever true when the independent numpy/scipy check of
:mod:`symform.certify.verify` passed on the returned ``P`` (never on the solver's word).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from symform._format import fmt, fmt_quantity, format_pairs
from symform.errors import CertificateError, InputTypeError

__all__ = ["Certificate", "SpeedEnvelope", "InvalidCertificateError", "fmt", "TIMING_KEYS"]

#: Extras that are wall-clock measurements: shown by ``format_table`` but left out of
#: ``to_dict`` so that the JSON of the same inputs is byte-identical.
TIMING_KEYS = frozenset({"solve_seconds", "exact_seconds"})

#: Extras the table shows (key, label, unit); everything else (P, per-block eigenvalues, the
#: verification's numbers) is in the JSON only.
TABLE_EXTRAS = (
    ("model", "model", ""),
    ("speed", "design speed", "m/s"),
    ("topology", "topology", ""),
    ("n_followers", "followers", ""),
    ("n_states", "states", ""),
    ("verification", "verification", ""),
    ("transient_bound", "transient bound", ""),
    ("max_cross_track_offset", "certified cross-track offset", "m"),
    ("max_heading_error_deg", "certified heading error", "deg"),
    ("spectral_bound", "spectral bound", "1/s"),
    ("max_real_eigenvalue", "max Re(lambda)", "1/s"),
    ("solver", "LMI solver", ""),
    ("lmi_solves", "LMI solves", ""),
    ("solve_seconds", "solve time", "s"),
)

#: keys of :attr:`SpeedEnvelope.between_grid` and :attr:`SpeedEnvelope.search` in the JSON
BETWEEN_KEYS = ("between_grid_points", "curvature_bound", "interpolation_error_bound",
                "min_residual_eig", "between_grid_check", "between_grid",
                "between_grid_reason")
SEARCH_KEYS = ("speed_search_range", "search_basis", "largest_speed_interval",
               "speed_interval_limit", "largest_heading_deg", "heading_limit",
               "heading_search_speeds")
ENVELOPE_KEYS = frozenset(("envelope", "speed_envelope", "headings_deg", "design_speed",
                           "lateral_separation", "affine_in_speed") + BETWEEN_KEYS + SEARCH_KEYS)


class InvalidCertificateError(CertificateError, ValueError):
    """A :class:`Certificate` was built with contradictory fields (a programming error)."""


def _pair(value: Any) -> tuple[float, float] | None:
    return None if value is None else (float(value[0]), float(value[-1]))


@dataclass(frozen=True)
class SpeedEnvelope:
    """The operating envelope of a robust certificate (``certify_spec_robust``).

    Attributes
    ----------
    speed : (float, float)
        Speed range of the certified grid (m/s).
    heading_deg : (float, float) or None
        Smallest and largest relative path heading of the grid (deg).
    status : {"proven", "grid-only", "not certified"}
        ``proven``: the certificate implies every speed of the range (a single speed, a
        closed loop affine in the speed, or polynomial in it: the convex-hull proof of
        :mod:`symform.certify.envelope`) and, for a heading range, every relative heading
        of it (the speed x heading box proof of :func:`symform.certify.envelope.prove_envelope`);
        ``grid-only``: proven at the grid points, in between at most by the interpolation
        bound of :attr:`between_grid` (which rests on an estimated curvature).
    design_speed : float
        The speed the gains were designed at (m/s).
    headings : tuple of float
        Every relative heading of the grid (deg).
    lateral_separation : float
        ``dbar_y`` of Eq 10's rotation term (m).
    affine_in_speed : bool
        Whether the closed loop is affine in the speed on the range.
    between_grid : dict
        The interpolation bound (``between_grid``, ``between_grid_check``,
        ``between_grid_reason``, ``between_grid_points``, ``curvature_bound``, ...);
        ``between_grid == "proven"`` (points = hull vertices) when the hull proof holds.
    search : dict
        The envelope searches (``largest_speed_interval``, ``largest_heading_deg``, their
        limits and search ranges); empty when not searched.
    """

    speed: tuple[float, float]
    heading_deg: tuple[float, float] | None
    status: str
    design_speed: float
    headings: tuple[float, ...] = ()
    lateral_separation: float = 0.0
    affine_in_speed: bool = False
    between_grid: dict[str, Any] = field(default_factory=dict)
    search: dict[str, Any] = field(default_factory=dict)

    @property
    def largest_speed_interval(self) -> tuple[float, float] | None:
        """Largest certified speed interval around the design speed (m/s), if searched."""
        return _pair(self.search.get("largest_speed_interval"))

    @property
    def largest_heading_deg(self) -> float | None:
        """Largest certified relative heading (deg), if searched."""
        value = self.search.get("largest_heading_deg")
        return None if value is None else float(value)

    def replace(self, **changes: Any) -> SpeedEnvelope:
        """A copy with ``changes`` applied."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The contract's ``envelope`` entry: ``speed``, ``heading_deg``, ``status``."""
        return {"speed": list(self.speed),
                "heading_deg": None if self.heading_deg is None else list(self.heading_deg),
                "status": self.status}

    def flat_dict(self) -> dict[str, Any]:
        """The envelope's numbers under the certificate's JSON keys (``speed_envelope``,
        ``headings_deg``, ``between_grid``, ``largest_speed_interval``, ...)."""
        out: dict[str, Any] = {
            "speed_envelope": list(self.speed),
            "headings_deg": list(self.headings),
            "design_speed": self.design_speed,
            "lateral_separation": self.lateral_separation,
            "affine_in_speed": self.affine_in_speed,
        }
        out.update(self.between_grid)
        out.update(self.search)
        return out

    @classmethod
    def from_flat(cls, data: dict[str, Any]) -> SpeedEnvelope | None:
        """Rebuild from a certificate's JSON (``None`` when it has no envelope)."""
        if "speed_envelope" not in data:
            return None
        status = (data.get("envelope") or {}).get("status", "grid-only")
        headings = tuple(float(h) for h in data.get("headings_deg") or ())
        return cls(_pair(data["speed_envelope"]), _pair(headings) if headings else None,
                   str(status), float(data.get("design_speed", 0.0)), headings,
                   float(data.get("lateral_separation", 0.0)),
                   bool(data.get("affine_in_speed", False)),
                   {k: data[k] for k in BETWEEN_KEYS if k in data},
                   {k: data[k] for k in SEARCH_KEYS if k in data})

    def table_rows(self) -> list[tuple[str, str]]:
        """``(label, text)`` lines for :meth:`Certificate.format_table`."""
        lo, hi = self.speed
        rows = [("speed envelope", f"{fmt(lo)} to {fmt(hi)} m/s ({self.status})")]
        if self.heading_deg is not None and self.heading_deg != (0.0, 0.0):
            rows.append(("relative heading",
                         f"{fmt(self.heading_deg[0])} to {fmt(self.heading_deg[1])} deg"))
        if "largest_speed_interval" in self.search:
            iv = self.largest_speed_interval
            rows.append(("largest interval",
                         "none" if iv is None else f"{fmt(iv[0])} to {fmt(iv[1])} m/s"))
        if "largest_heading_deg" in self.search:
            h = self.largest_heading_deg
            rows.append(("largest heading", "none" if h is None else f"+-{fmt(h)} deg"))
        return rows


@dataclass(frozen=True)
class Certificate:
    """A (possibly negative) answer to "is this closed-loop fleet exponentially stable?".

    Attributes
    ----------
    certified : bool
        True only if a Lyapunov certificate was found *and* passed the independent check.
    method : str
        ``"monolithic"``, ``"composite"``, ``"robust"`` or ``"region"``. ``extras`` add
        ``verification`` (``"exact"``: proved in rational arithmetic by
        :mod:`symform.certify.exact`; ``"float"``: only the float check ran, ``exact_reason``
        says why) and ``transient_bound`` (``sqrt(cond P)`` in original coordinates).
    decay_rate : float or None
        Certified exponential decay rate alpha (1/s): ``V_dot <= -2 alpha V``. None when
        nothing is certified.
    verified : bool
        The numpy/scipy re-check of the returned matrices passed.
    reason : str
        One line: why it is (or is not) certified.
    P : numpy.ndarray or None
        The dense Lyapunov matrix (monolithic), else None.
    blocks : dict
        Structured certificates: ``P0`` (leader), ``a0`` (leader weight), ``P_followers``
        (one matrix per distinct follower type), ``weights`` description, per topology.
    checks : dict
        The numbers the verification computed (margins, eigenvalue extremes, sizes).
    extras : dict
        Method-specific results (timings, solver name, sizes).
    envelope : SpeedEnvelope or None
        The operating envelope of a robust certificate of a spec.

    Build one with :meth:`proven` (a verified certificate) or :meth:`not_certified`;
    change one with :meth:`replace`, :meth:`revoked`, :meth:`with_extras`.
    """

    certified: bool
    method: str
    decay_rate: float | None
    verified: bool
    reason: str
    P: np.ndarray | None = None
    blocks: dict[str, Any] = field(default_factory=dict)
    checks: dict[str, Any] = field(default_factory=dict)
    extras: dict[str, Any] = field(default_factory=dict)
    envelope: SpeedEnvelope | None = None

    def __post_init__(self) -> None:
        # Frozen: the verdict fields can only change through dataclasses.replace (or the
        # named constructors below), which runs this check again.
        if self.certified is not True and self.certified is not False:
            object.__setattr__(self, "certified", bool(self.certified))
        if self.certified:
            if not self.verified:
                raise InvalidCertificateError(
                    "a certificate cannot be certified without being verified")
            rate = self.decay_rate
            if rate is None or not math.isfinite(float(rate)) or not float(rate) > 0:
                raise InvalidCertificateError(
                    f"a certificate cannot be certified with decay rate {rate!r}: stability "
                    "needs a verified decay rate > 0")
            object.__setattr__(self, "decay_rate", float(rate))
        else:
            object.__setattr__(self, "decay_rate", None)
        if "\n" in self.reason or "\r" in self.reason:
            object.__setattr__(self, "reason", " ".join(self.reason.split()))

    @classmethod
    def not_certified(cls, method: str, reason: str, **fields: Any) -> Certificate:
        """A negative answer (``certified = verified = False``, no decay rate)."""
        return cls(certified=False, method=method, decay_rate=None, verified=False,
                   reason=reason, **fields)

    @classmethod
    def proven(cls, method: str, decay_rate: float, reason: str, **fields: Any) -> Certificate:
        """A verified certificate of ``decay_rate`` (1/s, ``> 0``).

        Only for matrices that passed the independent check of
        :mod:`symform.certify.verify`; a decay rate that is not ``> 0`` raises
        :class:`InvalidCertificateError`.
        """
        return cls(certified=True, method=method, decay_rate=decay_rate, verified=True,
                   reason=reason, **fields)

    def replace(self, **changes: Any) -> Certificate:
        """A copy with ``changes`` applied; the consistency checks run again."""
        return dataclasses.replace(self, **changes)

    def revoked(self, reason: str) -> Certificate:
        """This certificate withdrawn: not certified, not verified, ``reason`` says why."""
        return self.replace(certified=False, verified=False, decay_rate=None, reason=reason)

    def with_warnings(self, texts: list[str]) -> Certificate:
        """Record warnings raised during the computation (``extras["warnings"]``); a
        negative certificate also names them in its reason."""
        out = self.with_extras(warnings=list(texts))
        if self.certified or not texts:
            return out
        return out.replace(reason=f"{self.reason} (warnings: {'; '.join(texts)})")

    def with_extras(self, **items: Any) -> Certificate:
        """A copy with ``items`` added to (or replacing entries of) :attr:`extras`."""
        return self.replace(extras={**self.extras, **items})

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: the contract keys plus ``checks`` and the extras."""
        out: dict[str, Any] = {
            "certified": bool(self.certified),
            "method": self.method,
            "decay_rate": None if self.decay_rate is None else float(self.decay_rate),
            "verified": bool(self.verified),
            "reason": self.reason,
            "checks": dict(self.checks),
        }
        out.update({k: v for k, v in self.extras.items() if k not in TIMING_KEYS})
        if self.envelope is not None:
            out["envelope"] = self.envelope.to_dict()
            out.update(self.envelope.flat_dict())
        if self.certified:
            out["lyapunov"] = self._lyapunov_dict()
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Certificate:
        """Rebuild a certificate from :meth:`to_dict` output (e.g. the CLI's ``--json``).

        The consistency checks of the constructor run: a dict claiming ``certified`` without
        ``verified`` or without a decay rate ``> 0`` is refused. Only the dense ``P`` of the
        ``lyapunov`` entry is restored; everything else unknown goes to ``extras``.
        """
        if not isinstance(data, dict):
            raise InvalidCertificateError(
                f"a certificate dict is needed, got {type(data).__name__}")
        missing = [k for k in ("certified", "method", "verified", "reason") if k not in data]
        if missing:
            raise InvalidCertificateError(
                f"certificate dict lacks {', '.join(missing)}; pass the output of to_dict()")
        known = {"certified", "method", "decay_rate", "verified", "reason", "checks",
                 "lyapunov"} | ENVELOPE_KEYS
        lyap = data.get("lyapunov") or {}
        P = np.asarray(lyap["P"], dtype=float) if isinstance(lyap, dict) and "P" in lyap \
            else None
        return cls(certified=bool(data["certified"]), method=str(data["method"]),
                   decay_rate=data.get("decay_rate"), verified=bool(data["verified"]),
                   reason=str(data["reason"]), P=P, blocks=_blocks_from_lyapunov(lyap),
                   checks=dict(data.get("checks") or {}),
                   extras={k: v for k, v in data.items() if k not in known},
                   envelope=SpeedEnvelope.from_flat(data))

    def _lyapunov_dict(self) -> dict[str, Any]:
        """The certificate itself, small enough to hand over: dense P up to 200 states, else
        the per-vehicle blocks and weights (a reviewer can re-check it with numpy)."""
        if self.P is not None:
            return {"P": self.P} if self.P.shape[0] <= 200 else {"P_shape": list(self.P.shape)}
        b = self.blocks
        out: dict[str, Any] = {}
        if "P0" in b:
            out["P0"] = b["P0"]
            out["a0"] = b.get("a0")
            out["P_followers"] = {str(k): v for k, v in b.get("P_followers", {}).items()}
        if "ratio" in b:
            out["weight_ratio"] = b["ratio"]
        if "weights" in b and len(b["weights"]) <= 1000:
            out["weights"] = b["weights"]
        return out

    def format_table(self) -> str:
        """Readable summary: the verdict, method, decay rate and verification (with units),
        the fleet and, for a robust certificate, its envelope. The Lyapunov matrices and
        the verification's numbers are in :meth:`to_dict` only."""
        verdict = "CERTIFIED" if self.certified else "NOT CERTIFIED"
        rows: list[tuple[str, str]] = [
            ("method", self.method),
            ("decay rate alpha", fmt_quantity(self.decay_rate, "1/s")),
            ("verified", "yes" if self.verified else "no"),
            ("reason", self.reason),
        ]
        for key, label, unit in TABLE_EXTRAS:
            value = self.extras.get(key)
            if value is None:
                continue
            if isinstance(value, (bool, np.bool_)) or not isinstance(
                    value, (int, float, np.integer, np.floating)):
                rows.append((label, str(value)))
            elif isinstance(value, (int, np.integer)):
                rows.append((label, f"{int(value):,}" if key != "n_followers" else str(value)))
            else:
                rows.append((label, fmt_quantity(value, unit, 4 if key == "solve_seconds"
                                                 else 6)))
        if self.envelope is not None:
            rows += self.envelope.table_rows()
        warnings = self.extras.get("warnings")
        if warnings:
            rows.append(("warnings", "; ".join(str(w) for w in warnings)))
        return format_pairs(rows, title=f"stability certificate ({self.method}): {verdict}")

    @classmethod
    def from_json(cls, text: str | os.PathLike) -> Certificate:
        """:meth:`from_dict` of JSON text (the CLI's ``certify --json``), or of the JSON file
        at ``text`` when it is a path; ``from_json(c.to_json()).to_dict()`` equals
        ``c.to_dict()`` up to JSON's types (lists for arrays)."""
        from symform._files import read_text_file

        if isinstance(text, os.PathLike):
            text = read_text_file(text, what="certificate JSON file", error=CertificateError)
        elif not isinstance(text, str):
            raise InputTypeError(f"Certificate.from_json needs JSON text or a path, got "
                                 f"{type(text).__name__}")
        try:
            data = json.loads(text)
        except (ValueError, RecursionError) as exc:
            message = " ".join(str(exc).split())[:120]
            raise InvalidCertificateError(f"certificate JSON is not valid: {message}") from None
        return cls.from_dict(data)

    def to_json(self) -> str:
        """:meth:`to_dict` as deterministic JSON text (sorted keys, arrays as lists)."""
        from symform._jsonutil import dumps

        return dumps(self.to_dict())

    def __repr__(self) -> str:
        verdict = "CERTIFIED" if self.certified else "NOT CERTIFIED"
        rate = (f", decay rate {fmt_quantity(self.decay_rate, '1/s', 4)}"
                if self.decay_rate is not None else "")
        return (f"<Certificate {self.method}: {verdict}{rate}, "
                f"{'verified' if self.verified else 'not verified'}>")

    def _repr_html_(self) -> str:
        """Jupyter: the rows of :meth:`format_table` as an HTML table."""
        from symform._html import html_pairs

        title, *lines = self.format_table().splitlines()
        rows = [tuple(part.strip() for part in line.split(":", 1)) for line in lines
                if ":" in line]
        return html_pairs(rows, caption=title)


def _blocks_from_lyapunov(lyap: Any) -> dict[str, Any]:
    """The structured certificate (:attr:`Certificate.blocks`) of a ``lyapunov`` JSON entry,
    so that a composite or robust certificate survives ``to_dict``/``from_dict``."""
    if not isinstance(lyap, dict) or "P0" not in lyap:
        return {}
    out: dict[str, Any] = {"P0": np.asarray(lyap["P0"], dtype=float),
                           "a0": None if lyap.get("a0") is None else float(lyap["a0"])}
    out["P_followers"] = {int(k) if str(k).lstrip("-").isdigit() else k:
                          np.asarray(v, dtype=float)
                          for k, v in (lyap.get("P_followers") or {}).items()}
    if "weight_ratio" in lyap:
        out["ratio"] = float(lyap["weight_ratio"])
    if "weights" in lyap:
        out["weights"] = lyap["weights"]
    return out
