"""Per-vehicle blocks of the leader-follower system (Eq 12-13, 27).

A :class:`VehicleBlock` is the leader's ``(A_0, B_0)`` with ``C_0 = I``. A
:class:`FollowerBlock` is one follower's ``(A_i, B_i)`` with its formation error
``e_dot = D_i zeta_i + E_i zeta_source`` and the local output matrices
``C_i1 = I`` and ``C_i2 = I`` (distance measured) or ``0`` (not measured).
Blocks are immutable; identical followers share one block object so that a
fleet of 100,000 holds one set of matrices.

The builders take one linear-vehicle protocol: ``A, B`` and the names ``states``,
``inputs`` (the numeric layer's :class:`~symform.numeric.LinearModel`), plus ``D, E``
(and ``error_states``) for a follower's formation error
(:class:`symform.fleet.vehicle.FollowerModel`); a follower without ``D, E`` gets the
3-axis error of Eq 13.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from functools import cached_property

import numpy as np

from symform.errors import ModelError, SpecError
from symform.fleet.linalg import as_matrix

__all__ = ["VehicleBlock", "FollowerBlock", "leader_block", "follower_block"]

#: velocity state -> name of the formation-error axis it drives (Eq 11)
_AXIS_OF_VELOCITY = {"u": "e_x", "v": "e_y", "w": "e_z"}


def _names(obj, attr: str, count: int, prefix: str) -> tuple[str, ...]:
    names = getattr(obj, attr, None)
    if names is None:
        return tuple(f"{prefix}{k + 1}" for k in range(count))
    names = tuple(str(s) for s in names)
    return names


def _digest(*arrays: np.ndarray, extra: Sequence[str] = ()) -> str:
    h = hashlib.sha1()
    for a in arrays:
        h.update(str(a.shape).encode())
        h.update(np.ascontiguousarray(a).tobytes())
    for s in extra:
        h.update(s.encode())
        h.update(b"\0")
    return h.hexdigest()


class VehicleBlock:
    """The leader's block: ``zeta_0_dot = A zeta_0 + B mu_0``, ``y_0 = zeta_0`` (Eq 24-25).

    Parameters
    ----------
    A, B : ndarray
        State and input matrices.
    states, inputs : sequence of str
        Names (``u v r theta_p d_perp``).
    name : str
        How errors refer to this vehicle.
    """

    def __init__(self, A, B, states: Sequence[str], inputs: Sequence[str], name: str = "leader"):
        A = as_matrix(A, f"{name} A")
        if A.shape[0] != A.shape[1]:
            raise ModelError(f"{name} A must be square, got shape {A.shape}")
        n = A.shape[0]
        if n == 0:
            raise ModelError(f"{name} A is empty; a vehicle needs at least one state")
        B = as_matrix(B, f"{name} B")
        if B.shape[0] != n:
            raise ModelError(
                f"{name}: A is {n}x{n} but B has {B.shape[0]} rows; B needs one row per state"
            )
        if len(states) != n:
            raise ModelError(f"{name}: {len(states)} state names for {n} states")
        if len(inputs) != B.shape[1]:
            raise ModelError(f"{name}: {len(inputs)} input names for {B.shape[1]} inputs")
        A.setflags(write=False)
        B.setflags(write=False)
        self.A = A
        self.B = B
        self.states = tuple(states)
        self.inputs = tuple(inputs)
        self.name = name

    @property
    def n(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    @property
    def m(self) -> int:
        """Number of inputs."""
        return self.B.shape[1]

    @property
    def size(self) -> int:
        """Rows of this vehicle's block in F (Eq 14)."""
        return self.n

    @cached_property
    def C(self) -> np.ndarray:
        """Output matrix ``C_0 = I`` (the leader measures its states)."""
        return np.eye(self.n)

    @property
    def block_A(self) -> np.ndarray:
        """Diagonal block of F."""
        return self.A

    @property
    def block_B(self) -> np.ndarray:
        """Diagonal block of G."""
        return self.B

    @property
    def block_C(self) -> np.ndarray:
        """Diagonal block of H."""
        return self.C

    @cached_property
    def key(self) -> str:
        """Content digest: equal keys mean equal matrices and names."""
        return _digest(self.A, self.B, extra=self.states + ("|",) + self.inputs)

    def __repr__(self) -> str:
        return f"VehicleBlock({self.name!r}, n={self.n}, m={self.m})"


