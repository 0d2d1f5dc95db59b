"""Derivation: 3D straight-path following of a 6DOF vehicle, and its linearization.

The 3D counterpart of ``path_following.py`` (Eq 20-23): each vehicle follows its own
straight, level path at its own lateral offset and depth. Run
``python derivations/path_following_3d.py`` (or ``symform derive``) to rewrite
``reports/derivations/path_following_3d.{md,tex,html}``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import sympy as sp

from symform.report.document import Document
from symform.symbolic.identities import trig_reduce
from symform.symbolic.kinematics import J1, rotation_z
from symform.symbolic.path_following import (
    PATH_STATES_3D,
    THETA_P,
    along_track_error_rate_3d,
    along_track_rate_3d,
    augment_path_following_3d_symbolic,
    cross_track_rate,
    cross_track_rate_3d,
    depth_error_rate,
    linearized_cross_track_rate,
    linearized_path_rates_3d,
    path_frame_velocity,
    path_heading_rate_3d,
    path_rates_3d,
)
from symform.symbolic.rigid_body import RigidBody6DOF

NAME = "path_following_3d"
_SPEED = 1.5


def _remus_section(doc: Document) -> None:
    """Prestero's REMUS 100 at 1.5 m/s: the trim and the AD path rows against the formulas."""
    from symform.fleet.vehicle import ALONG_TRACK_OUTPUT, augment_path_following_3d
    from symform.vehicles import load

    lin = augment_path_following_3d(load("remus100"), _SPEED)
    trim = dict(zip(lin.trim.states, lin.trim.x))
    doc.heading("Prestero's REMUS 100 at 1.5 m/s")
    doc.text(
        "`symform.fleet.vehicle.augment_path_following_3d` compiles the augmented `remus100` "
        "model with the numeric layer, trims it at $u = 1.5$ m/s with every rate of the path "
        "model at zero (on the path, at depth, steady) and linearizes it by automatic "
        "differentiation. The trim is not level in body axes:"
    )
    rows = [(name, f"{trim[name]:.4g}") for name in ("v", "w", "phi", "theta", "theta_p")]
    rows += [(name, f"{value:.4g}") for name, value in zip(lin.trim.inputs, lin.trim.u)]
    doc.table(["trim value", "(SI units, rad)"], rows)
    doc.text(
        "The propeller's roll torque is balanced by a small roll angle, the positive buoyancy "
        "by a nose-down pitch and angle of attack, and the sideslip $v$ by a crab angle "
        "$\\theta_p$ that keeps $\\dot d_\\perp = 0$. Evaluating the symbolic Jacobian above at "
        "these numbers reproduces the AD rows of the compiled model:"
    )
    point = {k: trim[k] for k in ("u", "v", "w", "phi", "theta", "theta_p")}
    names, columns, J = linearized_path_rates_3d(point)
    J = np.array(J, dtype=float)
    states = list(lin.states)
    cols = [states.index(c) for c in columns]
    A, C = np.asarray(lin.A), np.asarray(lin.C)
    ad = np.vstack([C[-1] if n == "s" else A[states.index(n)] for n in names])[:, cols]
    ad[np.abs(ad) < 1e-12] = 0.0  # AD round-off in entries that are zero at this trim
    doc.matrix("\\partial(\\dot s, \\dot d_\\perp, \\dot d_z, \\dot\\theta_p)/\\partial(u, v, w,"
               " p, q, r, \\phi, \\theta, \\theta_p)", ad, fmt="{:.4g}")
    residual = float(np.abs(ad - J).max())
    if residual > 1e-10:
        raise ValueError(f"symbolic and AD path rows differ by {residual:g}")
    doc.text(
        "The two agree to round-off (every entry within 1e-10). The "
        f"along-track row is the `{ALONG_TRACK_OUTPUT}` output of the linear model: the "
        "formation error of each follower is $\\dot e_x = C_s^{(0)} \\zeta_0 - C_s^{(i)} "
        "\\zeta_i$, whose $u$ coefficient is "
        f"{ad[0, 0]:.4g} (1 at a body-level trim)."
    )
    eig = np.linalg.eigvals(A)
    unstable = sorted(eig[eig.real > 1e-9], key=lambda z: (-z.real, z.imag))
    shown = ", ".join(f"{z.real:.3g}" if abs(z.imag) < 1e-9 else
                      f"{z.real:.3g} {'+' if z.imag > 0 else '-'} {abs(z.imag):.3g}i"
                      for z in unstable)
    zeros = int(np.sum(np.abs(eig) < 1e-9))
    doc.text(
        f"The open-loop path model is unstable, eigenvalues {shown} 1/s (Prestero's "
        "coefficients leave the REMUS 100 unstable in yaw and in pitch, see remus_models.md), "
        "and "
        f"has {zeros} at 0 (the path states $\\theta_p, d_\\perp, d_z$ integrate); the "
        "decentralized LQR design of the fleet stabilizes it (`tests/fleet/test_six_dof.py`)."
    )


