"""``symform fleet``, ``fixed-modes`` and ``design``: JSON contract, options, one-line errors."""

from __future__ import annotations

import json

import pytest

from symform import cli


def run(capsys, *argv):
    code = cli.main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def run_json(capsys, *argv):
    code, out, err = run(capsys, *argv, "--json")
    assert code == 0, err
    return json.loads(out)


def test_fleet_json_contract(capsys):
    d = run_json(capsys, "fleet")
    assert (d["n_states"], d["n_inputs"], d["n_outputs"]) == (17, 6, 17)
    assert d["lower_block_triangular"] is True
    assert d["state_names"][:6] == ["u_0", "v_0", "r_0", "theta_p_0", "d_perp_0", "u_1"]


@pytest.mark.parametrize("argv, n_states", [
    (("--followers", "5"), 35), (("--no-distance",), 17), (("--topology", "chain"), 17),
])
def test_fleet_options(capsys, argv, n_states):
    d = run_json(capsys, "fleet", *argv)
    assert d["n_states"] == n_states and d["lower_block_triangular"] is True


def test_fleet_table(capsys):
    code, out, _ = run(capsys, "fleet", "--followers", "3", "--topology", "chain")
    assert code == 0 and "topology chain" in out and "lower block triangular: yes" in out


@pytest.mark.parametrize("method", ["auto", "structured", "rank", "random"])
def test_fixed_modes_paper_claims(capsys, method):
    d = run_json(capsys, "fixed-modes", "--method", method)
    assert d["fixed_modes"] == [] and d["method"] == (method if method != "auto" else "structured")
    d = run_json(capsys, "fixed-modes", "--no-distance", "--followers", "3", "--method", method)
    assert d["fixed_modes"] == [[0.0, 0.0]] * 3


def test_fixed_modes_table(capsys):
    code, out, _ = run(capsys, "fixed-modes", "--no-distance")
    assert code == 0 and "x 2" in out and "NOT formation stabilizable" in out


def test_design_json_contract(capsys):
    d = run_json(capsys, "design")
    assert len(d["leader"]["K"]) == 2 and len(d["leader"]["K"][0]) == 5
    assert len(d["follower"]["K"][0]) == 6
    assert len(d["follower"]["closed_loop_eigenvalues"]) == 6
    assert d["fleet_max_real_eigenvalue"] < 0
    again = run_json(capsys, "design")
    assert again == d


def test_design_with_no_distance_and_followers(capsys):
    d = run_json(capsys, "design", "--no-distance", "--followers", "4")
    assert d["fleet_max_real_eigenvalue"] == 0.0 and d["n_followers"] == 4


def test_design_table(capsys):
    code, out, _ = run(capsys, "design", "--followers", "1")
    assert code == 0 and "K_0" in out and "(stable)" in out


def test_spec_file(capsys, tmp_path):
    spec = tmp_path / "f.toml"
    spec.write_text('[fleet]\nfollowers = 3\ntopology = "chain"\n'
                    '[design]\nQ = { leader = "identity", follower = [1, 1, 1, 1, 1, 4] }\n')
    assert run_json(capsys, "fleet", "--spec", str(spec))["n_states"] == 23
    assert run_json(capsys, "fixed-modes", "--spec", str(spec))["fixed_modes"] == []
    d = run_json(capsys, "design", "--spec", str(spec), "--followers", "2")
    assert d["n_followers"] == 2 and d["topology"] == "chain"


@pytest.mark.parametrize("argv, pattern", [
    (("fleet", "--followers", "0"), "followers = 0"),
    (("design", "--followers", "-1"), "followers = -1"),
    (("fleet", "--topology", "ring"), "invalid choice"),
    (("fleet", "--followers", "two"), "expected an integer"),
])
def test_bad_input_exits_2_one_line(capsys, argv, pattern):
    try:
        code, _, err = run(capsys, *argv)
    except SystemExit as exc:  # argparse usage errors
        code, err = exc.code, capsys.readouterr().err
    assert code == 2
    assert err.startswith("error: ") and err.count("\n") == 1 and pattern in err


