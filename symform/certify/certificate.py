"""The :class:`Certificate` result object returned by every certify method.

A certificate is a Lyapunov function ``V(zeta) = zeta^T P zeta`` for the closed loop
``zeta_dot = F_c zeta`` (Eq 17) with ``V_dot <= -2 alpha V``; ``alpha`` is the certified
decay rate. ``certified`` is only ever true when the independent numpy/scipy check of
:mod:`symform.certify.verify` passed on the returned ``P`` (never on the solver's word).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from symform.errors import CertificateError

__all__ = ["Certificate", "InvalidCertificateError", "fmt", "TIMING_KEYS"]

#: Extras that are wall-clock measurements: shown by ``format_table`` but left out of
#: ``to_dict`` so that the JSON of the same inputs is byte-identical.
TIMING_KEYS = frozenset({"solve_seconds"})


class InvalidCertificateError(CertificateError, ValueError):
    """A :class:`Certificate` was built with contradictory fields (a programming error)."""


def fmt(value: float | None, digits: int = 6) -> str:
    """Float formatting used in tables and reports (``None`` -> ``-``).

    ``digits`` significant digits; a nonzero value never prints as ``0`` and keeps its sign
    (``%g`` switches to an exponent for small magnitudes; ``repr`` is the fallback).
    """
    if value is None:
        return "-"
    value = float(value)
    if value == 0.0:
        return "0"  # also -0.0: no sign on an exact zero
    text = f"{value:.{max(int(digits), 1)}g}"
    if float(text) == 0.0 or (float(text) > 0) != (value > 0):  # pragma: no cover - defensive
        text = repr(value)
    return text


@dataclass(frozen=True)
class Certificate:
    """A (possibly negative) answer to "is this closed-loop fleet exponentially stable?".

    Attributes
    ----------
    certified : bool
        True only if a Lyapunov certificate was found *and* passed the independent check.
    method : str
        ``"monolithic"``, ``"composite"`` or ``"robust"``.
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
        Method-specific results (robust envelope, timings, solver name).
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
        return cls(False, method, None, False, reason, **fields)

    def replace(self, **changes: Any) -> Certificate:
        """A copy with ``changes`` applied; the consistency checks run again."""
        return dataclasses.replace(self, **changes)

    def revoked(self, reason: str) -> Certificate:
        """This certificate withdrawn: not certified, not verified, ``reason`` says why."""
        return self.replace(certified=False, verified=False, decay_rate=None, reason=reason)

    def with_warnings(self, texts: list[str]) -> Certificate:
        """Record warnings raised during the computation (``extras["warnings"]``); a
        negative certificate also names them in its reason."""
        self.extras["warnings"] = list(texts)
        if self.certified or not texts:
            return self
        return self.replace(reason=f"{self.reason} (warnings: {'; '.join(texts)})")

    @property
    def P_blocks(self) -> dict[str, Any]:
        """Alias of :attr:`blocks` (the per-vehicle Lyapunov matrices)."""
        return self.blocks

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
                 "lyapunov"}
        lyap = data.get("lyapunov") or {}
        P = np.asarray(lyap["P"], dtype=float) if isinstance(lyap, dict) and "P" in lyap \
            else None
        return cls(bool(data["certified"]), str(data["method"]), data.get("decay_rate"),
                   bool(data["verified"]), str(data["reason"]), P=P,
                   checks=dict(data.get("checks") or {}),
                   extras={k: v for k, v in data.items() if k not in known})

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
        """Readable multi-line summary."""
        verdict = "CERTIFIED" if self.certified else "NOT CERTIFIED"
        lines = [
            f"stability certificate ({self.method}): {verdict}",
            f"  decay rate alpha : {fmt(self.decay_rate)} 1/s",
            f"  verified         : {'yes' if self.verified else 'no'}",
            f"  reason           : {self.reason}",
        ]
        for key in sorted(self.checks):
            value = self.checks[key]
            text = fmt(value) if isinstance(value, float) else str(value)
            lines.append(f"  {key:<17}: {text}")
        for key in sorted(self.extras):
            value = self.extras[key]
            if isinstance(value, dict):
                continue
            if isinstance(value, (tuple, np.ndarray)):
                value = np.asarray(value).tolist()
            if isinstance(value, list):
                if not value or len(value) > 6:
                    continue
                text = "[" + ", ".join(fmt(v) if isinstance(v, float) else str(v)
                                       for v in value) + "]"
            else:
                text = fmt(value) if isinstance(value, float) else str(value)
            lines.append(f"  {key:<17}: {text}")
        return "\n".join(lines)
