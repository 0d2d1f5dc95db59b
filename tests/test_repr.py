"""Concise reprs and escaped ``_repr_html_`` tables of the result objects (Jupyter)."""

from __future__ import annotations

import re
from html.parser import HTMLParser

import numpy as np
import pytest

from symform.certify import ClosedLoopFleet, certify
from symform.fleet import Fleet, design, paper_leader_follower
from symform.numeric.trim import Trim
from symform.sim.result import SimulationResult
from tests.sim.test_result_io import synthetic_result


class _Checker(HTMLParser):
    """Balanced tags, and the text of every cell."""

    VOID = {"br", "hr", "img", "meta"}

    def __init__(self):
        super().__init__()
        self.stack: list[str] = []
        self.text: list[str] = []
        self.tags: set[str] = set()

    def handle_starttag(self, tag, attrs):
        self.tags.add(tag)
        if tag not in self.VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        assert self.stack and self.stack[-1] == tag, f"unbalanced </{tag}> in {self.stack}"
        self.stack.pop()

    def handle_data(self, data):
        self.text.append(data)


def parse_html(text: str) -> _Checker:
    checker = _Checker()
    checker.feed(text)
    checker.close()
    assert not checker.stack, f"unclosed tags {checker.stack}"
    assert "table" in checker.tags and "td" in checker.tags | checker.tags
    return checker


@pytest.fixture(scope="module")
def paper():
    lead, fol = paper_leader_follower()
    fleet = Fleet.leader_follower(lead, fol, 2)
    return lead, fleet, design(fleet)


@pytest.fixture(scope="module")
def certificate():
    rng = np.random.default_rng(0)
    L = rng.normal(size=(3, 3))
    L -= (np.max(np.linalg.eigvals(L).real) + 0.4) * np.eye(3)
    F = rng.normal(size=(4, 4))
    F -= (np.max(np.linalg.eigvals(F).real) + 0.3) * np.eye(4)
    E = np.zeros((4, 3))
    E[-1, 0] = 1.0
    return certify(ClosedLoopFleet.from_blocks(L, [F] * 2, [(-1, E)] * 2), method="composite")


def objects(paper, certificate):
    lead, fleet, d = paper
    return {"Trim": lead.trim, "LinearModel": lead, "Fleet": fleet, "Design": d,
            "Certificate": certificate, "SimulationResult": synthetic_result()}


@pytest.mark.parametrize("name", ["Trim", "LinearModel", "Fleet", "Design", "Certificate",
                                  "SimulationResult"])
def test_repr_is_short_and_has_no_raw_arrays(paper, certificate, name):
    text = repr(objects(paper, certificate)[name])
    assert "\n" not in text and len(text) < 160
    assert "array(" not in text and "[[" not in text and " at 0x" not in text
    assert name.split("Result")[0] in text


@pytest.mark.parametrize("name", ["Trim", "LinearModel", "Fleet", "Design", "Certificate",
                                  "SimulationResult"])
def test_repr_html_is_a_balanced_table(paper, certificate, name):
    checker = parse_html(objects(paper, certificate)[name]._repr_html_())
    assert "".join(checker.text).strip()


def test_reprs_say_what_a_user_asked_for(paper, certificate):
    lead, fleet, d = paper
    assert repr(lead.trim) == "<Trim paper-remus-3dof+path u=1.5 m/s residual 0>"
    assert re.fullmatch(r"<Design 2 followers, max Re\(lambda\) = -0\.0829 1/s, stable>",
                        repr(d))
    # The composite's rate depends on its transient-bound trade (issue 13): take it from the
    # certificate, formatted as the repr does (4 significant digits, 1/s).
    assert 0 < certificate.decay_rate < 0.3
    assert repr(certificate) == (f"<Certificate composite: CERTIFIED, decay rate "
                                 f"{certificate.decay_rate:.4g} 1/s, verified>")
    assert "5 states, 2 inputs" in repr(lead) and "u=1.5 m/s" in repr(lead)


def test_html_cells_are_escaped():
    x = np.array([1.5, 8.989099e-26])
    trim = Trim(model="<b>evil & co</b>", states=["u", "v"], inputs=["t"], x=x,
                u=np.array([9.25]), x_dot=np.zeros(2), residual=1e-16, speed=1.5, yaw_rate=0.0,
                dive_angle=0.0, free=["t"], fixed={"u": 1.5}, equations=["u"], solver="newton",
                tol=1e-10)
    html = trim._repr_html_()
    assert "<b>" not in html and "&lt;b&gt;evil &amp; co&lt;/b&gt;" in html
    checker = parse_html(html)
    assert "8.989099e-26" not in html and "0" in checker.text  # below the trim's tolerance
    assert "8.989099e-26" not in trim.format_table()


def test_design_table_labels_gains_and_states_the_sign_convention(paper):
    _, fleet, d = paper
    table = d.format_table()
    lines = table.splitlines()
    header = lines[1].split()
    assert header[:4] == ["leader", "K_0", "(lqr)", "u"] and header[-1] == "d_perp"
    assert lines[2].split()[0] == "thrust" and lines[3].split()[0] == "rudder"
    assert "e_x" in table and "1/s" in table
    assert "u = -K x with K_ctrl = -K" in table and "mu = K zeta" in table
    # the CARE's round-off (~1e-18 against |K| ~ 1) prints as 0, not as -1.525e-18
    assert "e-1" not in table


def test_simulation_html_lists_every_vehicle():
    result = synthetic_result()
    text = "".join(parse_html(result._repr_html_()).text)
    assert all(name in text for name in result.vehicle_names)
    assert isinstance(result, SimulationResult)
