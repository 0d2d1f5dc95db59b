"""The robust envelope proved on a speed x relative-heading box (issue 13, point 2)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sla

from symform.certify import EnvelopeBuilder, certify_spec_robust
from symform.certify.certificate import Certificate
from symform.certify.envelope import arc_vertices, heading_dependence, prove_envelope

from .conftest import spec


def test_sympy_shows_eq_10_affine_in_cos_and_sin():
    ok, basis = heading_dependence()
    assert ok, basis


@pytest.mark.parametrize("a, b", [(-0.5, 0.5), (0.2, 1.7), (-math.pi, -math.pi / 2),
                                  (2.0, 2.0 + 1e-3)])
def test_arc_lies_in_its_tangent_triangle(a, b):
    V = np.array(arc_vertices(a, b))
    T = np.vstack([V.T, np.ones(3)])
    for t in np.linspace(a, b, 41):
        lam = np.linalg.solve(T, [math.cos(t), math.sin(t), 1.0])
        assert np.all(lam >= -1e-9), (t, lam)
    # tight: the tangent corner is on the bisector at 1 / cos(w / 2)
    assert np.hypot(*V[2]) == pytest.approx(1 / math.cos((b - a) / 2))


@pytest.fixture(scope="module")
def proven():
    cert = certify_spec_robust(spec(2), search=False, headings_deg=[-30.0, 0.0, 30.0])
    return cert


def test_paper_star_heading_box_is_proven(proven):
    assert proven.certified and proven.envelope.status == "proven"
    assert proven.to_dict()["envelope"] == {"speed": [1.0, 2.0], "heading_deg": [-30.0, 30.0],
                                            "status": "proven"}
    assert proven.extras["verification"] == "exact"
    assert "proven on the whole box" in proven.extras["envelope_proof_reason"]
    again = Certificate.from_json(proven.to_json())
    assert again.certified and again.envelope == proven.envelope


def test_box_certificate_holds_off_grid(proven):
    """Dense eigen-solve and the float Lyapunov inequality with the common P at random
    (s, dpsi) in the box, none of them a vertex or a grid point."""
    b, alpha = proven.blocks, proven.decay_rate
    env = EnvelopeBuilder(spec(2))
    rng = np.random.default_rng(7)
    for s, h in zip(rng.uniform(1.0, 2.0, 12), rng.uniform(-30.0, 30.0, 12)):
        fleet = env.blocks(float(s), math.radians(h))
        F = fleet.dense()
        assert np.max(np.linalg.eigvals(F).real) < -alpha + 1e-9, (s, h)
        P = sla.block_diag(b["a0"] * b["P0"],
                           *[b["P_followers"][int(r)] for r in fleet.representatives])
        R = -(F.T @ P + P @ F + 2 * alpha * P)
        worst = np.linalg.eigvalsh(0.5 * (R + R.T))[0]
        assert worst > -1e-9 * np.max(np.abs(R)), (s, h, worst)


class _Destabilized(EnvelopeBuilder):
    """The paper's gains with a follower term ``g (1 - cos dpsi) I``: stable near
    ``dpsi = 0``, unstable beyond ~20 deg, still affine in ``(cos, sin)``."""

    def _follower(self, kind, speed, heading):
        F, E0, Ef, states = super()._follower(kind, speed, heading)
        return F + 1.0 * (1 - math.cos(heading)) * np.eye(F.shape[0]), E0, Ef, states


def test_destabilizing_heading_range_is_never_proven():
    env = _Destabilized(spec(2))
    unstable = env.blocks(1.5, math.radians(50.0)).max_real_eigenvalue()
    assert unstable > 0
    cert, info = prove_envelope(env, 1.0, 2.0, -math.radians(60), math.radians(60))
    assert cert is None and "no common Lyapunov function" in info["envelope_proof_reason"]
    # the same builder proves a narrow range: the refusal above is not vacuous
    cert, _ = prove_envelope(env, 1.0, 2.0, -math.radians(3), math.radians(3))
    assert cert is not None and cert.certified


def test_non_trig_heading_dependence_is_not_proven():
    class _Squared(EnvelopeBuilder):
        def _follower(self, kind, speed, heading):
            F, E0, Ef, states = super()._follower(kind, speed, heading)
            return F - 0.01 * heading ** 2 * np.eye(F.shape[0]), E0, Ef, states

    cert, info = prove_envelope(_Squared(spec(2)), 1.0, 2.0, -0.5, 0.5)
    assert cert is None and "deviate from the model bilinear" in info["envelope_proof_reason"]
