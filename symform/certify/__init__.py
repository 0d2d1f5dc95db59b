"""symform certify layer: LMI stability certificates of the closed-loop fleet (Eq 17).

* :func:`certify` / :func:`certify_spec` - the entry points (``symform certify``):
  ``method="monolithic"`` (one dense P, cvxpy + clarabel), ``"composite"`` (per-vehicle
  Lyapunov matrices joined through the lower-block-triangular coupling; any fleet size),
  ``"robust"`` (one Lyapunov function over a speed / relative-heading envelope, proved on
  the whole speed interval by :mod:`symform.certify.envelope` when the loop is polynomial
  in the speed), ``"region"`` (a certified region of attraction of one vehicle's nonlinear
  loop, :mod:`symform.certify.region`), ``"auto"``.
* :mod:`symform.certify.exact` - the exact rational proof (Bareiss ``LDL^T``) behind
  ``verification: "exact"``, and the transient bound ``sqrt(cond P)``.
* :func:`l2_gain`, :func:`string_stability` - bounded-real-lemma gains from the leader's speed
  to the formation errors and along a chain.
* :mod:`symform.certify.verify` - the independent numpy/scipy re-check every certificate
  passes before ``certified`` is true.

Every function takes the fleet layer's :class:`~symform.fleet.closed_loop.ClosedLoopFleet`
(``design(fleet).closed_loop``, or ``ClosedLoopFleet.from_blocks`` / ``.identical`` for numpy
blocks) or a ``Design``; results are frozen :class:`Certificate` objects built by
``Certificate.proven`` / ``Certificate.not_certified``, a robust one with its
:class:`SpeedEnvelope`.
"""

from __future__ import annotations

from symform.certify.api import AUTO_MONOLITHIC_MAX_STATES, METHODS, certify, certify_spec
from symform.certify.certificate import Certificate, SpeedEnvelope
from symform.certify.composite import certify_composite
from symform.certify.envelope import prove_speed_envelope
from symform.certify.exact import prove_dense, transient_bound
from symform.certify.heading import heading_coupling
from symform.certify.l2 import L2GainResult, brl_gain, hinf_norm, l2_gain, string_stability
from symform.certify.monolithic import certify_monolithic
from symform.certify.region import certify_region, region_boundary
from symform.certify.robust import (
    EnvelopeBuilder,
    certify_robust,
    certify_spec_robust,
    common_lyapunov,
)
from symform.certify.verify import MARGIN, check_dense, decay_rate_from_P
from symform.fleet.closed_loop import ClosedLoopFleet

__all__ = [
    "AUTO_MONOLITHIC_MAX_STATES",
    "METHODS",
    "MARGIN",
    "Certificate",
    "SpeedEnvelope",
    "ClosedLoopFleet",
    "certify",
    "certify_spec",
    "certify_monolithic",
    "certify_composite",
    "certify_robust",
    "certify_spec_robust",
    "certify_region",
    "region_boundary",
    "prove_speed_envelope",
    "prove_dense",
    "transient_bound",
    "common_lyapunov",
    "EnvelopeBuilder",
    "heading_coupling",
    "l2_gain",
    "string_stability",
    "brl_gain",
    "hinf_norm",
    "L2GainResult",
    "check_dense",
    "decay_rate_from_P",
]
