"""Fixtures for the certify tests: the paper's designed fleet and small numpy fleets."""

from __future__ import annotations

import numpy as np
import pytest

from symform.certify import ClosedLoopFleet


def spec(followers: int = 2, topology: str = "star"):
    from symform.fleet.spec import FleetSpec

    return FleetSpec.from_cli(spec_path=None, followers=followers, measure_distance=None,
                              topology=topology)


@pytest.fixture(scope="session")
def paper_design():
    return spec(2).design()


def random_hurwitz(rng: np.random.Generator, n: int, shift: float = 0.5) -> np.ndarray:
    """A random matrix moved so that its spectral abscissa is ``-shift``."""
    M = rng.normal(size=(n, n))
    return M - (np.max(np.linalg.eigvals(M).real) + shift) * np.eye(n)


def numpy_star(rng: np.random.Generator, n_followers: int, n0: int = 3, nf: int = 4,
               coupling: float = 1.0) -> ClosedLoopFleet:
    """A star fleet of identical random followers (shared objects, like the fleet layer)."""
    L = random_hurwitz(rng, n0, 0.4)
    F = random_hurwitz(rng, nf, 0.3)
    E = np.zeros((nf, n0))
    E[-1, 0] = coupling
    return ClosedLoopFleet.from_blocks(L, [F] * n_followers, [(-1, E)] * n_followers)