class FollowerBlock(VehicleBlock):
    """A follower augmented with its formation error (Eq 13, 27).

    ``zeta_i_dot = A zeta_i + B mu_i``, ``e_dot = D zeta_i + E zeta_source``,
    ``y_i = blockdiag(C_i1, C_i2) [zeta_i; e]`` with ``C_i1 = I`` and ``C_i2 = I``
    or ``0``.

    Parameters
    ----------
    A, B : ndarray
        The follower's own dynamics.
    D : ndarray, shape (p, n)
        Formation-error rows on the follower's own states.
    E : ndarray, shape (p, n_leader) or None
        Formation-error rows on the leader's states; ``None`` means ``E = -D`` on a
        source with the same state names.
    error_names : sequence of str
        Names of the p error states (``e_x``).
    measure_distance : bool
        ``C_i2 = I`` if true, ``C_i2 = 0`` if false.
    leader_states : sequence of str
        The leader's state names (the columns of ``E``).
    """

    def __init__(
        self,
        A,
        B,
        D,
        E,
        states: Sequence[str],
        inputs: Sequence[str],
        error_names: Sequence[str],
        *,
        measure_distance: bool = True,
        leader_states: Sequence[str] = (),
        name: str = "follower",
    ):
        super().__init__(A, B, states, inputs, name=name)
        #: the leader's state names, for which the model's E was built
        self._leader_states = tuple(leader_states)
        D = as_matrix(D, f"{name} D", cols=self.n)
        if D.shape[0] == 0:
            raise ModelError(f"{name} D has no rows; the formation error needs at least one axis")
        if E is not None:
            E = as_matrix(E, f"{name} E", rows=D.shape[0])
            E.setflags(write=False)
        D.setflags(write=False)
        if len(error_names) != D.shape[0]:
            raise ModelError(f"{name}: {len(error_names)} error names for {D.shape[0]} axes")
        self.D = D
        self.E = E
        self.error_names = tuple(error_names)
        self.measure_distance = bool(measure_distance)
        self._couplings: dict[int, np.ndarray] = {}

    @property
    def p(self) -> int:
        """Number of formation-error axes."""
        return self.D.shape[0]

    @property
    def size(self) -> int:
        return self.n + self.p

    @cached_property
    def A_aug(self) -> np.ndarray:
        """``[[A, 0], [D, 0]]``: the follower's diagonal block of F (Eq 14, 27)."""
        n, p = self.n, self.p
        M = np.zeros((n + p, n + p))
        M[:n, :n] = self.A
        M[n:, :n] = self.D
        M.setflags(write=False)
        return M

    @cached_property
    def B_aug(self) -> np.ndarray:
        """``[[B], [0]]``: the follower's diagonal block of G."""
        M = np.zeros((self.n + self.p, self.m))
        M[: self.n] = self.B
        M.setflags(write=False)
        return M

    @cached_property
    def C(self) -> np.ndarray:
        """``blockdiag(C_i1, C_i2)``: I, and I or 0 on the error (Eq 12)."""
        M = np.eye(self.n + self.p)
        if not self.measure_distance:
            M[self.n :, self.n :] = 0.0
        M.setflags(write=False)
        return M

    @property
    def block_A(self) -> np.ndarray:
        return self.A_aug

    @property
    def block_B(self) -> np.ndarray:
        return self.B_aug

    def coupling(self, source: VehicleBlock, *, source_is_leader: bool) -> np.ndarray:
        """``E`` for ``source``: the error rows on the source's states, shape (p, source.n).

        The model's own ``E`` (built for the leader's states) is used for the leader;
        a source follower with this follower's state names contributes ``-D`` of its
        own (its velocity-to-error map at its own trim); otherwise ``E`` is used when
        the source has the leader's layout, ``-D`` when it has this follower's state
        names, else it is built by matching the velocity state names (Eq 11:
        ``e_dot = x_v,source - x_v,i``).
        """
        cached = self._couplings.get(id(source))
        if cached is not None:
            return cached
        E = None
        if self.E is not None and self.E.shape[1] == source.n and source_is_leader:
            E = self.E
        elif (isinstance(source, FollowerBlock) and source.states == self.states
              and source.D.shape == self.D.shape):
            # the source follower's own error rows: its velocity-to-error map at its own
            # trim (a 6DOF follower's along-track speed row differs between vehicles)
            E = -source.D
        elif self.E is not None and self.E.shape[1] == source.n and \
                source.states == self._leader_states:
            E = self.E
        elif source.states == self.states:
            E = -self.D
        else:
            E = np.zeros((self.p, source.n))
            for col, name in enumerate(self.states):
                weights = -self.D[:, col]
                if not np.any(weights):
                    continue
                if name not in source.states:
                    raise SpecError(
                        f"{self.name} regulates its distance to {source.name}, but "
                        f"{source.name} has no state {name!r} (states {list(source.states)}); "
                        "use vehicles with matching velocity states or the star topology"
                    )
                E[:, source.states.index(name)] = weights
        E = np.array(E, dtype=float)
        E.setflags(write=False)
        self._couplings[id(source)] = E
        return E

    @cached_property
    def key(self) -> str:
        E = np.zeros((0, 0)) if self.E is None else self.E
        return _digest(
            self.A, self.B, self.D, E,
            extra=self.states + ("|",) + self.inputs + ("|",) + self.error_names
            + (str(self.measure_distance),) + self._leader_states,
        )

    def __repr__(self) -> str:
        return f"FollowerBlock({self.name!r}, n={self.n}, m={self.m}, p={self.p})"


