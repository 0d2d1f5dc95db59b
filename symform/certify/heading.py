r"""Formation-error coupling about a nonzero relative heading (Eq 10 without Eq 11).

Eq 11 assumes parallel body frames. In the plane, with the leader's frame rotated by
``dpsi = psi_0 - psi_i`` from the follower's and yaw rate ``r`` of the follower, Eq 10 is
(:func:`symform.symbolic.separation.planar_formation_error_rate`)

    e_x_dot = u_0 cos(dpsi) - v_0 sin(dpsi) - u + r (e_y + dbar_y).

With path-relative headings (Eq 20) ``psi = theta_p + beta``, the relative heading is
``dpsi = dpsi_bar + theta_p0 - theta_pi`` where ``dpsi_bar = beta_0 - beta_i`` is the angle
between the two paths. Linearizing about the straight-line trim (``u = u_0 = U``,
``v = v_0 = r = 0``, ``theta_p = 0``) gives the rows that replace Eq 27's ``D`` and ``E``::

    D = [-1, 0, dbar_y, +U sin(dpsi_bar), 0]      (follower u, v, r, theta_p, d_perp)
    E = [cos(dpsi_bar), -sin(dpsi_bar), 0, -U sin(dpsi_bar), 0]      (leader)

(the constant drift ``U (cos(dpsi_bar) - 1)`` is not part of the linear certificate).
``dpsi_bar = 0`` and ``dbar_y = 0`` give back Eq 27 exactly. The Jacobians are taken by
SymPy from the symbolic layer's Eq 10, not typed in.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import numpy as np
import sympy as sp

from symform.certify._args import CertifySpecError

__all__ = ["heading_coupling", "heading_rows_symbolic"]

_PATH_STATES = ("u", "v", "r", "theta_p", "d_perp")


@lru_cache(maxsize=1)
def heading_rows_symbolic():
    """SymPy rows ``(D, E)`` of the linearized Eq 10 and the symbols they depend on.

    Returns
    -------
    D, E : sympy.Matrix (1 x 5)
        Jacobians of ``e_x_dot`` w.r.t. the follower's and the leader's
        ``[u, v, r, theta_p, d_perp]`` at the straight-line trim.
    symbols : dict
        ``{"U", "dpsi_bar", "dbar_y"}``.
    """
    from symform.symbolic.separation import planar_formation_error_rate

    U, dpsi_bar, dbar_y = sp.symbols("U dpsi_bar dbar_y", real=True)
    fol = sp.symbols("u v r theta_i d_perp_i", real=True)
    lead = sp.symbols("u_0 v_0 r_0 theta_0 d_perp_0", real=True)
    dpsi = sp.Symbol("dpsi", real=True)
    ex_dot = planar_formation_error_rate(dpsi)[0]
    names = {str(s): s for s in ex_dot.free_symbols}
    ex_dot = ex_dot.subs({names.get("e_y", sp.Symbol("e_y")): 0,
                          names.get("dbar_y", sp.Symbol("dbar_y")): dbar_y})
    ex_dot = ex_dot.subs(dpsi, dpsi_bar + lead[3] - fol[3])
    rename = {names[k]: v for k, v in (("u", fol[0]), ("v", fol[1]), ("r", fol[2]),
                                       ("u_0", lead[0]), ("v_0", lead[1])) if k in names}
    ex_dot = ex_dot.subs(rename)
    trim = {fol[0]: U, lead[0]: U, fol[1]: 0, lead[1]: 0, fol[2]: 0, lead[2]: 0,
            fol[3]: 0, lead[3]: 0, fol[4]: 0, lead[4]: 0}
    D = sp.Matrix([ex_dot]).jacobian(sp.Matrix(fol)).subs(trim)
    E = sp.Matrix([ex_dot]).jacobian(sp.Matrix(lead)).subs(trim)
    return sp.simplify(D), sp.simplify(E), {"U": U, "dpsi_bar": dpsi_bar, "dbar_y": dbar_y}


@lru_cache(maxsize=1)
def _heading_rows_numeric():
    D, E, sym = heading_rows_symbolic()
    args = (sym["U"], sym["dpsi_bar"], sym["dbar_y"])
    return sp.lambdify(args, D, modules="numpy"), sp.lambdify(args, E, modules="numpy")


def heading_coupling(states: Sequence[str], speed: float, dpsi: float,
                     lateral_separation: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Numeric ``(D, E)`` rows (1 x len(states)) for a follower/leader with ``states``.

    Parameters
    ----------
    states : sequence of str
        Path-following states (must contain ``u v r theta_p d_perp``; others get 0).
    speed : float
        Trim surge speed ``U`` in m/s.
    dpsi : float
        Relative heading ``psi_0 - psi_i`` of the paths in rad.
    lateral_separation : float
        Desired lateral separation ``dbar_y`` in the follower frame (m); 0 drops the
        rotation term of Eq 10 as Eq 11 does.
    """
    states = [str(s) for s in states]
    missing = [s for s in _PATH_STATES if s not in states]
    if missing:
        raise CertifySpecError(f"heading envelope needs the path-following states "
                               f"{list(_PATH_STATES)}; the model lacks {missing}")
    rows = _heading_rows_numeric()
    d, e = (np.array(f(float(speed), float(dpsi), float(lateral_separation)),
                     dtype=float).ravel() + 0.0 for f in rows)
    Dn = np.zeros((1, len(states)))
    En = np.zeros((1, len(states)))
    for k, name in enumerate(_PATH_STATES):
        Dn[0, states.index(name)] = d[k]
        En[0, states.index(name)] = e[k]
    return Dn, En
