"""Rigid-body 6DOF equations of motion in Fossen's form (the paper's Eq 1-4).

``M nu_dot + C(nu) nu + D(nu) nu + g(eta) = tau (+ extra forces)`` with
``nu = [u v w p q r]`` (body velocities, the paper's ``xi``) and
``eta = [x y z phi theta psi]`` (inertial position, z down, and ZYX Euler angles),
``eta_dot = diag(J1, J2) nu`` (Eq 3-4). ``M = M_RB + M_A`` (rigid body plus added
mass); ``C(nu)`` is built from ``M`` (Fossen 2011, Theorem 3.2) so that it is
skew-symmetric for every ``nu``; ``g(eta)`` is derived from weight and buoyancy
acting at the centres of gravity and buoyancy.

Parameters stay SymPy symbols until a vehicle's data fills them in
(:meth:`RigidBody6DOF.subs`); :meth:`RigidBody6DOF.model` then produces the
12-state :class:`~symform.symbolic.model.SymbolicModel`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from functools import cached_property

import numpy as np
import sympy as sp

from symform.errors import InputTypeError, ModelError
from symform.symbolic._safe import as_expr, as_matrix
from symform.symbolic.kinematics import J1, J2, skew
from symform.symbolic.model import SymbolicModel

__all__ = [
    "NU",
    "ETA",
    "STATE_NAMES",
    "rigid_body_mass_matrix",
    "coriolis_from_mass",
    "restoring_forces",
    "damping_matrix",
    "validate_mass_matrix",
    "RigidBody6DOF",
]

#: Body velocities ``u v w p q r`` (Eq 2: ``x_v = [u v w]``, ``x_r = [p q r]``).
NU: tuple[sp.Symbol, ...] = tuple(sp.symbols("u v w p q r", real=True))
#: Inertial position (z down) and ZYX Euler angles.
ETA: tuple[sp.Symbol, ...] = tuple(sp.symbols("x y z phi theta psi", real=True))
#: The state order of every 12-state model: ``nu`` then ``eta``.
STATE_NAMES: tuple[str, ...] = tuple(str(s) for s in NU + ETA)


# ---------------------------------------------------------------- checks
def _matrix(value, shape: tuple[int, int], what: str) -> sp.Matrix:
    try:
        m = as_matrix(value, what)
    except InputTypeError:
        raise
    except (TypeError, ValueError, sp.SympifyError) as exc:
        raise ModelError(f"{what} must be a matrix of shape {shape}: {exc}") from None
    if shape[1] == 1 and m.shape == (1, shape[0]):
        m = m.T
    if m.shape != shape:
        if shape[0] == shape[1] and m.rows != m.cols:
            raise ModelError(
                f"{what} must be square {shape[0]}x{shape[1]}, got shape {m.shape}; "
                "give all rows of the matrix"
            )
        raise ModelError(f"{what} must have shape {shape}, got {m.shape}; fix its dimensions")
    return m


def _symbols(value, n: int, what: str) -> tuple[sp.Symbol, ...]:
    syms = tuple(value)
    if len(syms) != n or not all(isinstance(s, sp.Symbol) for s in syms):
        raise ModelError(f"{what} must be {n} sympy Symbols, got {value!r}")
    return syms


def _is_numeric(M: sp.Matrix) -> bool:
    return not M.free_symbols


# ------------------------------------------------------------ the pieces
def rigid_body_mass_matrix(m, inertia, r_g, inertia_about: str = "origin") -> sp.Matrix:
    """Rigid-body mass matrix ``M_RB`` (Fossen 2011, Eq 3.44).

    ``M_RB = [[m I3, -m S(r_g)], [m S(r_g), I_o]]`` with ``I_o`` the inertia tensor
    about the body origin.

    Parameters
    ----------
    m : sympy expression or number
        Mass in kg.
    inertia : 3x3 matrix
        Inertia tensor (kg m^2), symmetric.
    r_g : 3-vector
        Centre of gravity in body coordinates (m).
    inertia_about : {"origin", "cg"}
        Whether ``inertia`` is about the body origin or about the CG; in the latter
        case the parallel-axis theorem ``I_o = I_g - m S(r_g)^2`` is applied.

    Returns
    -------
    sympy.Matrix
        6x6, symmetric.
    """
    I3 = _matrix(inertia, (3, 3), "inertia tensor")
    rg = _matrix(r_g, (3, 1), "centre of gravity r_g")
    if sp.expand(I3 - I3.T) != sp.zeros(3, 3):
        raise ModelError(
            "inertia tensor must be symmetric (I_xy = I_yx, ...); got "
            f"{I3.tolist()}; make the off-diagonal products of inertia match"
        )
    m = as_expr(m, "mass m")
    S = skew(rg)
    if inertia_about == "cg":
        I3 = I3 - m * S * S
    elif inertia_about != "origin":
        raise ModelError(f"inertia_about must be 'origin' or 'cg', got {inertia_about!r}")
    return sp.Matrix(sp.BlockMatrix([[m * sp.eye(3), -m * S], [m * S, I3]]))


def coriolis_from_mass(M, nu=NU) -> sp.Matrix:
    """Coriolis-centripetal matrix ``C(nu)`` from a mass matrix (Fossen 2011, Thm 3.2).

    With ``M`` replaced by its symmetric part ``[[M11, M12], [M21, M22]]``::

        C(nu) = [[0,                      -S(M11 nu1 + M12 nu2)],
                 [-S(M11 nu1 + M12 nu2),  -S(M21 nu1 + M22 nu2)]]

    which is skew-symmetric for every ``nu``, so ``nu^T C(nu) nu = 0`` (C does no work).

    Parameters
    ----------
    M : 6x6 matrix
        Mass matrix (rigid body, added mass, or their sum).
    nu : 6 expressions
        Body velocities ``[u v w p q r]``.
    """
    M = _matrix(M, (6, 6), "mass matrix M")
    v = _matrix(list(nu), (6, 1), "velocity nu")
    Ms = (M + M.T) / 2
    a = Ms[:3, :3] * v[:3, :] + Ms[:3, 3:] * v[3:, :]
    b = Ms[3:, :3] * v[:3, :] + Ms[3:, 3:] * v[3:, :]
    Sa, Sb = skew(a), skew(b)
    return sp.Matrix(sp.BlockMatrix([[sp.zeros(3, 3), -Sa], [-Sa, -Sb]]))


def restoring_forces(W, B, r_g, r_b, phi=ETA[3], theta=ETA[4]) -> sp.Matrix:
    """Gravity and buoyancy ``g(eta)`` of a submerged body (Fossen 2011, Eq 4.6).

    Weight ``W`` acts down at ``r_g`` and buoyancy ``B`` up at ``r_b``; in body axes the
    inertial down direction is ``J1^T e_z`` (its third row), and
    ``g = -[f_g + f_b; r_g x f_g + r_b x f_b]``.

    Parameters
    ----------
    W, B : expressions
        Weight ``m g`` and buoyancy ``rho g V`` in N.
    r_g, r_b : 3-vectors
        Centres of gravity and buoyancy in body coordinates (m).
    phi, theta : expressions
        Roll and pitch.

    Returns
    -------
    sympy.Matrix
        6x1.
    """
    rg = _matrix(r_g, (3, 1), "centre of gravity r_g")
    rb = _matrix(r_b, (3, 1), "centre of buoyancy r_b")
    down = J1(phi, theta, 0).T * sp.Matrix([0, 0, 1])
    f_g = as_expr(W, "weight W") * down
    f_b = -as_expr(B, "buoyancy B") * down
    g = -sp.Matrix.vstack(f_g + f_b, rg.cross(f_g) + rb.cross(f_b))
    return g.applyfunc(sp.expand)


def damping_matrix(linear, quadratic=None, nu=NU) -> sp.Matrix:
    """Linear plus quadratic damping ``D(nu) = D_l + diag(d_q,k |nu_k|)``.

    Positive coefficients dissipate energy (``D = -diag(X_u, ...) -
    diag(X_|u|u |u|, ...)`` in Fossen's hydrodynamic-derivative notation).

    Parameters
    ----------
    linear : 6 expressions (diagonal) or 6x6 matrix
    quadratic : 6 expressions, optional
        Coefficients of ``|nu_k|`` on the diagonal.
    nu : 6 expressions
    """
    lin = as_matrix(linear, "linear damping")
    if lin.shape in ((6, 1), (1, 6)):
        lin = sp.diag(*list(lin))
    lin = _matrix(lin, (6, 6), "linear damping")
    v = _matrix(list(nu), (6, 1), "velocity nu")
    if quadratic is None:
        return lin
    quad = _matrix(quadratic, (6, 1), "quadratic damping coefficients")
    return lin + sp.diag(*[quad[k] * sp.Abs(v[k]) for k in range(6)])


def validate_mass_matrix(M, what: str = "mass matrix M", rtol: float = 1e-9) -> np.ndarray:
    """Check a numeric mass matrix: square, finite, symmetric and positive definite.

    Parameters
    ----------
    M : sympy.Matrix or array-like
        With numbers substituted.
    what : str
        Name used in the error message.
    rtol : float
        Relative tolerance of the symmetry check.

    Returns
    -------
    numpy.ndarray
        ``M`` as floats.

    Raises
    ------
    ModelError
        Naming which property fails and what to change.
    """
    if isinstance(M, sp.MatrixBase):
        if M.free_symbols:
            names = sorted(map(str, M.free_symbols))
            raise ModelError(
                f"{what} still contains symbols {names}; substitute their values "
                "before validating it"
            )
        M = np.array(M.evalf(), dtype=float)
    A = np.asarray(M, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ModelError(f"{what} must be square, got shape {A.shape}")
    if not np.all(np.isfinite(A)):
        raise ModelError(f"{what} contains non-finite entries; check the vehicle data")
    scale = max(1.0, float(np.max(np.abs(A))))
    asym = float(np.max(np.abs(A - A.T)))
    if asym > rtol * scale:
        i, j = np.unravel_index(int(np.argmax(np.abs(A - A.T))), A.shape)
        raise ModelError(
            f"{what} is not symmetric: entry ({i},{j}) = {A[i, j]:.6g} but ({j},{i}) = "
            f"{A[j, i]:.6g}; use equal cross-coupling added-mass and inertia terms"
        )
    smallest = float(np.linalg.eigvalsh((A + A.T) / 2)[0])
    if smallest <= 0.0:
        raise ModelError(
            f"{what} is not positive definite (smallest eigenvalue {smallest:.6g}); check "
            "the mass, inertia and added-mass signs (M_A = -[X_udot ...] with negative "
            "hydrodynamic derivatives)"
        )
    return A


# ------------------------------------------------------------ the model
class RigidBody6DOF:
    """Fossen-form 6DOF body ``M nu_dot + C(nu) nu + D(nu) nu + g(eta) = tau + f_extra``.

    Parameters
    ----------
    M_rb : 6x6 matrix
        Rigid-body mass matrix (see :func:`rigid_body_mass_matrix`); constant.
    M_a : 6x6 matrix, optional
        Added mass; constant. Default zero.
    D : 6x6 matrix, optional
        Damping ``D(nu)``, any expression of ``nu`` and parameters. Default zero.
    g : 6-vector, optional
        Restoring forces ``g(eta)`` (see :func:`restoring_forces`). Default zero.
    tau : 6-vector, optional
        Generalized control forces, expressions of the inputs. Default zero.
    nu, eta : 6 Symbols each
        Velocity and position/attitude symbols (default :data:`NU`, :data:`ETA`).
    extra_forces : 6-vector, optional
        Any further forces on the right-hand side (e.g. body lift), added to ``tau``.

    Attributes
    ----------
    M, C, D, g, tau, extra_forces : sympy.Matrix
        ``M = M_rb + M_a``; ``C = coriolis_from_mass(M, nu)``.
    nu_dot, eta_dot : sympy.Matrix
        The right-hand sides (Eq 1 and Eq 3-4).
    """

    def __init__(
        self,
        M_rb,
        M_a=None,
        D=None,
        g=None,
        tau=None,
        *,
        nu: Sequence[sp.Symbol] = NU,
        eta: Sequence[sp.Symbol] = ETA,
        extra_forces=None,
    ) -> None:
        self.nu = sp.Matrix(_symbols(nu, 6, "nu"))
        self.eta = sp.Matrix(_symbols(eta, 6, "eta"))
        names = [str(s) for s in list(self.nu) + list(self.eta)]
        if len(set(names)) != 12:
            raise ModelError(f"nu and eta must be 12 distinct symbols, got {names}")
        self.M_rb = _matrix(M_rb, (6, 6), "rigid-body mass matrix M_rb")
        self.M_a = sp.zeros(6, 6) if M_a is None else _matrix(M_a, (6, 6), "added mass M_a")
        self.D = sp.zeros(6, 6) if D is None else _matrix(D, (6, 6), "damping D(nu)")
        self.g = sp.zeros(6, 1) if g is None else _matrix(g, (6, 1), "restoring forces g")
        self.tau = sp.zeros(6, 1) if tau is None else _matrix(tau, (6, 1), "control forces tau")
        self.extra_forces = (
            sp.zeros(6, 1)
            if extra_forces is None
            else _matrix(extra_forces, (6, 1), "extra forces")
        )
        self.M = self.M_rb + self.M_a
        states = set(self.nu) | set(self.eta)
        moving = sorted(map(str, self.M.free_symbols & states))
        if moving:
            raise ModelError(
                f"mass matrix depends on states {moving}; M_rb and M_a must be constant"
            )
        if _is_numeric(self.M):
            validate_mass_matrix(self.M)
        self.C = coriolis_from_mass(self.M, list(self.nu))

    # ---------------------------------------------------------------- views
    @property
    def states(self) -> tuple[sp.Symbol, ...]:
        """The 12 state symbols ``u v w p q r x y z phi theta psi``."""
        return tuple(self.nu) + tuple(self.eta)

    @cached_property
    def forces(self) -> sp.Matrix:
        """Right-hand side of ``M nu_dot = tau + f_extra - C nu - D nu - g``."""
        return self.tau + self.extra_forces - self.C * self.nu - self.D * self.nu - self.g

    @cached_property
    def nu_dot(self) -> sp.Matrix:
        """Eq 1, ``nu_dot = M^-1 (tau + f_extra - C nu - D nu - g)``.

        With numbers in ``M`` the inverse is computed exactly once; with a symbolic
        ``M`` the system is solved by LU (slow for a dense 6x6: substitute first).
        """
        if _is_numeric(self.M):
            return self.M.inv(method="LU") * self.forces
        return self.M.LUsolve(self.forces)

    @cached_property
    def eta_dot(self) -> sp.Matrix:
        """Eq 3-4, ``[J1(phi, theta, psi) x_v; J2(phi, theta, psi) x_r]``."""
        phi, theta, psi = self.eta[3], self.eta[4], self.eta[5]
        return sp.Matrix.vstack(
            J1(phi, theta, psi) * self.nu[:3, :], J2(phi, theta, psi) * self.nu[3:, :]
        )

    @property
    def f(self) -> sp.Matrix:
        """The 12-state right-hand side ``[nu_dot; eta_dot]``."""
        return sp.Matrix.vstack(self.nu_dot, self.eta_dot)

    # ----------------------------------------------------------- transforms
    def subs(self, values: Mapping[sp.Symbol, object]) -> RigidBody6DOF:
        """A copy with parameter values substituted (validates a numeric ``M``).

        Raises
        ------
        ModelError
            If a key is a state symbol, or the resulting mass matrix is not symmetric
            positive definite.
        """
        values = {as_expr(k, "parameter"): as_expr(v, f"value of {k}") for k, v in values.items()}
        bad = sorted(str(k) for k in values if k in set(self.states))
        if bad:
            raise ModelError(f"cannot substitute values for states {bad}; give parameters only")
        x = {k: v for k, v in values.items()}
        return RigidBody6DOF(
            self.M_rb.xreplace(x),
            self.M_a.xreplace(x),
            self.D.xreplace(x),
            self.g.xreplace(x),
            self.tau.xreplace(x),
            nu=list(self.nu),
            eta=list(self.eta),
            extra_forces=self.extra_forces.xreplace(x),
        )

    def model(
        self,
        name: str,
        inputs: Sequence[sp.Symbol | str],
        params: Mapping[sp.Symbol, float] | None = None,
        input_bounds: Mapping[str, tuple[float, float]] | None = None,
        description: str = "",
        metadata: Mapping[str, object] | None = None,
    ) -> SymbolicModel:
        """The 12-state :class:`SymbolicModel` ``x_dot = f(x, u)``.

        Parameters
        ----------
        name : str
        inputs : sequence of Symbol or str
            Input symbols (or names of symbols appearing in ``tau``/extra forces).
        params : mapping Symbol -> float, optional
            Values of parameters left symbolic.
        input_bounds, description, metadata
            Passed to :class:`SymbolicModel`.

        Raises
        ------
        ModelError
            For unknown input names or symbols that are neither states, inputs nor
            parameters (the message names the piece that contains them).
        """
        params = dict(params or {})
        u = self._resolve_inputs(inputs)
        allowed = set(self.states) | set(u) | set(params)
        pieces = {
            "M": self.M,
            "D(nu)": self.D,
            "g(eta)": self.g,
            "tau": self.tau,
            "extra_forces": self.extra_forces,
        }
        for label, piece in pieces.items():
            unknown = sorted(map(str, piece.free_symbols - allowed))
            if unknown:
                raise ModelError(
                    f"model {name!r}: {label} uses unknown symbols {unknown}; declare them "
                    "as inputs or give their values in params"
                )
        return SymbolicModel(
            name=name,
            x=self.states,
            u=u,
            f=self.f,
            params=params,
            input_bounds=dict(input_bounds or {}),
            M=self.M,
            C=self.C,
            D=self.D,
            g=self.g,
            description=description,
            metadata=dict(metadata or {}),
        )

    def _resolve_inputs(self, inputs) -> tuple[sp.Symbol, ...]:
        if isinstance(inputs, (str, sp.Symbol)):
            inputs = [inputs]
        available = {str(s): s for s in (self.tau.free_symbols | self.extra_forces.free_symbols)}
        out = []
        for item in inputs:
            if isinstance(item, sp.Symbol):
                out.append(item)
            elif isinstance(item, str):
                if item not in available:
                    raise ModelError(
                        f"input {item!r} does not appear in tau or the extra forces; "
                        f"symbols there are {sorted(available)}"
                    )
                out.append(available[item])
            else:
                raise ModelError(f"inputs must be sympy Symbols or names, got {item!r}")
        clash = sorted(str(s) for s in out if s in set(self.states))
        if clash:
            raise ModelError(f"inputs {clash} are state symbols; choose distinct input symbols")
        return tuple(out)
