"""REMUS models: the paper's Eq 19 against Prestero's REMUS 100 reduced to the plane.

Run by ``symform derive`` (``main(out_dir)``) or directly:
``python derivations/remus_models.py [out_dir]``. Writes
``reports/derivations/remus_models.md`` and ``.tex``.

What it shows:

1. ``paper-remus-3dof`` (nonlinear, speed-scaled) linearizes to exactly Eq 19.
2. ``remus100-3dof``, the horizontal-plane reduction of the 6DOF ``remus100``
   (Prestero 2001), linearized at the same trim (u = 1.5 m/s, v = r = 0, rudder = 0,
   thrust balancing the drag), side by side with Eq 19: every entry, the
   eigenvalues, and where and by how much they differ.
3. Why remus100-3dof has an unstable sway-yaw mode: the force derivatives each
   model stands for, the straight-line stability criterion, and a published
   revision of the steering derivatives for comparison.
4. The vertical plane of the 6DOF remus100: why it dives with the stern plane at 0
   and cannot hold depth at 1.0 m/s (section 7), from the same Munk-dominated lift
   coefficient (M_uw = -N_uv), checked against the hand heave/pitch balance.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from scipy.optimize import brentq, fsolve

from symform.fleet.vehicle import augment_path_following
from symform.numeric import NumericModel
from symform.report.document import ROUNDING_LEVEL, Document, format_difference, format_number
from symform.vehicles import load
from symform.vehicles.prestero import INPUT_SYMBOLS, assemble_body

SPEED = 1.5  # m/s, the paper's operating condition x_o = [1.5 0 0 0]

# The paper's printed Eq 19 (the thing compared against; never used to build a model).
EQ19_A = np.array(
    [[-0.37, 0, 0, 0], [0, -2.78, -0.63, 0], [0, -5.00, -1.97, 0], [0, 0, 1, 0]], dtype=float
)
EQ19_B = np.array([[0.03, 0], [0, 0.28], [0, -1.60], [0, 0]], dtype=float)
STATES = ["u", "v", "r", "psi"]
INPUTS = ["thrust", "rudder"]


def _linear_4state(name: str):
    """A, B over (u v r psi) at the straight trim, plus the trim thrust."""
    lin = augment_path_following(load(name), SPEED)
    # path states (u v r theta_p d_perp): theta_p = psi for a path along x, so the
    # first four rows/columns are the (u v r psi) model of Eq 19.
    return lin.A[:4, :4], lin.B[:4, :], float(lin.trim.u[0])


def _eig_text(values: np.ndarray) -> list[str]:
    out = []
    for z in sorted(np.round(values, 10), key=lambda z: (z.real, abs(z.imag))):
        if abs(z.imag) < 1e-9:
            out.append(format_number(z.real))
        elif z.imag > 0:
            out.append(f"{format_number(z.real)} ± {format_number(z.imag)}i")
    return out


def _entries(A_p, B_p, A_r, B_r):
    rows = []
    for i, si in enumerate(STATES):
        for j, sj in enumerate(STATES):
            if EQ19_A[i, j] != 0 or abs(A_r[i, j]) > 1e-12:
                rows.append((f"A[{si}, {sj}]", EQ19_A[i, j], A_p[i, j], A_r[i, j]))
        for j, sj in enumerate(INPUTS):
            if EQ19_B[i, j] != 0 or abs(B_r[i, j]) > 1e-12:
                rows.append((f"B[{si}, {sj}]", EQ19_B[i, j], B_p[i, j], B_r[i, j]))
    return rows


def _ratio(paper: float, other: float) -> str:
    if paper == 0:
        return "-"
    return format_number(other / paper, "{:.3f}")


def build_document() -> Document:
    A_p, B_p, thrust_p = _linear_4state("paper-remus-3dof")
    A_r, B_r, thrust_r = _linear_4state("remus100-3dof")
    paper_model = load("paper-remus-3dof")
    reduced = load("remus100-3dof")
    remus = load("remus100")

    names = {"thrust": "u_{prop}", "rudder": r"\delta_r"}
    doc = Document("REMUS models: the paper's Eq 19 against Prestero's REMUS 100", names)
    doc.text(
        "The paper's example uses a linear 3DOF REMUS model (Eq 19, adapted from its "
        "reference [8]). symform ships two horizontal-plane models: `paper-remus-3dof`, a "
        "nonlinear model built so that it linearizes to Eq 19 exactly, and `remus100-3dof`, "
        "derived symbolically from the full 6DOF `remus100` built from Prestero's published "
        "coefficients (MIT/WHOI 2001). This report linearizes both at the paper's operating "
        f"point ($u = {format_number(SPEED)}$ m/s, $v = r = 0$, rudder $= 0$, thrust balancing "
        "the drag) and compares them with Eq 19 entry by entry."
    )

    doc.heading("1. paper-remus-3dof reproduces Eq 19")
    doc.text(
        "Surge drag is quadratic, sway/yaw damping scales with $u/U_{ref}$ (lift ~ $u v$, "
        "$u r$) and rudder force with $(u/U_{ref})|u/U_{ref}|$ (fin lift ~ $u^2 \\delta$); "
        "every scaled term also contains $v$, $r$ or the rudder, so its derivative with "
        "respect to $u$ vanishes on the straight trim. The model's right-hand side (rows "
        "$\\dot u, \\dot v, \\dot r$):"
    )
    doc.matrix(r"\begin{bmatrix}\dot u\\ \dot v\\ \dot r\end{bmatrix}", paper_model.f[:3, :])
    err = max(np.abs(A_p - EQ19_A).max(), np.abs(B_p - EQ19_B).max())
    agreement = (
        "equals the printed Eq 19 exactly (every entry identical in floating point)"
        if err == 0
        else f"equals the printed Eq 19 to rounding (every entry within {format_difference(err)[2:]})"
        if err < ROUNDING_LEVEL
        else f"differs from the printed Eq 19 by at most {format_number(err, '{:.1e}')}"
    )
    doc.text(
        f"($u_{{prop}}$ is the thrust in N, $\\delta_r$ the rudder angle in rad.) Its "
        f"Jacobian at the trim (thrust {format_number(thrust_p)} N) {agreement}."
    )

    doc.heading("2. remus100-3dof: Prestero's REMUS 100 in the horizontal plane")
    doc.text(
        "Derived from `remus100` by setting $w = p = q = \\phi = \\theta = 0$, $z$ fixed and "
        "stern plane $= 0$, and solving the $u, v, r$ rows of $M \\dot\\nu = F$ with the "
        "reduced mass matrix (rows and columns $u, v, r$ of $M = M_{RB} + M_A$); taking rows "
        "of $M^{-1} F$ instead would keep the roll and pitch accelerations that the "
        "constraint forbids (sway couples to roll through $-m z_g$)."
    )
    doc.matrix("M_{uvr}", np.array(reduced.M.evalf(), dtype=float), fmt="{:.4g}")
    doc.text(
        f"Trim thrust at {format_number(SPEED)} m/s: {format_number(thrust_r)} N "
        f"($-X_{{u|u|}} U^2$; Prestero's nominal {format_number(remus.metadata['nominal_thrust'])}"
        f" N gives {format_number(np.sqrt(remus.metadata['nominal_thrust'] / 1.62), '{:.3f}')} "
        "m/s). Linearization, states $(u, v, r, \\psi)$, inputs (thrust, rudder):"
    )
    doc.matrix("A_{remus100-3dof}", A_r, fmt="{:.4g}")
    doc.matrix("B_{remus100-3dof}", B_r, fmt="{:.4g}")

    doc.heading("3. Side by side")
    rows = []
    for label, paper, mine, prestero in _entries(A_p, B_p, A_r, B_r):
        rows.append(
            (
                f"`{label}`",
                format_number(paper, "{:.4g}"),
                format_number(mine, "{:.4g}"),
                format_number(prestero, "{:.4g}"),
                format_number(prestero - paper, "{:+.4g}"),
                _ratio(paper, prestero),
            )
        )
    doc.table(
        ["entry", "Eq 19 (paper)", "paper-remus-3dof", "remus100-3dof", "difference", "ratio"],
        rows,
    )
    eig_paper = _eig_text(np.linalg.eigvals(EQ19_A))
    eig_mine = _eig_text(np.linalg.eigvals(A_p))
    eig_prestero = _eig_text(np.linalg.eigvals(A_r))
    doc.text("Eigenvalues of A (1/s), sorted by real part:")
    doc.table(
        ["Eq 19 (paper)", "paper-remus-3dof", "remus100-3dof"],
        list(zip(eig_paper, eig_mine, eig_prestero)),
    )

    doc.heading("4. Where they differ, and by how much")
    lat_p, lat_r = np.linalg.eigvals(EQ19_A[1:3, 1:3]), np.linalg.eigvals(A_r[1:3, 1:3])
    unstable = float(lat_r.real.max())
    m_surge = float(reduced.M[0, 0])
    xuu_equiv = EQ19_A[0, 0] * m_surge / (2 * SPEED)
    close, far = [], []
    for label, paper, _, prestero in _entries(A_p, B_p, A_r, B_r):
        if label.endswith("psi]") or (label == "A[psi, r]"):
            continue
        rel = abs(prestero - paper) / abs(paper) if paper else np.inf
        text = f"`{label}` {format_number(prestero, '{:.3g}')} vs {format_number(paper, '{:.3g}')}"
        (close if rel <= 0.1 else far).append(
            text + f" ({format_number(100 * (prestero - paper) / paper, '{:+.1f}')} %)"
        )
    doc.text(
        "Within 10 % of Eq 19: " + "; ".join(close) + ". These are the entries fixed by the "
        "mass matrix and the fin lift: the control matrix and the sway-yaw coupling agree "
        "closely, which is consistent with Eq 19 having been derived from the same vehicle "
        f"data (e.g. $1/(m - X_{{\\dot u}}) = {format_number(B_r[0, 0], '{:.4f}')}$ "
        "1/kg against the paper's 0.03)."
    )
    doc.text(
        "Off by more than 10 %: " + "; ".join(far) + ". The paper's model is much more "
        "strongly damped in surge, sway and yaw than Prestero's coefficients give at "
        f"{format_number(SPEED)} m/s: Prestero's axial drag $X_{{u|u|}} = -1.62$ kg/m gives "
        f"$\\partial \\dot u/\\partial u = {format_number(A_r[0, 0], '{:.3g}')}$ 1/s (Eq 19's "
        f"$-0.37$ would need $X_{{u|u|}} = {format_number(xuu_equiv, '{:.3g}')}$ kg/m), and his "
        "sway and yaw damping at $v = r = 0$ come only from the lift terms ($Y_{uv}$, "
        "$Y_{ur}$, $N_{uv}$, $N_{ur}$); the quadratic cross-flow drag ($Y_{v|v|}$, "
        "$N_{r|r|}$) has zero slope there, so the choice between $Y_{v|v|} = -131$ and "
        "$-1310$ kg/m does not affect this comparison."
    )
    doc.text(
        "Stability: the sway-yaw block of Eq 19 has eigenvalues "
        + ", ".join(_eig_text(lat_p))
        + " (stable). The sway-yaw block of remus100-3dof has eigenvalues "
        + ", ".join(_eig_text(lat_r))
        + (
            f": one is positive ({format_number(unstable, '{:.3g}')} 1/s), i.e. with "
            "Prestero's coefficients the REMUS 100 is directionally unstable at "
            f"{format_number(SPEED)} m/s without a heading controller (Section 5 shows why "
            "and that it is not a modelling error). Controllers designed on Eq 19 therefore "
            "cannot be assumed to stabilise remus100-3dof without re-checking."
            if unstable > 0
            else " (stable)."
        )
    )

    _instability_section(doc, reduced, remus, A_r, B_r, A_p, B_p)

    doc.heading("6. Data choices in remus100")
    doc.text(
        "Prestero's combined coefficients include added-mass parts that symform obtains "
        "from $C_A(\\nu)$; the lift part used is combined minus the $C_A$ part:"
    )
    split = remus.metadata["lift_split"]
    doc.table(
        ["coefficient", "combined (Prestero)", "from C_A", "lift (used)"],
        [
            (k, format_number(s["combined"]), format_number(s["added_mass"]),
             format_number(s["lift"]))
            for k, s in split.items()
        ],
    )  # fmt: skip
    doc.text(
        "Where published sources disagree (details in `symform/vehicles/data/remus100.toml`): "
        "$Y_{v|v|} = Z_{w|w|} = -131$ kg/m (Prestero prints $-1310$ for $Y_{v|v|}$, a factor-10 "
        "slip for an axisymmetric hull); $K_{\\dot p} = -0.0704$ kg m$^2$ (one restatement "
        "$-0.0141$, which is what Prestero's printed $M_{rp} = 4.86$ implies); $W = 299$ N, "
        "$B = 306$ N; $N_{uu\\delta_r} = -6.15$; fin limits $\\pm 13.6$ deg; maximum thrust "
        "10 N (drag balance at the rated 2.5 m/s). Of these only $N_{uu\\delta_r}$ enters the "
        "comparison above (through `B[r, rudder]`); $K_{\\dot p}$, $W$, $B$ and $Z_{w|w|}$ "
        "drop out with roll and pitch constrained, and $Y_{v|v|}$ has zero slope at $v = 0$."
    )
    _vertical_plane_section(doc, remus)
    return doc


# Linear steering derivatives as restated by a third party, for comparison only: the
# REMUS coefficient script of D. Sgarioto (DTA, 2006) distributed with Hall and Anstee's
# DSTO report "Trim calculation methods for a dynamical model of the REMUS 100 AUV",
# whose comment attributes "revised values of some linear coefficients" to Fodrea (NPS
# thesis, 2002). Values at U = 1.5 m/s (SI): Y_v from its formula Z_wc + Z_wl + Z_wf and
# N_r from M_qc + M_qa + M_qf (axisymmetry); Y_r and N_v as given there.
FODREA_STEERING = {"Y_v": -65.55, "Y_r": 2.2, "N_v": -4.47, "N_r": -6.735}

_DERIVATIVES = {  # name in the report: (LaTeX name, Prestero's formula)
    "Y_v": ("Y_v", r"Y_{uv} U"),
    "Y_r": ("Y_r - m U", r"(Y_{ur} - m) U"),
    "N_v": ("N_v", r"N_{uv} U"),
    "N_r": ("N_r", r"N_{ur} U"),
    "Y_delta": (r"Y_{\delta_r}", r"Y_{uu\delta_r} U^2"),
    "N_delta": (r"N_{\delta_r}", r"N_{uu\delta_r} U^2"),
}


def _force_derivatives(M2: np.ndarray, A: np.ndarray, B: np.ndarray) -> dict[str, float]:
    """Sway-yaw force/moment derivatives ``M_vr [A_vr | B_vr]`` of a linear model."""
    K, F = M2 @ A[1:3, 1:3], M2 @ B[1:3, 1]
    return {
        "Y_v": K[0, 0], "Y_r": K[0, 1], "N_v": K[1, 0], "N_r": K[1, 1],
        "Y_delta": F[0], "N_delta": F[1],
    }  # fmt: skip


def _instability_section(doc: Document, reduced, remus, A_r, B_r, A_p, B_p) -> None:
    """Section 5: is the positive sway-yaw eigenvalue of remus100-3dof a modelling error?"""
    c = {k: v["value"] for k, v in remus.metadata["coefficients"].items()}
    U, m = SPEED, c["m"]
    M2 = np.array(reduced.M.evalf(), dtype=float)[1:3, 1:3]
    published = {
        "Y_v": c["Yuv"] * U, "Y_r": (c["Yur"] - m) * U, "N_v": c["Nuv"] * U,
        "N_r": c["Nur"] * U, "Y_delta": c["Yuudr"] * U**2, "N_delta": c["Nuudr"] * U**2,
    }  # fmt: skip
    ours = _force_derivatives(M2, A_r, B_r)
    implied = _force_derivatives(M2, A_p, B_p)

    doc.heading("5. Is the unstable sway-yaw mode a modelling error?")
    doc.text(
        "Multiplying each model's sway-yaw accelerations by the reduced mass matrix "
        "$M_{vr}$ (rows and columns $v, r$ of $M_{uvr}$) gives the force and moment "
        "derivatives it stands for. For remus100-3dof they must be Prestero's combined "
        r"coefficients (his $Y = \dots + Y_{uv} u v + (Y_{ur} - m) u r + Y_{uu\delta_r} u^2 "
        r"\delta_r$ and $N = \dots + N_{uv} u v + N_{ur} u r + N_{uu\delta_r} u^2 \delta_r$ "
        "at $u = U$); for Eq 19 they are what the paper's matrix implies on the same mass "
        "matrix:"
    )
    rows = []
    for key, (name, formula) in _DERIVATIVES.items():
        rows.append(
            (
                f"${name}$",
                f"${formula}$ = {format_number(published[key], '{:.4g}')}",
                format_number(ours[key], "{:.4g}"),
                format_number(implied[key], "{:.4g}"),
                format_number(implied[key] - published[key], "{:+.3g}"),
            )
        )
    doc.table(
        ["derivative", "Prestero (remus100.toml)", "remus100-3dof", "implied by Eq 19",
         "Eq 19 - Prestero"],
        rows,
    )  # fmt: skip
    coupling = max(
        abs(implied[k] - published[k]) / abs(published[k])
        for k in ("Y_r", "N_v", "Y_delta", "N_delta")
    )
    d_yv = implied["Y_v"] - published["Y_v"]
    d_nr = implied["N_r"] - published["N_r"]
    doc.text(
        "The chain is right: the remus100-3dof column equals Prestero's coefficients (the "
        r"added-mass parts come back out of $C_A(\nu)$ and the lift split; nothing is "
        "counted twice). The coupling and rudder derivatives implied by Eq 19 agree with "
        f"Prestero's to within {format_number(100 * coupling, '{:.1f}')} % and have the same "
        "signs, so Eq 19 uses the same sign conventions for $Y_{ur}$, $N_{uv}$ and the "
        "rudder as this model: no sign flip explains the difference. Eq 19 differs only on "
        f"the diagonal, by $\\Delta Y_v = {format_number(d_yv, '{:.4g}')}$ kg/s and "
        f"$\\Delta N_r = {format_number(d_nr, '{:.3g}')}$ kg m$^2$/s of extra linear damping. "
        "(The first is numerically Prestero's printed $Y_{v|v|} = -1310$ kg/m times 0.1 m/s, "
        "as a linearization of the cross-flow drag about a non-zero sway velocity would give; "
        "the paper does not say how Eq 19 was obtained, so this is a guess, not a finding.)"
    )
    criterion = published["Y_v"] * published["N_r"] - published["N_v"] * published["Y_r"]
    neutral_nuv = published["Y_v"] * published["N_r"] / published["Y_r"] / U
    munk = remus.metadata["lift_split"]["Nuv"]["added_mass"]
    doc.text(
        "The straight-line stability criterion $C = Y_v N_r - N_v (Y_r - m U)$ ($C > 0$: "
        "stable) with Prestero's derivatives is "
        f"$({format_number(published['Y_v'], '{:.4g}')})({format_number(published['N_r'], '{:.4g}')})"
        f" - ({format_number(published['N_v'], '{:.4g}')})"
        f"({format_number(published['Y_r'], '{:.4g}')}) = {format_number(criterion, '{:.4g}')}$: "
        "the destabilising yaw moment from sideslip (the Munk moment, "
        f"{format_number(munk, '{:.4g}')} kg of $N_{{uv}} = {format_number(c['Nuv'])}$ kg, only "
        "partly offset by hull and fin lift) together with the sway-yaw coupling "
        "$Y_r - m U$ outweighs the sway and yaw damping. With the other derivatives unchanged "
        f"the vehicle would be neutrally stable at $N_{{uv}} = {format_number(neutral_nuv, '{:.3g}')}$ "
        "kg. This is what Prestero's published coefficients imply, not an artefact of "
        "symform: Prestero-based public simulators (e.g. `REMUS.m` in the GitHub repository "
        "ArizaWilmerUTAS/Path-Following) write the sway and yaw equations with the same "
        "terms, values and signs, hence the same linearization."
    )
    # Prestero's combined Y_uv (-28.6) equals his hull-lift part alone; adding the fin
    # part Y_uvf = -Y_uudr (same fins as the rudder) is the one plausible omission.
    K_fin = np.linalg.solve(M2, M2 @ A_r[1:3, 1:3] + np.array([[-c["Yuudr"] * U, 0], [0, 0]]))
    fin_eig = float(np.linalg.eigvals(K_fin).real.max())
    arm = format_number(c["Nuudr"] / c["Yuudr"], "{:.3g}")
    doc.text(
        "The other suspects change nothing qualitatively: the fin lift's lever arm is "
        rf"consistent ($N_{{uu\delta_r}}/Y_{{uu\delta_r}} = {arm}$ m, the fin position; the "
        "same arm gives the fin parts of $Y_{ur}$ and $N_{ur}$ in section 6), the Munk moment "
        "is counted once (section 6), and adding the fin part "
        rf"$Y_{{uvf}} = -Y_{{uu\delta_r}} = {format_number(-c['Yuudr'])}$ kg/m that "
        "Prestero's combined $Y_{uv}$ seems to lack only moves the unstable eigenvalue to "
        f"{format_number(fin_eig, '{:.3g}')} 1/s."
    )
    K_f = np.array(
        [[FODREA_STEERING["Y_v"], FODREA_STEERING["Y_r"] - m * U],
         [FODREA_STEERING["N_v"], FODREA_STEERING["N_r"]]]
    )  # fmt: skip
    K_f_alt = K_f.copy()
    K_f_alt[0, 1] = FODREA_STEERING["Y_r"]
    eig_f = _eig_text(np.linalg.eigvals(np.linalg.solve(M2, K_f)))
    eig_f_alt = _eig_text(np.linalg.eigvals(np.linalg.solve(M2, K_f_alt)))
    f = {k: format_number(v) for k, v in FODREA_STEERING.items()}
    doc.text(
        "Later restatements revised exactly these linear steering derivatives: the REMUS "
        "coefficient script of Sgarioto (DTA, 2006) that accompanies Hall and Anstee's DSTO "
        "trim report attributes revised linear coefficients to Fodrea (NPS, 2002), at 1.5 m/s "
        f"$Y_v = {f['Y_v']}$, $Y_r = {f['Y_r']}$, $N_v = {f['N_v']}$, $N_r = {f['N_r']}$ (SI "
        "units): a yaw moment from sideslip about eight times smaller than Prestero's "
        f"{format_number(published['N_v'], '{:.3g}')}. On the same mass matrix their sway-yaw "
        f"block has eigenvalues {', '.join(eig_f)} (reading their $Y_r$ as already including "
        f"$-m U$: {', '.join(eig_f_alt)}), stable either way. So the instability is a property "
        "of Prestero's published $N_{uv}$, and remus100 keeps his value as published. A user "
        "who needs an open-loop stable REMUS in the plane should put revised steering "
        "derivatives in their own vehicle file, or use paper-remus-3dof."
    )


# ------------------------------------------------------------ vertical plane (section 7)
# Fodrea's identified dive-plane moment derivative at ~1.5 m/s, from the same Sgarioto
# (DTA 2006) script: "Mw = -9.3" (SI), where Prestero's M_uw U is +36.
FODREA_MW = -9.3
# Net buoyancy in Sgarioto's script for Hall and Anstee (DSTO-TR-2576): B = W + 0.75 lbf.
HALL_ANSTEE_NET_BUOYANCY = 0.75 * 4.44822162
LEVEL_SPEEDS = (0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5)


def _heave_pitch(c, u, w, theta, ds):
    """Prestero's heave and pitch equations in steady straight flight (q = v = p = r =
    phi = 0, x_g = x_b = z_b = 0), typed from his thesis: residuals of the Z and M rows."""
    Z = ((c["W"] - c["B"]) * np.cos(theta) + c["Zww"] * w * abs(w) + c["Zuw"] * u * w
         + c["Zuuds"] * u**2 * ds)  # fmt: skip
    M = (-c["zg"] * c["W"] * np.sin(theta) + c["Mww"] * w * abs(w) + c["Muw"] * u * w
         + c["Muuds"] * u**2 * ds)  # fmt: skip
    return [Z, M]


def _level_by_hand(c, u):
    """Level flight: (theta, stern plane) with w = u tan(theta)."""
    res = lambda z: _heave_pitch(c, u, u * np.tan(z[0]), z[0], z[1])  # noqa: E731
    for guess in ([-0.05, -0.1], [-0.4, 0.0]):  # cruise; slow (steep pitch)
        th, ds = fsolve(res, guess, xtol=1e-12)
        if np.abs(res([th, ds])).max() < 1e-9:
            return float(th), float(ds)
    raise RuntimeError(f"no level balance found at u = {u} m/s")


def _free_by_hand(c, u, ds=0.0):
    """Stern plane fixed: (theta, w, dive angle) of the steady straight path."""
    res = lambda z: _heave_pitch(c, u, z[1], z[0], ds)  # noqa: E731
    th, w = fsolve(res, [0.0, 0.0], xtol=1e-12)
    assert np.abs(res([th, w])).max() < 1e-9
    return float(th), float(w), float(-(th - np.arctan2(w, u)))


def _numeric(remus, c, name):
    body = assemble_body(c)
    model = body.model(name, inputs=list(INPUT_SYMBOLS), input_bounds=remus.input_bounds,
                       metadata={"reference_speed": SPEED})  # fmt: skip
    return NumericModel(model, cache=False)


def _deg(rad: float, fmt: str = "{:.3g}") -> str:
    return format_number(np.rad2deg(rad), fmt)


def _vertical_plane_section(doc: Document, remus) -> None:
    """Section 7: stern plane 0 gives a dive; level flight needs a large stern plane."""
    c = {k: v["value"] for k, v in remus.metadata["coefficients"].items()}
    U, m = SPEED, c["m"]
    lim = remus.input_bounds["stern_plane"][1]
    shipped = NumericModel(remus, cache=False)
    S, I = shipped.states, shipped.inputs
    level = shipped.trim(speed=U)
    free = shipped.trim(speed=U, dive_angle=None, stern_plane=0.0)

    def excess(speed):
        return abs(_level_by_hand(c, speed)[1]) - lim

    grid = np.linspace(0.4, 2.5, 43)
    edges = [brentq(excess, a, b, xtol=1e-6) for a, b in zip(grid, grid[1:])
             if excess(a) * excess(b) < 0]  # fmt: skip
    bounds = [grid[0], *edges, grid[-1]]
    feasible = [(a, b) for a, b in zip(bounds, bounds[1:]) if excess(0.5 * (a + b)) < 0]
    feasible_text = " and ".join(
        f"{format_number(a, '{:.3g}')} to {format_number(b, '{:.3g}')}" for a, b in feasible
    )
    level_dev = abs(level.u[I.index("stern_plane")] - _level_by_hand(c, U)[1])

    doc.heading("7. The vertical plane: why remus100 dives with the stern plane at 0")
    doc.text(
        f"Observed (numeric layer, shipped remus100): level flight at {format_number(U)} m/s "
        f"trims at pitch {_deg(level.x[S.index('theta')])} deg with stern plane "
        f"{_deg(level.u[I.index('stern_plane')])} deg (roll "
        f"{_deg(level.x[S.index('phi')])} deg from the propeller torque); with the stern "
        f"plane held at 0 the positively buoyant vehicle flies a steady "
        f"{_deg(free.dive_angle)} deg *dive* at pitch {_deg(free.x[S.index('theta')])} deg; "
        f"and (hand balance, (d) below) level flight within the {_deg(lim)} deg fin limit "
        "exists, for speeds from "
        f"{format_number(grid[0])} to {format_number(grid[-1])} m/s, only from "
        f"{feasible_text} m/s (no level trim at 1 m/s)."
        " Each of these is what Prestero's heave and pitch "
        "equations give, not a sign or double-counting error in symform:"
    )
    # (a) the model's linearization equals the hand formula
    neutral = dict(c, B=c["W"], Kprop=0.0)
    nm = _numeric(remus, neutral, "remus100-neutral")
    lin = nm.linearize(nm.trim(speed=U))
    idx = [nm.states.index(s) for s in ("u", "w", "q", "theta")]
    A = np.asarray(lin.A)[np.ix_(idx, idx)]
    Bs = np.asarray(lin.B)[idx, nm.inputs.index("stern_plane")]
    M_vp = np.array([
        [m - c["Xudot"], 0, m * c["zg"], 0], [0, m - c["Zwdot"], -c["Zqdot"], 0],
        [m * c["zg"], -c["Mwdot"], c["Iyy"] - c["Mqdot"], 0], [0, 0, 0, 1],
    ])  # fmt: skip
    d = {
        "Z_w": c["Zuw"] * U, "Z_q": (c["Zuq"] + m) * U, "M_w": c["Muw"] * U,
        "M_q": c["Muq"] * U, "M_theta": -c["zg"] * c["W"], "Z_ds": c["Zuuds"] * U**2,
        "M_ds": c["Muuds"] * U**2,
    }  # fmt: skip
    K = np.array([[2 * c["Xuu"] * U, 0, 0, 0], [0, d["Z_w"], d["Z_q"], 0],
                  [0, d["M_w"], d["M_q"], d["M_theta"]], [0, 0, 1, 0]])  # fmt: skip
    A_hand = np.linalg.solve(M_vp, K)
    B_hand = np.linalg.solve(M_vp, [0, d["Z_ds"], d["M_ds"], 0])
    err = max(np.abs(A - A_hand).max(), np.abs(Bs - B_hand).max())
    doc.text(
        "**(a) Linearization.** Made neutrally buoyant and without propeller torque (so the "
        f"straight run is exactly $u = {format_number(U)}$ m/s, everything else 0), the "
        "numeric layer's $(u, w, q, \\theta)$ block equals $M_{vp}^{-1} K$ written by hand "
        "from Prestero's combined coefficients, with $M_{vp}$ the $u, w, q$ rows and columns "
        "of $M_{RB} + M_A$ and the derivatives below (largest difference "
        f"{format_number(err, '{:.1e}')}; tests/vehicles/test_remus100_vertical_plane.py "
        "also checks the nonlinear $X, Z, M$ rows term by term against his printed equations):"
    )
    names = {
        "Z_w": ("Z_w", "Z_{uw} U"), "Z_q": ("Z_q + m U", "(Z_{uq} + m) U"),
        "M_w": ("M_w", "M_{uw} U"), "M_q": ("M_q", "M_{uq} U"),
        "M_theta": (r"M_\theta", "-z_g W"), "Z_ds": (r"Z_{\delta_s}", r"Z_{uu\delta_s} U^2"),
        "M_ds": (r"M_{\delta_s}", r"M_{uu\delta_s} U^2"),
    }  # fmt: skip
    doc.table(
        ["derivative", "Prestero", "value (SI)"],
        [(f"${n}$", f"${f}$", format_number(d[k], "{:.4g}")) for k, (n, f) in names.items()],
    )
    doc.matrix("A_{u w q \\theta}", A, fmt="{:.4g}")
    doc.text(
        "Eigenvalues (1/s): " + ", ".join(_eig_text(np.linalg.eigvals(A))) + ". The "
        "dive-plane pair has a positive real part: with Prestero's coefficients the REMUS "
        f"100 is unstable in pitch at {format_number(U)} m/s without a depth controller."
    )
    # (b) signs
    x_fin = -c["Muuds"] / c["Zuuds"]
    split = remus.metadata["lift_split"]["Muw"]
    crit = d["Z_w"] * d["M_q"] - d["M_w"] * d["Z_q"]
    neutral_muw = d["Z_w"] * d["M_q"] / d["Z_q"] / U
    doc.text(
        "**(b) Signs.** Positive stern plane gives $Z_{uu\\delta_s} < 0$ (tail lifted) and "
        "$M_{uu\\delta_s} < 0$ (nose down), the force and moment of one fin at "
        f"$x = -M_{{uu\\delta_s}}/Z_{{uu\\delta_s}} = {format_number(x_fin, '{:.3g}')}$ m, "
        "aft of the CB; the fin parts of $Z_{uq}$, $M_{uq}$ and $M_{uw}$ are that same fin "
        "(stabilising). A sign slip between force and moment would put the fin at the bow; "
        "flipping both only relabels the input and cannot change the flight with the stern "
        "plane at 0. What decides the vertical plane is $M_{uw}$: Prestero's combined "
        f"$M_{{uw}} = {format_number(c['Muw'])}$ kg is the Munk moment "
        f"$-(Z_{{\\dot w}} - X_{{\\dot u}}) = {format_number(split['added_mass'], '{:.4g}')}$ kg "
        f"(destabilising) plus only {format_number(split['lift'], '{:.4g}')} kg of hull and fin "
        "lift (restoring): positive, so the hull is statically unstable in pitch (centre of "
        "pressure ahead of the CB), exactly as $N_{uv} = -M_{uw}$ makes it directionally "
        "unstable (section 5). The dive-plane criterion "
        "$Z_w M_q - M_w (Z_q + m U)$ is "
        f"$({format_number(d['Z_w'], '{:.4g}')})({format_number(d['M_q'], '{:.4g}')}) - "
        f"({format_number(d['M_w'], '{:.4g}')})({format_number(d['Z_q'], '{:.4g}')}) = "
        f"{format_number(crit, '{:.4g}')}$, the same number as the sway-yaw one by axisymmetry; "
        f"it would vanish at $M_{{uw}} = {format_number(neutral_muw, '{:.3g}')}$ kg. The "
        f"hydrostatic moment $-z_g W \\sin\\theta$ ({format_number(d['M_theta'], '{:.4g}')} "
        "N m/rad) is too weak against $M_w$ to stabilise it at this speed."
    )
    # (c) why a dive
    th, w, dive = _free_by_hand(c, U)
    nb = _numeric(remus, dict(c, Kprop=0.0), "remus100-noprop")
    nb_free = nb.trim(speed=U, dive_angle=None, stern_plane=0.0)
    diff = abs(nb_free.dive_angle - dive)
    stable = dict(c, Muw=FODREA_MW / U)
    agreement = (
        "to better than 1e-9"
        if diff < 1e-9
        else "only to " + format_number(np.rad2deg(diff), "{:.1e}")
    )
    K_fodrea = K.copy()
    K_fodrea[2, 1] = FODREA_MW
    th_s, w_s, dive_s = _free_by_hand(stable, U)
    doc.text(
        "**(c) Why a dive, not a climb.** In steady straight flight with the stern plane at "
        "0 the heave balance $Z_{uw} u w + Z_{w|w|} w|w| = (B - W) \\cos\\theta$ needs "
        f"$w < 0$ to push the {format_number(c['B'] - c['W'])} N net buoyancy down "
        "($Z_{uw} < 0$), and the pitch balance $M_{uw} u w + M_{w|w|} w|w| = z_g W "
        "\\sin\\theta$ then gives $\\sin\\theta$ the sign of $M_{uw} w$: nose down for "
        "$M_{uw} > 0$. The pitch is steeper than the angle of attack, so the path dives. By "
        f"hand (roll-free): pitch {_deg(th, '{:.4g}')} deg, $w = {format_number(w, '{:.4g}')}$ "
        f"m/s, dive {_deg(dive, '{:.4g}')} deg; the numeric trim of remus100 without the "
        f"propeller torque agrees {agreement} deg. A "
        "statically stable hull ($M_{uw} < 0$) would pitch nose up and climb: with Fodrea's "
        f"identified $M_w = {format_number(FODREA_MW)}$ (section 5's source; "
        f"$M_{{uw}} = {format_number(FODREA_MW / U, '{:.3g}')}$ kg at {format_number(U)} m/s) "
        f"the same balance gives pitch {_deg(th_s)} deg and a {_deg(-dive_s)} deg climb, "
        "and the dive-plane eigenvalues become "
        + ", ".join(_eig_text(np.linalg.eigvals(np.linalg.solve(M_vp, K_fodrea))))
        + " (stable)."
    )
    # (d) level flight versus speed
    rows = []
    hall = dict(c, B=c["W"] + HALL_ANSTEE_NET_BUOYANCY)
    for speed in LEVEL_SPEEDS:
        th, ds = _level_by_hand(c, speed)
        th_h, ds_h = _level_by_hand(hall, speed)
        rows.append((
            format_number(speed), _deg(th), _deg(ds),
            "yes" if abs(ds) <= lim else "no", _deg(th_h), _deg(ds_h),
            "yes" if abs(ds_h) <= lim else "no",
        ))  # fmt: skip
    doc.text(
        "**(d) Holding depth.** Level flight needs the stern plane to supply the nose-up "
        "moment that the Munk moment takes away. The hand balance (roll-free; the shipped "
        "model with its propeller roll needs a stern plane within "
        f"{_deg(level_dev, '{:.2g}')} deg of it at {format_number(U)} m/s) for Prestero's "
        f"{format_number(c['B'] - c['W'])} N net buoyancy and for the "
        "$B = W + 0.75$ lbf of Sgarioto's script for Hall and Anstee ("
        f"{format_number(HALL_ANSTEE_NET_BUOYANCY, '{:.3g}')} N):"
    )
    doc.table(
        ["u (m/s)", "pitch (deg)", "stern plane (deg)", f"within {_deg(lim)} deg",
         "pitch, 3.34 N", "stern plane, 3.34 N", "within"],
        rows,
    )  # fmt: skip
    doc.text(
        "The gap near 1 m/s is real physics of the data: as the speed falls the Munk "
        "moment and the fin authority both fall as $u^2$, but the pitch needed to push the "
        "net buoyancy down grows as $1/u^2$ and the required stern plane with it, until near "
        "0.5 m/s the hydrostatic moment of that steep pitch balances the Munk moment by "
        "itself. Conclusion: remus100 keeps Prestero's vertical-plane coefficients "
        "as published (they are the ones his simulation was verified with); its open-loop "
        "dive and its depth-keeping limits are properties of that data, shared with every "
        "restatement that uses his $M_{uw} = 24$ kg (e.g. `REMUS.m` in "
        "ArizaWilmerUTAS/Path-Following, Sgarioto's script). Prestero's own discussion of "
        "open-loop pitch stability (his chapter 5) was not available to this check. A user "
        "who needs a passively stable REMUS should supply revised dive-plane derivatives "
        "(e.g. Fodrea's) and a smaller net buoyancy in their own vehicle file."
    )


def main(out_dir: Path | str = Path("reports/derivations")) -> list[Path]:
    """Write ``remus_models.md`` and ``remus_models.tex`` into ``out_dir``."""
    return build_document().write(Path(out_dir), "remus_models")


if __name__ == "__main__":
    for path in main(*sys.argv[1:2]):
        print(path)
