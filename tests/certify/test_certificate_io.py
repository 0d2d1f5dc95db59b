"""Certificate save and load: the to_dict/from_dict/from_json round trip is exact."""

from __future__ import annotations

import json

import numpy as np
import pytest

from symform._jsonutil import dumps, to_jsonable
from symform.certify import Certificate, ClosedLoopFleet, certify


def _hurwitz(rng, n, shift):
    M = rng.normal(size=(n, n))
    return M - (np.max(np.linalg.eigvals(M).real) + shift) * np.eye(n)


def _fleet(topology: str) -> ClosedLoopFleet:
    rng = np.random.default_rng(0)
    L, F = _hurwitz(rng, 3, 0.4), _hurwitz(rng, 4, 0.3)
    E = np.zeros((4, 3))
    E[-1, 0] = 1.0
    if topology == "star":
        return ClosedLoopFleet.from_blocks(L, [F] * 2, [(-1, E)] * 2)
    E2 = np.zeros((4, 4))
    E2[-1, 0] = 0.5
    return ClosedLoopFleet.from_blocks(L, [F] * 3, [(-1, E), (0, E2), (1, E2)])


@pytest.mark.parametrize("method", ["monolithic", "composite"])
@pytest.mark.parametrize("topology", ["star", "chain"])
def test_round_trip_is_exact(method, topology):
    cert = certify(_fleet(topology), method=method)
    assert cert.certified
    saved = to_jsonable(cert.to_dict())
    again = Certificate.from_dict(json.loads(dumps(cert.to_dict())))
    assert to_jsonable(again.to_dict()) == saved
    from_json = Certificate.from_json(cert.to_json())
    assert to_jsonable(from_json.to_dict()) == saved
    assert from_json.certified and from_json.decay_rate == cert.decay_rate


def test_composite_blocks_come_back():
    cert = certify(_fleet("chain"), method="composite")
    again = Certificate.from_json(cert.to_json())
    np.testing.assert_array_equal(again.blocks["P0"], cert.blocks["P0"])
    assert set(again.blocks["P_followers"]) == set(cert.blocks["P_followers"])
    for k, P in cert.blocks["P_followers"].items():
        np.testing.assert_array_equal(again.blocks["P_followers"][k], P)
    assert again.blocks["ratio"] == cert.blocks["ratio"]


def test_from_json_reads_a_file(tmp_path):
    cert = Certificate.not_certified("composite", "no structured certificate: <reason>")
    path = tmp_path / "cert.json"
    path.write_text(cert.to_json())
    again = Certificate.from_json(path)
    assert again.to_dict() == cert.to_dict() and not again.certified
    assert repr(again) == "<Certificate composite: NOT CERTIFIED, not verified>"
    assert "&lt;reason&gt;" in again._repr_html_()