@pytest.mark.parametrize("text, pattern", [
    ("[fleet]\nfollowers = 0\n", "followers = 0"),
    ("[fleet]\ntopology = \"ring\"\n", "unknown topology"),
    ("[fleet]\nwingmen = 2\n", "unknown key 'wingmen'"),
    ("[fleet\n", "malformed TOML"),
    ("[design]\nQ = [[1, 2], [3]]\n", "Q for the leader has rows of different lengths"),
    ("[design]\nQ = [[1, 0, 0], [0, 1, 0]]\n", "Q for the leader is not square (shape 2x3)"),
    ("[design]\nQ = [1, 1, 1, 1, -1]\n", "Q for the leader is not positive semidefinite"),
    ("[design]\nQ = { follower = [1, 1, 1, 1, 1, -2] }\n",
     "Q for the follower is not positive semidefinite"),
    ("[design]\nR = [[0, 0], [0, 0]]\n", "not positive definite"),
    ("[design]\nR = { follower = [1, -1] }\n", "R for the follower is not positive definite"),
    ("[design]\nfollower_gain = [[1, 2], [3, 4]]\n", "follower_gain has shape 2x2"),
    ("[design]\nleader_gain = [[1, 2, 3]]\n", "leader_gain has shape 1x3 but must be 2x5"),
    ("[design]\nleader_gain = [[1, 2], [3]]\n", "leader_gain is not a numeric matrix"),
])
def test_bad_spec_exits_2_one_line(capsys, tmp_path, text, pattern):
    spec = tmp_path / "bad.toml"
    spec.write_text(text)
    command = "design" if "[design]" in text else "fleet"
    code, _, err = run(capsys, command, "--spec", str(spec))
    assert code == 2 and err.startswith("error: ") and err.count("\n") == 1
    assert pattern in err and str(spec) in err


def test_6dof_spec(capsys, tmp_path):
    """A 6DOF vehicle (remus100): 3D path following, along-track error, stable design."""
    spec = tmp_path / "six.toml"
    spec.write_text('[vehicle]\nmodel = "remus100"\nspeed = 1.5\n')
    d = run_json(capsys, "fleet", "--spec", str(spec))
    assert d["n_states"] == 11 + 2 * 12 and "d_z_2" in d["state_names"]
    assert "e_x_2" in d["state_names"] and "e_z_2" not in d["state_names"]
    assert run_json(capsys, "fixed-modes", "--spec", str(spec))["fixed_modes"] == []
    modes = run_json(capsys, "fixed-modes", "--spec", str(spec), "--no-distance")["fixed_modes"]
    assert modes == [[0.0, 0.0]] * 2
    assert run_json(capsys, "design", "--spec", str(spec))["fleet_max_real_eigenvalue"] < 0


def test_heterogeneous_spec(capsys, tmp_path):
    """[[followers]]: per-follower model/speed/weights through all three commands."""
    spec = tmp_path / "het.toml"
    spec.write_text('[fleet]\ntopology = "chain"\n'
                    '[[followers]]\nspeed = 1.3\n'
                    '[[followers]]\nmodel = "remus100-3dof"\ncount = 2\nQ = [1, 1, 1, 1, 1, 10]\n')
    d = run_json(capsys, "fleet", "--spec", str(spec))
    assert d["n_followers"] == 3 and d["distinct_followers"] == 2 and d["n_states"] == 23
    d = run_json(capsys, "design", "--spec", str(spec))
    assert [f["members"] for f in d["followers"]] == [[1], [2, 3]]
    assert d["care_solves"] == 3 and d["fleet_max_real_eigenvalue"] < 0
    modes = run_json(capsys, "fixed-modes", "--spec", str(spec), "--no-distance")["fixed_modes"]
    assert modes == [[0.0, 0.0]] * 3
    code, out, _ = run(capsys, "design", "--spec", str(spec))
    assert code == 0 and "follower 1: K" in out and "followers 2, 3: K" in out
    code, out, _ = run(capsys, "fleet", "--spec", str(spec))
    assert code == 0 and "follower 1: states" in out and "followers 2, 3: states" in out
    code, out, _ = run(capsys, "fixed-modes", "--spec", str(spec), "--no-distance")
    assert code == 0 and "followers 2, 3: 0.0000" in out and "x 3" in out
    code, _, err = run(capsys, "fleet", "--spec", str(spec), "--followers", "5")
    assert code == 2 and "does not match the 3 follower(s)" in err and err.count("\n") == 1