def build() -> Document:
    u, v, w, p, q, r = sp.symbols("u v w p q r", real=True)
    phi, theta, psi, beta = sp.symbols("phi theta psi beta", real=True)
    z, z_path = sp.symbols("z z_path", real=True)
    doc = Document("3D path following of a 6DOF vehicle: cross-track, depth and heading errors")
    doc.text(
        "Each 6DOF vehicle follows its own straight, level path: direction $\\beta$ in the "
        "horizontal plane, a lateral offset and a depth $z_{path}$ (z down). The path frame is "
        "the inertial frame yawed by $\\beta$, $R_z(\\beta)$. Its coordinates of the vehicle "
        "are the along-track position $s$, the horizontal cross-track error $d_\\perp$ (path "
        "frame $y$, less the offset) and the vertical-track error $d_z = z - z_{path}$. The "
        "heading relative to the path is $\\theta_p = \\psi - \\beta$ (wrapped), and for a "
        "level path the pitch relative to it is the pitch $\\theta$ itself. The rates follow "
        "from $\\dot p = J_1 x_v$ (Eq 3) and $\\dot\\eta_2 = J_2 x_r$ (Eq 4); the code is "
        "`symform.symbolic.path_following`."
    )

    doc.heading("Path-frame velocity")
    doc.text(
        "The path-frame velocity is $R_z(\\beta)^T J_1(\\phi, \\theta, \\psi) x_v$ with "
        "$J_1 = R_z(\\psi) R_y(\\theta) R_x(\\phi)$. Rotations about $z$ compose by adding "
        "angles, so it depends on the path only through $\\theta_p$:"
    )
    doc.identity(
        "$R_z(\\beta)^T J_1(\\phi, \\theta, \\psi) - J_1(\\phi, \\theta, \\psi - \\beta)$",
        (rotation_z(beta).T * J1(phi, theta, psi) - J1(phi, theta, psi - beta)).applyfunc(
            trig_reduce),
    )
    doc.equation(path_frame_velocity(u, v, w, phi, theta, THETA_P),
                 lhs="\\begin{bmatrix}\\dot s \\\\ \\dot d_\\perp \\\\ \\dot d_z\\end{bmatrix}")
    doc.text("Row by row, with the heading rate from the yaw row of $J_2 x_r$:")
    doc.equation(along_track_rate_3d(), lhs="\\dot s")
    doc.equation(cross_track_rate_3d(), lhs="\\dot d_{\\perp}", label="Eq 22, 3D")
    doc.equation(depth_error_rate(), lhs="\\dot d_z = \\dot z")
    doc.equation(path_heading_rate_3d(), lhs="\\dot\\theta_p = \\dot\\psi", label="Eq 21, 3D")
    doc.text("The depth of the path is a constant, so")
    doc.identity("$\\frac{d}{dt}(z - z_{path}) - \\dot z$",
                 sp.diff(z - z_path, z) - 1)

    doc.heading("The horizontal plane: Eq 21-22")
    doc.text("With $\\phi = \\theta = w = 0$ the 3D rates reduce to the planar ones:")
    plane = {phi: 0, theta: 0, w: 0}
    eq22 = cross_track_rate(u, v, THETA_P)
    doc.identity("$\\dot d_\\perp|_{\\phi=\\theta=w=0}$ $-$ Eq 22",
                 trig_reduce(cross_track_rate_3d().xreplace(plane) - eq22))
    doc.identity("$\\dot\\theta_p|_{\\phi=\\theta=0}$ $-$ Eq 21 ($r$)",
                 path_heading_rate_3d().xreplace(plane) - r)
    doc.identity("$\\dot d_z|_{\\phi=\\theta=w=0}$", depth_error_rate().xreplace(plane))
    doc.identity("$\\dot s|_{\\phi=\\theta=w=0} - (u\\cos\\theta_p - v\\sin\\theta_p)$",
                 trig_reduce(along_track_rate_3d().xreplace(plane)
                             - (u * sp.cos(THETA_P) - v * sp.sin(THETA_P))))

    doc.heading("Linearization at a straight trim")
    names, columns, J = linearized_path_rates_3d()
    doc.text(
        "At a straight trim $u = U$, $v = V$, $w = W$, $\\phi = \\Phi$, $\\theta = \\Theta$, "
        "$\\theta_p = \\Theta_p$, $p = q = r = 0$ (not level in body axes: a positively buoyant "
        "vehicle needs an angle of attack and a pitch, the propeller torque a roll) the "
        "Jacobian of $(\\dot s, \\dot d_\\perp, \\dot d_z, \\dot\\theta_p)$ with respect to "
        "$(u, v, w, p, q, r, \\phi, \\theta, \\theta_p)$ is (nothing depends on $d_\\perp$ or "
        "$d_z$):"
    )
    for k, name in enumerate(names):
        row = dict(zip(columns, J.row(k)))
        lhs = {"s": "\\partial\\dot s", "d_perp": "\\partial\\dot d_\\perp",
               "d_z": "\\partial\\dot d_z", "theta_p": "\\partial\\dot\\theta_p"}[name]
        doc.equation(sp.Matrix([[row[c] for c in columns]]), lhs=lhs)
    U = sp.Symbol("U", positive=True)
    _, _, J0 = linearized_path_rates_3d({"u": U})
    syms = sp.Matrix([u, v, w, p, q, r, phi, theta, THETA_P])
    linear = J0 * syms
    doc.text("At the body-level trim ($V = W = \\Phi = \\Theta = \\Theta_p = 0$) this is")
    doc.equation(linear[0], lhs="\\dot s", label="Eq 26")
    doc.equation(linear[1], lhs="\\dot d_{\\perp}", label="Eq 23")
    doc.equation(linear[2], lhs="\\dot d_z")
    doc.equation(linear[3], lhs="\\dot\\theta_p")
    doc.identity("$\\dot d_\\perp$ (3D, level trim) $-$ Eq 23",
                 sp.expand(linear[1] - linearized_cross_track_rate(U, u, v, THETA_P)))
    doc.text(
        "The depth error integrates heave and pitch, $\\dot d_z = w - U\\theta$; the pitch "
        "relative to the level path is $\\theta$ itself, so the vertical plane mirrors the "
        "horizontal one ($\\dot d_\\perp = v + U\\theta_p$)."
    )

    doc.heading("Along-track formation error (Eq 11 on the path)")
    doc.text(
        "On parallel level paths (same $\\beta$) the along-track component of Eq 11 is the "
        "difference of the vehicles' along-track speeds, $\\dot e_x = \\dot s_0 - \\dot s_i$:"
    )
    lead = sp.symbols("u_0 v_0 w_0 phi_0 theta_0 theta_p_0", real=True)
    foll = sp.symbols("u_i v_i w_i phi_i theta_i theta_p_i", real=True)
    e_dot = along_track_error_rate_3d(lead, foll)
    doc.equation(e_dot, lhs="\\dot e_x")
    doc.identity("$\\dot e_x|_{\\text{body-level}} - (u_0 - u_i)$ (Eq 26)",
                 e_dot.xreplace({s: 0 for s in lead[1:] + foll[1:]}) - (lead[0] - foll[0]))
    doc.text(
        "Linearized, each vehicle contributes the gradient of its own $\\dot s$ at its own trim "
        "(the first row above); at a body-level trim that is $u_0 - u_i$ exactly as in the "
        "planar fleet. The along-track position $s$ itself is dropped from each vehicle's "
        "state (nothing in the dynamics depends on it), like $x, y, \\psi$ in the planar case."
    )

    doc.heading("Augmenting a 6DOF model")
    forces = sp.Matrix(sp.symbols("tau_1:7", real=True))
    six = RigidBody6DOF(sp.eye(6), tau=forces).model("unit-body", list(forces))
    aug = augment_path_following_3d_symbolic(six, beta=beta)
    doc.text(
        "`augment_path_following_3d_symbolic(model, beta)` takes the model's own kinematic rows "
        "$\\dot x, \\dot y, \\dot z, \\dot\\psi$, substitutes $\\psi = \\theta_p + \\beta$ and "
        "rotates $(\\dot x, \\dot y)$ into the path frame; the result does not depend on "
        "$\\beta$ (checked symbolically). A 6DOF model with states "
        "$u, v, w, p, q, r, x, y, z, \\phi, \\theta, \\psi$ becomes"
    )
    doc.equation(sp.Matrix(aug.x), lhs="x")
    doc.text("with the path rows (for a unit rigid body, forces $\\tau$):")
    doc.equation(aug.f[8:, :], lhs="\\begin{bmatrix}\\dot\\theta_p \\\\ \\dot d_\\perp \\\\ "
                                   "\\dot d_z\\end{bmatrix}")
    rates = path_rates_3d(six, beta)
    x_v = [aug.state(n) for n in ("u", "v", "w")]
    ang = [aug.state(n) for n in ("phi", "theta")]
    doc.identity(
        "$\\dot d_\\perp$ of the augmented model $-$ Eq 22, 3D",
        trig_reduce(aug.f[9] - cross_track_rate_3d(*x_v, *ang, THETA_P)),
    )
    doc.identity(
        "$\\dot s$ of the model's rows $-$ the along-track rate",
        trig_reduce(rates["s"] - along_track_rate_3d(*x_v, *ang, THETA_P)),
    )
    if tuple(aug.states) != PATH_STATES_3D:
        raise ValueError(f"unexpected state order {aug.states}")
    _remus_section(doc)
    return doc


def main(out_dir: Path) -> list[Path]:
    """Write ``path_following_3d.md`` and ``.tex`` into ``out_dir``."""
    return build().write(Path(out_dir), NAME)


if __name__ == "__main__":
    for path in main(Path(__file__).resolve().parent.parent / "reports" / "derivations"):
        print(path)
