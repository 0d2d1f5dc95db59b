"""The kind of a vehicle comes from its state and input names; vehicles/ is data -> model only."""

from __future__ import annotations

import ast
from pathlib import Path
from types import SimpleNamespace

import pytest

from symform.errors import InputTypeError
from symform.vehicles import degrees_of_freedom, has_stern_plane, is_planar, is_six_dof, load

VEHICLES = Path(__file__).resolve().parents[2] / "symform" / "vehicles"


@pytest.mark.parametrize("name, six, planar, stern", [
    ("remus100", True, False, True),
    ("remus100-3dof", False, True, False),
    ("paper-remus-3dof", False, True, False),
])
def test_builtin_kinds(name, six, planar, stern):
    model = load(name)
    assert (is_six_dof(model), is_planar(model), has_stern_plane(model)) == (six, planar, stern)
    assert degrees_of_freedom(model) == (6 if six else 3)


def test_any_model_with_names_works():
    lin = SimpleNamespace(states=["u", "v", "w", "p", "q", "r"], inputs=("thrust",))
    assert is_six_dof(lin) and not is_planar(lin) and not has_stern_plane(lin)
    assert not is_six_dof(SimpleNamespace(states=["u", "v", "r"], inputs=[]))


@pytest.mark.parametrize("thing", [None, "remus100", SimpleNamespace(states="uvw", inputs=[])])
def test_not_a_model_is_a_type_error(thing):
    with pytest.raises(InputTypeError, match="vehicle model with a list of states"):
        is_six_dof(thing)


def _calls_and_imports(path: Path) -> tuple[set[str], set[str]]:
    tree = ast.parse(path.read_text())
    names, modules = set(), set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute):
            names.add(node.attr)
        elif isinstance(node, ast.Name):
            names.add(node.id)
        elif isinstance(node, ast.ImportFrom):
            modules.add(node.module or "")
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.Import):
            modules.update(a.name for a in node.names)
    return names, modules


def test_vehicles_has_no_numeric_path():
    """vehicles/ turns data into a SymbolicModel and nothing else: no numeric trim or
    linearization of its own, and it imports no layer below it in the data flow."""
    forbidden = {"lambdify", "least_squares", "nsolve", "solve", "jacobians"}
    for path in sorted(VEHICLES.rglob("*.py")):
        names, modules = _calls_and_imports(path)
        assert not names & forbidden, (path.name, names & forbidden)
        lower = {m for m in modules if m.split(".")[:2] in (["symform", "numeric"],
                                                            ["symform", "fleet"],
                                                            ["symform", "sim"],
                                                            ["symform", "certify"])}
        assert not lower and "casadi" not in modules, (path.name, lower)