# --------------------------------------------------------------------------- builders
def leader_block(model, name: str = "leader") -> VehicleBlock:
    """A :class:`VehicleBlock` from anything with ``A, B`` (and ``states``, ``inputs``)."""
    if isinstance(model, VehicleBlock) and not isinstance(model, FollowerBlock):
        return model
    for attr in ("A", "B"):
        if getattr(model, attr, None) is None:
            raise ModelError(
                f"{name} model {type(model).__name__} has no {attr}; pass an object with A and B "
                "(e.g. symform.fleet.vehicle.augment_path_following(...))"
            )
    A = as_matrix(model.A, f"{name} A")
    B = as_matrix(model.B, f"{name} B")
    return VehicleBlock(
        A, B, _names(model, "states", A.shape[0], "x"), _names(model, "inputs", B.shape[1], "u"),
        name=name,
    )


def _has_formation_error(model) -> bool:
    return getattr(model, "D", None) is not None and getattr(model, "E", None) is not None


def follower_block(
    model, leader: VehicleBlock, *, measure_distance: bool, name: str = "follower"
) -> FollowerBlock:
    """A :class:`FollowerBlock` from a follower model.

    With ``D`` and ``E`` (a :class:`symform.fleet.vehicle.FollowerModel`, the paper's
    1-axis error of Eq 27) those are used. ``A, B`` may be given either for the
    follower's own states or already augmented with the error rows (Eq 26);
    the augmented form is recognised and split. Without ``D, E`` the 3-axis
    error of Eq 13 is built: ``D = [-I 0]`` and ``E = [I 0]`` on ``u v w``.
    """
    for attr in ("A", "B"):
        if getattr(model, attr, None) is None:
            raise ModelError(
                f"{name} model {type(model).__name__} has no {attr}; pass an object with A and B "
                "(and D, E for the formation error)"
            )
    A = as_matrix(model.A, f"{name} A")
    B = as_matrix(model.B, f"{name} B")
    if A.shape[0] != A.shape[1]:
        raise ModelError(f"{name} A must be square, got shape {A.shape}")
    if B.shape[0] != A.shape[0]:
        raise ModelError(
            f"{name}: A is {A.shape[0]}x{A.shape[1]} but B has {B.shape[0]} rows; "
            "B needs one row per state"
        )
    states = _names(model, "states", A.shape[0], "x")
    inputs = _names(model, "inputs", B.shape[1], "u")
    if _has_formation_error(model):
        D = as_matrix(model.D, f"{name} D")
        E = as_matrix(model.E, f"{name} E")
        if E.ndim == 2 and E.shape[0] != D.shape[0] and E.shape[1] == D.shape[0]:
            E = E.T
        p, nz = D.shape
        if A.shape[0] == nz + p:
            # Augmented form (Eq 26): strip the error rows after checking them.
            if not np.allclose(A[nz:, :nz], D) or np.any(A[:, nz:]):
                raise ModelError(
                    f"{name}: A has {A.shape[0]} rows and D {nz} columns, but the last {p} "
                    "rows of A are not [D 0]; give A for the vehicle's own states"
                )
            error_names = states[nz:] if len(states) == nz + p else _error_names(states[:nz], D)
            A, B, states = A[:nz, :nz], B[:nz], states[:nz]
        elif A.shape[0] == nz:
            error_names = (getattr(model, "error_states", None)
                           or getattr(model, "error_names", None) or _error_names(states, D))
        else:
            raise ModelError(
                f"{name}: D has {nz} columns but A is {A.shape[0]}x{A.shape[0]}; "
                "D needs one column per state"
            )
        if E.shape[1] != leader.n:
            raise ModelError(
                f"{name}: E has {E.shape[1]} columns but the leader has {leader.n} states; "
                "E multiplies the leader's state"
            )
    else:
        missing = [s for s in ("u", "v", "w") if s not in states]
        if missing:
            raise ModelError(
                f"{name} has no D/E and no states {missing} for the 3-axis formation error of "
                "Eq 13; pass a model with D and E (symform.fleet.vehicle.augment_formation_error)"
            )
        D = np.zeros((3, A.shape[0]))
        for k, s in enumerate(("u", "v", "w")):
            D[k, states.index(s)] = -1.0
        E = None
        if all(s in leader.states for s in ("u", "v", "w")):
            E = np.zeros((3, leader.n))
            for k, s in enumerate(("u", "v", "w")):
                E[k, leader.states.index(s)] = 1.0
        error_names = ("e_x", "e_y", "e_z")
    return FollowerBlock(
        A, B, D, E, states, inputs, tuple(error_names),
        measure_distance=measure_distance, leader_states=leader.states, name=name,
    )


def _error_names(states: Sequence[str], D: np.ndarray) -> tuple[str, ...]:
    names = []
    for k in range(D.shape[0]):
        cols = np.flatnonzero(D[k])
        axis = _AXIS_OF_VELOCITY.get(states[cols[0]]) if len(cols) == 1 else None
        names.append(axis or f"e_{k + 1}")
    if len(set(names)) != len(names):
        names = [f"e_{k + 1}" for k in range(D.shape[0])]
    return tuple(names)
