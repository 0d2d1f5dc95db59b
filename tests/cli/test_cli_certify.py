"""``symform certify``: contract JSON keys, methods, honest errors."""

import json

import pytest

from symform import cli

CONTRACT = {"certified", "method", "decay_rate", "verified", "reason"}


def run(capsys, *argv):
    status = cli.main(["certify", *argv])
    out = capsys.readouterr()
    return status, out.out, out.err


@pytest.mark.parametrize("argv,method", [
    ([], "monolithic"),
    (["--followers", "1000"], "composite"),
    (["--method", "composite", "--topology", "chain", "--followers", "5"], "composite"),
])
def test_json_has_contract_keys(capsys, argv, method):
    status, out, _ = run(capsys, *argv, "--json")
    assert status == 0
    data = json.loads(out)
    assert CONTRACT <= set(data)
    assert data["method"] == method
    assert data["certified"] is True and data["verified"] is True
    assert isinstance(data["decay_rate"], float) and data["decay_rate"] > 0


def test_json_is_deterministic(capsys):
    first = run(capsys, "--json")[1]
    assert run(capsys, "--json")[1] == first


def test_table_output(capsys):
    status, out, _ = run(capsys, "--followers", "3", "--method", "composite")
    assert status == 0 and "CERTIFIED" in out and "decay rate" in out


def test_not_certified_is_reported_not_raised(capsys, tmp_path):
    spec = tmp_path / "bad.toml"
    # Explicit gains with positive surge feedback: the leader is unstable.
    spec.write_text(
        "[fleet]\nfollowers = 2\n[design]\n"
        "leader_gain = [[40, 0, 0, 0, 0], [0, -1.27, 1.46, 3.04, 1.0]]\n"
        "follower_gain = [[-2.49, 0, 0, 0, 0, 1.0], [0, -1.27, 1.46, 3.04, 1.0, 0]]\n")
    status, out, _ = run(capsys, "--spec", str(spec), "--json")
    assert status == 0
    data = json.loads(out)
    assert data["certified"] is False and data["verified"] is False
    assert data["decay_rate"] is None and data["reason"]


def test_bad_method_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["certify", "--method", "magic"])
    assert exc.value.code == 2


def test_json_certificate_can_be_rechecked_by_a_reviewer(capsys):
    import numpy as np

    from symform.fleet.spec import FleetSpec

    data = json.loads(run(capsys, "--json")[1])
    P = np.array(data["lyapunov"]["P"])
    Fc = FleetSpec.from_cli(spec_path=None, followers=2, measure_distance=None,
                            topology=None).design().closed_loop.Fc.toarray()
    alpha = data["decay_rate"]
    assert np.linalg.eigvalsh(P)[0] > 0
    assert np.linalg.eigvalsh(Fc.T @ P + P @ Fc + 2 * alpha * P)[-1] < 0
    # With the stated margin, in the state units the certificate was verified in.
    from symform.certify import check_dense

    S = np.array(data.get("state_scaling", np.ones(len(P))))
    assert check_dense(Fc * (S[None, :] / S[:, None]), P * np.outer(S, S), alpha).ok


@pytest.mark.slow
def test_robust_envelope_by_interval_arithmetic(capsys):
    status, out, _ = run(capsys, "--method", "robust", "--envelope-proof", "interval",
                         "--json")
    assert status == 0
    data = json.loads(out)
    assert data["certified"] and data["envelope"]["status"] == "proven"
    assert "interval arithmetic" in data["envelope_proof_reason"]
    assert 0 < data["decay_rate"] < data["grid_decay_rate"]
