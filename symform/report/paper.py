"""``symform report``: the paper reproduced end to end as one deterministic report.

The report is assembled from the layers' public APIs, section by section, each
section saying which command regenerates it. Nothing here computes what a layer
already computes; this module only asks, compares against the paper's printed
numbers and writes.

Outputs (under ``out_dir``, default ``reports/``):

* ``paper_reproduction.md`` and ``paper_reproduction.html`` (offline, MathML),
* ``figures/*.png`` and ``figures/*.svg``,
* ``derivations/*`` and ``certificates.md`` (written by the derivation scripts), each
  Markdown report with its HTML page.

Every number is printed at the precision its computation guarantees (solver-dependent
ones as verified bounds, see :func:`~symform.report.document.format_lower_bound`), so
the committed report regenerates byte-identically on another machine; the closing
provenance block records the release, the library versions and the command.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from symform._progress import Progress
from symform._progress import progress as progress_bar
from symform.errors import SymformError
from symform.report.derivations import derivation_scripts, write_html_page
from symform.report.document import (
    Document,
    format_difference,
    format_lower_bound,
    format_number,
    format_upper_bound,
)
from symform.report.html import markdown_to_html
from symform.report.provenance import provenance_markdown

__all__ = ["build_report", "PAPER_EQ24_A", "PAPER_EQ24_B", "PAPER_EQ26_A", "PAPER_EQ26_B"]

# The paper's printed matrices (Eq 24 and Eq 26): the thing the derived ones are
# compared against, never used to compute anything.
PAPER_EQ24_A = np.array([
    [-0.37, 0, 0, 0, 0],
    [0, -2.78, -0.63, 0, 0],
    [0, -5.00, -1.97, 0, 0],
    [0, 0, 1, 0, 0],
    [0, 1, 0, 1.5, 0],
])
PAPER_EQ24_B = np.array([[0.03, 0], [0, 0.28], [0, -1.60], [0, 0], [0, 0]])
PAPER_EQ26_A = np.block([[PAPER_EQ24_A, np.zeros((5, 1))],
                         [np.array([[-1, 0, 0, 0, 0, 0]])]])
PAPER_EQ26_B = np.vstack([PAPER_EQ24_B, np.zeros((1, 2))])
PAPER_EQ26_LEADER = np.array([[0], [0], [0], [0], [0], [1.0]])

REPORT_NAME = "paper_reproduction"

#: When the 6DOF example's communication-loss variant loses the broadcast (s).
COMM_LOSS_6DOF = 30.0


@dataclass
class _Context:
    out_dir: Path
    progress: bool
    figures: list[Path] = field(default_factory=list)
    bar: Progress = field(default_factory=Progress)

    @property
    def figure_dir(self) -> Path:
        return self.out_dir / "figures"

    def figure_link(self, path: Path) -> str:
        return path.relative_to(self.out_dir).as_posix()


def _repo_root() -> Path:
    import symform

    return Path(symform.__file__).resolve().parent.parent


def _fmt(x: float) -> str:
    return format_number(x, "{:.6g}")


def _complex(z: complex) -> str:
    z = complex(z)
    if abs(z.imag) < 1e-12:
        return _fmt(z.real)
    sign = "+" if z.imag >= 0 else "-"
    return f"{_fmt(z.real)} {sign} {_fmt(abs(z.imag))}j"


def _row(values) -> str:
    return "[" + ", ".join(_fmt(v) for v in np.ravel(values)) + "]"


def _clean(values, tol: float = 1e-10) -> np.ndarray:
    """Round round-off (|x| < tol) to an exact zero so tables do not print -0.0000."""
    arr = np.array(values, dtype=float)
    arr[np.abs(arr) < tol] = 0.0
    return arr


def _sorted_eigs(values) -> list[complex]:
    vals = np.asarray(values, dtype=complex)
    return sorted(vals.tolist(), key=lambda z: (round(z.real, 9), round(z.imag, 9)))


def _matrix_comparison(doc: Document, name: str, derived: np.ndarray, printed: np.ndarray,
                       rows: list[str], cols: list[str]) -> float:
    """Table of derived vs printed entries with the difference; returns the max |diff|."""
    table = []
    for i, r in enumerate(rows):
        for j, c in enumerate(cols):
            d, p = float(derived[i, j]), float(printed[i, j])
            if d == 0.0 and p == 0.0:
                continue
            table.append([f"{name}[{r}, {c}]", _fmt(d), _fmt(p), format_difference(d - p)])
    doc.table(["entry", "derived", "paper", "difference"], table)
    return float(np.max(np.abs(derived - printed)))


# --------------------------------------------------------------------------- sections
def _section_derivations(doc: Document, ctx: _Context) -> None:
    from symform.report.derivations import run_derivations
    from symform.symbolic import (
        formation_error_neglected_terms,
        prove_separation_rate,
        trig_reduce,
    )

    files = run_derivations(ctx.out_dir / "derivations", progress=ctx.bar)
    doc.heading("1. Section II: the derivations")
    doc.text("Regenerate with `symform derive --out reports/derivations` (part of "
             "`symform report`). Each derivation is a literate script in `derivations/` whose "
             "report explains every step:")
    rows = []
    for path in files:
        if path.suffix == ".md":
            rel = path.relative_to(ctx.out_dir).as_posix() if path.is_relative_to(ctx.out_dir) \
                else path.as_posix()
            first = path.read_text(encoding="utf-8").splitlines()[0].lstrip("# ").strip()
            rows.append([f"[{path.stem}]({rel})", first])
    doc.table(["report", "title"], rows)

    proof = prove_separation_rate()
    doc.heading("The separation-vector identity (Eq 8), proven", level=3)
    doc.text("With $d_{0i} = R_i^T (p_0 - p_i)$, $\\dot p = R x_v$ and "
             "$\\dot R = R\\,S(x_r)$, SymPy differentiates $d_{0i}$ and shows that the difference "
             "between $\\dot d_{0i}$ and the right-hand side of Eq 8 is the zero matrix:")
    doc.equation("\\dot d_{0i} = R_{0i} x'_{v0} - x_{vi} - x_r \\times d_{0i}", label="Eq 8")
    if not proof.proved:
        raise SymformError("the Eq 8 identity did not prove; see reports/derivations/"
                           "separation_vector.md")
    doc.identity("Eq 8 with $R_i = J_1(\\phi_i, \\theta_i, \\psi_i)$",
                 proof.residual_for_rotation.applyfunc(trig_reduce))
    doc.text("(The full derivation, including the generic-matrix residual "
             "$(I - R_i^T R_i) x_{vi}$, is in "
             "[derivations/separation_vector.md](derivations/separation_vector.md).)")
    doc.heading("What Eq 11 neglects", level=3)
    doc.text("Eq 11 keeps $\\dot e_{0i} = x_{v0} - x_{vi}$. The exact Eq 10 differs from it by "
             "the terms below, which vanish only for parallel frames ($R_{0i} = I$) and no "
             "rotation; the certificates of Section 5 bound their effect for nonzero relative "
             "headings:")
    doc.equation(formation_error_neglected_terms(), lhs="\\Delta \\dot e_{0i}")


def _section_models(doc: Document, ctx: _Context) -> None:
    from symform.fleet.vehicle import paper_leader_follower

    leader, follower = paper_leader_follower(1.5)
    doc.heading("2. Section IV models: Eq 24 and Eq 26 derived from the vehicle model")
    doc.text("Regenerate with `symform linearize paper-remus-3dof --speed 1.5 --json` (Eq 19) and "
             "`python -c \"import symform.fleet as f; print(f.paper_leader_follower(1.5))\"`. "
             "The nonlinear `paper-remus-3dof` model is augmented symbolically with the "
             "path-following states (Eq 20-23) and the along-track formation error (Eq 26-27), "
             "then trimmed at 1.5 m/s and linearized there by CasADi's automatic differentiation "
             "(exact up to floating-point rounding, so differences at the rounding level are "
             "printed as a bound). Only the nonzero entries are listed.")
    doc.heading("Eq 24 (leader, 5 states)", level=3)
    e24a = _matrix_comparison(doc, "A", leader.A, PAPER_EQ24_A, leader.states, leader.states)
    e24b = _matrix_comparison(doc, "B", leader.B, PAPER_EQ24_B, leader.states, leader.inputs)
    doc.heading("Eq 26 (follower, 6 states)", level=3)
    states = list(follower.augmented_states)
    e26a = _matrix_comparison(doc, "A", follower.A_aug, PAPER_EQ26_A, states, states)
    e26b = _matrix_comparison(doc, "B", follower.B_aug, PAPER_EQ26_B, states, follower.inputs)
    e26c = _matrix_comparison(doc, "E u_0", follower.leader_input, PAPER_EQ26_LEADER, states,
                              ["u_0"])
    worst = max(e24a, e24b, e26a, e26b, e26c)
    doc.text(f"Largest difference over all entries of Eq 24 and Eq 26: "
             f"{format_difference(worst)}. The derived $D$ and $E$ of Eq 27 are "
             f"$D = {_row(follower.D)}$ and $E = {_row(follower.E)}$.")


def _section_fleet(doc: Document, ctx: _Context) -> None:
    from symform.fleet import FleetSpec, fixed_modes
    from symform.report.figures import spy_plot

    spec = FleetSpec.from_cli()
    fleet = spec.fleet()
    doc.heading("3. Section III: the leader-follower system and its fixed modes")
    doc.text("Regenerate with `symform fleet --json` and `symform fixed-modes --json` "
             "(add `--no-distance` for $C_{i2} = 0$). The fleet of the paper: a leader and two "
             f"followers, {fleet.F.shape[0]} states in the ordering "
             "$[x_0, x_1, e_{01}, x_2, e_{02}]$ of Eq 14. $F$ is lower block triangular: "
             f"{fleet.lower_block_triangular}.")
    rows = []
    labels = {"F": (fleet.state_names, fleet.state_names),
              "G": (fleet.state_names, fleet.input_names),
              "H": (fleet.output_names, fleet.state_names)}
    for name, mat in (("F", fleet.F), ("G", fleet.G), ("H", fleet.H)):
        rows_, cols_ = labels[name]
        paths = spy_plot(mat, f"{name} (n = 2)", ctx.figure_dir / f"spy_{name}",
                         names=rows_, col_names=cols_)
        ctx.figures += paths
        png = paths[0]
        rows.append(name)
        doc.image(ctx.figure_link(png), f"Sparsity of {name} for n = 2 (Eq 14)")
    table = []
    for measured in (True, False):
        fm = fixed_modes(spec.with_overrides(measure_distance=measured).fleet(),
                         method="structured")
        cross = {m: fixed_modes(spec.with_overrides(measure_distance=measured).fleet(),
                                method=m) for m in ("rank", "random")}
        modes = ", ".join(_complex(z) for z in _sorted_eigs(fm.modes)) or "none"
        agree = all(len(c.modes) == len(fm.modes) for c in cross.values())
        table.append(["yes" if measured else "no ($C_{i2} = 0$)", modes,
                      str(fm.formation_stabilizable), "yes" if agree else "NO"])
    doc.heading("Fixed modes (Eq 18)", level=3)
    doc.table(["distance measured", "fixed modes (structured)", "formation stabilizable",
               "rank and random methods agree"], table)
    doc.text("As the paper claims: with the distance measured there are no fixed modes; "
             "without it every follower contributes a fixed mode at the origin, so the "
             "formation is only marginally stable.")


def _section_design(doc: Document, ctx: _Context) -> None:
    from symform.fleet import FleetSpec

    d = FleetSpec.from_cli().design()
    data = d.to_dict()
    doc.heading("4. Decentralized LQR design (Eq 28 ff.)")
    doc.text("Regenerate with `symform design --json`. $Q = I$, $R = I$ per vehicle; the "
             "follower's LQR is designed on Eq 27 ignoring $E\\zeta_0$; $\\mu = K\\zeta$.")
    doc.matrix("K_0", _clean(data["leader"]["K"]), fmt="{:.4f}")
    doc.matrix("[K_{i1}\\;K_{i2}]", _clean(data["follower"]["K"]), fmt="{:.4f}")
    rows = []
    for role in ("leader", "follower"):
        eigs = [complex(*z) for z in data[role]["closed_loop_eigenvalues"]]
        rows.append([role, ", ".join(_complex(z) for z in _sorted_eigs(eigs))])
    doc.table(["vehicle", "closed-loop eigenvalues"], rows)
    doc.text(f"Largest real part over the whole fleet (union of the diagonal blocks, Eq 18): "
             f"{_fmt(data['fleet_max_real_eigenvalue'])}.")


def _certificate_cells(cert) -> list[str]:
    """``certified``, ``verified``, the decay rate, the verification and the transient bound
    of a certificate, as table cells."""
    # a bisected decay rate carries the solver's tolerance: print a certified lower bound
    decay = "-" if cert.decay_rate is None else "$\\ge$ " + format_lower_bound(cert.decay_rate)
    bound = cert.extras.get("transient_bound")
    # sqrt(cond P) of a solver's P: its last digits are the solver's, so round it up
    transient = "-" if bound is None else "$\\le$ " + format_upper_bound(bound)
    return [str(cert.certified), str(cert.verified), decay,
            str(cert.extras.get("verification", "-")), transient]


CERTIFICATE_COLUMNS = ["certified", "verified", "decay rate (1/s)", "verification",
                       "transient bound"]


def _envelope_text(robust) -> str:
    """What the robust certificate's envelope proves and what bounds the searched interval."""
    env = robust.envelope
    lo, hi = env.speed
    reason = robust.extras.get("envelope_proof_reason", "")
    if env.status == "proven":
        head = (f"The LQR gains designed at {format_number(env.design_speed, '{:g}')} m/s "
                f"share one Lyapunov function over the whole required interval "
                f"{format_number(lo, '{:g}')}-{format_number(hi, '{:g}')} m/s, proven on the "
                "continuum, not on a grid (envelope status `proven`): SymPy solves the "
                "straight-line trim symbolically and shows that the closed loop is affine in "
                "$(s, s^2)$ for the trim speed $s$, so one common Lyapunov LMI at the vertices "
                "of a triangle containing the arc $(s, s^2)$ covers every speed in between, and "
                "every vertex is re-checked in exact rational arithmetic.")
    else:
        head = (f"Over the required {format_number(lo, '{:g}')}-{format_number(hi, '{:g}')} "
                f"m/s the envelope status is `{env.status}`: {reason}.")
    iv = env.largest_speed_interval
    if iv is not None:
        head += (f" The largest interval with one Lyapunov function, searched symmetrically "
                 f"about the design speed, is {format_number(iv[0])} to {format_number(iv[1])} "
                 "m/s (the same figure as in [certificates.md](certificates.md) and the JSON "
                 "of `symform certify --method robust --json`): only its upper end is a "
                 "limit of the vehicle (above it the vehicle cannot be trimmed within its "
                 "thrust bound); the lower end is the mirror image of the upper one about the "
                 "design speed, not a trim limit.")
    h = env.largest_heading_deg
    if h is not None:
        head += (f" For relative headings between the paths (Eq 10 linearized about the "
                 f"relative heading instead of Eq 11's parallel frames) one Lyapunov function "
                 f"holds up to {format_number(h, '{:.3g}')} deg "
                 f"({env.search.get('heading_limit', 'searched')}).")
    return head


def _section_certificates(doc: Document, ctx: _Context) -> None:
    from symform.certify import certify_spec, certify_spec_robust, l2_gain
    from symform.fleet import FleetSpec

    spec = FleetSpec.from_cli()
    doc.heading("5. Certificates")
    doc.text("Regenerate with `symform certify --method monolithic --json`, "
             "`symform certify --method composite --followers 100000 --json` and "
             "`symform certify --method robust --json`; the full set for n = 2, 10 and 100,000 "
             "is in [certificates.md](certificates.md) (`python derivations/"
             "certify_paper_design.py`). A certificate is claimed only when the LMI solver "
             "returned an optimal P *and* an independent check of P (and of the Lyapunov "
             "residual) passed: verification `exact` means P > 0 and the residual < 0 were "
             "proved in rational arithmetic (an exact $LDL^T$ of the rounded P), `float` "
             "that only the numpy check ran. The transient bound is $\\sqrt{\\mathrm{cond}\\,P}$ "
             "in original coordinates, the certified peak of $\\|x(t)\\| / \\|x(0)\\|$.")
    rows = []
    for label, sp_, method in (("monolithic, n = 2", spec, "monolithic"),
                               ("composite, n = 2", spec, "composite"),
                               ("composite, n = 100,000",
                                spec.with_overrides(followers=100_000), "composite")):
        rows.append([label, *_certificate_cells(certify_spec(sp_, method))])
    robust = certify_spec_robust(spec)
    rows.append(["robust over 1.0-2.0 m/s, n = 2", *_certificate_cells(robust)])
    doc.table(["certificate", *CERTIFICATE_COLUMNS], rows)
    doc.text(_envelope_text(robust))
    gain = l2_gain(spec.design().closed_loop)
    doc.text(f"L2 gain (bounded-real lemma, verified by a Hamiltonian test) from the leader's "
             f"speed to each follower's formation error: "
             f"at most {format_upper_bound(gain.error_gain)} m per m/s (the LMI's upper bound, "
             "rounded up).")


def certified_region(spec) -> tuple[object, tuple[np.ndarray, np.ndarray]]:
    """The leader's certified region of attraction and its boundary in
    (``d_perp`` m, ``theta_p`` deg), the section the simulated map is drawn over."""
    from symform.certify import certify_spec
    from symform.certify.region import region_boundary

    cert = certify_spec(spec, method="region")
    if not cert.certified:
        raise SymformError(f"the region-of-attraction certificate failed: {cert.reason}")
    return cert, region_boundary(cert, ("d_perp", "theta_p"), n=200)


def _region_text(doc: Document, spec, cert, roa, boundary) -> None:
    from symform.sim.roa import cells_meeting

    ex = cert.extras
    cells = cells_meeting(roa.cross_track, roa.heading_deg, boundary)
    fraction = roa.fraction["guidance saturation"][cells]
    shares = ", ".join(format_number(f, "{:.2f}") for f in fraction)
    converged = "converged" if bool((fraction == 1.0).all()) else \
        f"did NOT all converge (fractions {shares})"
    doc.heading("Certified region of attraction", level=3)
    doc.text("Regenerate with `symform certify --method region --json`. The red curve is the "
             "section at zero $u, v, r$ deviation of an ellipsoid $\\{z : z^T P z \\le 1\\}$ "
             "in the deviation coordinates of the leader's loop that is *certified* to converge "
             "under rudder and thrust saturation and the guidance law (an LMI with a "
             "generalized sector condition for the saturations and an interval enclosure of "
             "the Jacobian, covering the kinematic sin/cos terms, on a box containing the "
             "ellipsoid; see `symform.certify.region`). It certifies initial cross-track "
             f"offsets up to {format_lower_bound(ex['max_cross_track_offset'])} m at zero "
             f"heading error and heading errors up to "
             f"{format_lower_bound(ex['max_heading_error_deg'])} deg at zero offset, far "
             "smaller than the simulated region: the ellipsoid must stay inside the guidance's "
             f"cross-track clipping limit (about {format_number(ex['cross_track_limit'], '{:.2g}')}"
             " m, where the saturated feedback stops being the linear law the LMI analyses) "
             "and inside the box on which the Jacobian enclosure is tight enough, and a "
             "quadratic Lyapunov function cannot follow the long, thin converged set the "
             f"simulation shows. The {_cells(int(cells.sum()))} of the map that meet the "
             f"ellipsoid {converged}, as they must (a test also simulates starts on the "
             "ellipsoid's boundary).")


def _cells(n: int) -> str:
    return "one cell" if n == 1 else f"{n} cells"


def _section_simulation(doc: Document, ctx: _Context) -> None:
    import tempfile

    from symform.fleet import FleetSpec
    from symform.sim import region_of_attraction, simulate_spec

    spec = FleetSpec.from_cli()
    doc.heading("6. Section IV simulation: Figures 2 and 3")
    doc.text("Regenerate with `symform simulate --seed 0 --plot reports/figures/fig` (and "
             "`--comm-loss-at 30` for the variant). Three nonlinear `paper-remus-3dof` "
             "vehicles with thrust and rudder saturation, each on its own straight search path "
             "(40 m apart), the followers holding 10 m along track behind the leader, from a "
             "random initial position and heading (seed 0). The decentralized LQR of Section 4 "
             "acts on the errors of the hybrid leader-follower guidance; the cross-track and "
             "along-track errors fed back are saturated so that the linear design stays inside "
             "its region of attraction (see the map below), heading errors are wrapped.")
    rows = []
    for label, loss, stem in (("paper setup", None, "fig"),
                              ("communication lost at t = 30 s", 30.0, "fig-comm-loss")):
        result = simulate_spec(spec, seed=0, comm_loss_at=loss)
        files = result.plot(ctx.figure_dir / stem)
        ctx.figures += files
        data = result.to_dict()
        rows.append([label, data["status"],
                     ", ".join(format_number(e, "{:.3f}") for e in data["final_formation_error"]),
                     ", ".join(format_number(abs(e), "{:.3f}")
                               for e in data["final_cross_track_error"])])
        pngs = [f for f in files if f.suffix == ".png"]
        for png in pngs:
            what = "trajectories (Fig 2)" if "trajectories" in png.name else \
                "formation errors (Fig 3)"
            doc.image(ctx.figure_link(png), f"{label}: {what}")
    doc.table(["run", "status", "final formation errors (m)", "final cross-track, abs (m)"],
              rows)
    doc.text("With the broadcast lost early, the followers still converge to their search "
             "paths (the coupling only changes their speed), but the along-track formation "
             "error is no longer regulated: the paper's remark, reproduced.")

    doc.heading("Region of attraction", level=3)
    doc.text("Regenerate with `python -c \"from symform.sim import region_of_attraction as r; "
             "print(r(samples=1, workers=0).to_markdown())\"`. Fraction of runs converged "
             "(every |error| < 0.1 m by 600 s) over a grid of initial cross-track offsets and "
             "heading errors, with the guidance saturation and with the raw linear feedback.")
    with tempfile.TemporaryDirectory() as store:
        roa = region_of_attraction(samples=1, workers=0, store=store)
    region, boundary = certified_region(spec)
    ctx.figures += roa.plot(ctx.figure_dir / "region-of-attraction", boundary=boundary)
    doc.image("figures/region-of-attraction.png", "Fraction converged, with and without "
              "guidance saturation; the certified region in red (magnified in the inset)")
    for mode, fraction in sorted(roa.fraction.items()):
        overall = format_number(fraction.mean(), "{:.3f}")
        doc.text(f"Fraction converged, {mode} (rows: initial cross-track offset in m, columns: "
                 f"initial heading error in deg); overall {overall}:")
        doc.table(["d0 \\ theta0", *(format_number(h, "{:g}") for h in roa.heading_deg)],
                  [[format_number(c, "{:g}"), *(format_number(v, "{:.2f}") for v in row)]
                   for c, row in zip(roa.cross_track, fraction)])
    _region_text(doc, spec, region, roa, boundary)


def _below(value: float, level: float = 1e-12) -> str:
    """``< level`` for a rounding-level difference (its digits are the machine's), else digits."""
    value = abs(float(value))
    return f"< {level:g}" if value < level else format_number(value, "{:.2e}")


def _section_six_dof(doc: Document, ctx: _Context) -> None:
    from symform.certify import certify_spec
    from symform.fleet import FleetSpec
    from symform.sim import six_dof_example

    spec = FleetSpec.from_toml(_repo_root() / "examples" / "remus100-fleet.toml")
    doc.heading("7. 6DOF formation")
    doc.text("Regenerate with `python -c \"from symform.sim import six_dof_example as e; "
             "e('reports/figures', seed=0, comm_loss_at=30)\"` (the runs alone: "
             "`symform simulate --spec examples/remus100-fleet.toml --seed 0`, add "
             "`--comm-loss-at 30`). Prestero's "
             "nonlinear 6DOF REMUS 100 (12 states per vehicle; thrust, rudder and stern plane "
             "saturated at their bounds): a leader and two followers of "
             "`examples/remus100-fleet.toml`, each on its own straight level path, 40 m apart "
             "laterally, the leader's at 10 m depth and each follower's 2 m deeper, the "
             "followers holding 10 m along track behind the leader. The decentralized LQR acts "
             "on the 3D path-following errors (heading and pitch to the path, cross-track and "
             "depth errors) and the along-track formation error, from a random initial "
             "position, depth and heading (seed 0).")
    # the broadcast lost early, while the formation is still forming (as in Section 6)
    ex = six_dof_example(ctx.figure_dir, seed=0, comm_loss_at=COMM_LOSS_6DOF)
    ctx.figures += ex["figures"]
    pngs = {p.name: p for p in ex["figures"] if p.suffix == ".png"}
    lost = f"communication lost at t = {format_number(COMM_LOSS_6DOF, '{:g}')} s"
    captions = (("six-dof-trajectories.png", "paper setup: plan view and depth (x-z)"),
                ("six-dof-errors.png", "paper setup: formation, cross-track and depth errors"),
                ("six-dof-comm-loss-trajectories.png", f"{lost}: plan view and depth"),
                ("six-dof-comm-loss-errors.png",
                 f"{lost}: formation, cross-track and depth errors"))
    for name, caption in captions:
        doc.image(ctx.figure_link(pngs[name]), caption)
    rows = []
    for label, run in (("paper setup", ex["result"]),
                       (lost, ex["comm_loss"])):
        data = run.to_dict()
        rows.append([label, data["status"], *(
            ", ".join(format_number(abs(e), "{:.3f}") for e in data[key])
            for key in ("final_formation_error", "final_cross_track_error",
                        "final_depth_error"))])
    doc.table(["run", "status", "final formation errors, abs (m)",
               "final cross-track, abs (m)", "final depth, abs (m)"], rows)
    doc.text("As in the plane: with the broadcast lost early, every vehicle still reaches its "
             "3D path (cross-track and depth errors vanish), but the along-track formation "
             "error stays where it was, since the followers no longer know the leader's "
             "position.")

    doc.heading("The simulated law is the designed law", level=3)
    doc.text("Regenerate with `python -c \"import symform.sim as s, symform.fleet as f; "
             "print(s.closed_loop_linearization(f.FleetSpec.from_toml("
             "'examples/remus100-fleet.toml')).A)\"`. CasADi's automatic differentiation "
             "of the *simulated* nonlinear closed loop (plant, guidance, saturations) at the "
             "formation equilibrium, in the fleet's state ordering, against the designed "
             "closed loop $F_c$ of Eq 17:")
    labels = {"designed law": "the designed law (default)",
              "feedforward": "with the leader-speed feedforward"}
    doc.table(["simulated guidance", "max |A_sim - F_c|"],
              [[labels.get(k, k), _below(err)]
               for k, err in sorted(ex["linearization_error"].items())])
    worst = max(ex["linearization_error"].values())
    verdict = "equals" if worst < 1e-12 else "does NOT equal"
    doc.text(f"The AD Jacobian of the simulated closed loop {verdict} the designed $F_c$: "
             f"max |difference| {_below(worst)} (with and without the optional leader-speed "
             "feedforward, `[design] leader_speed_feedforward = true`, which is then part of "
             "the designed loop).")

    doc.heading("Region of attraction of the 6DOF fleet", level=3)
    roa = ex["roa"]
    doc.image(ctx.figure_link(pngs["six-dof-roa.png"]), "converged (1) or not (0) over "
              "lateral offset x heading error and depth offset x pitch offset")
    parts = []
    for name in sorted(roa.converged):
        grid = roa.converged[name]
        parts.append(f"{name}: {int(grid.sum())} of {grid.size} starts")
    doc.text("Every vehicle starts with the same offset; a start converges when every "
             "formation, cross-track and depth error is below 0.1 m at 600 s. Converged: "
             + "; ".join(parts) + ".")

    doc.heading("The 6DOF fleet's certificate", level=3)
    doc.text("Regenerate with `symform certify --spec examples/remus100-fleet.toml --method "
             "composite --json`.")
    cert = certify_spec(spec, "composite")
    states = spec.design().closed_loop.Fc.shape[0]
    doc.table(["fleet states", "method", *CERTIFICATE_COLUMNS],
              [[str(states), cert.method, *_certificate_cells(cert)]])


def _section_beyond(doc: Document, ctx: _Context) -> None:
    from symform.certify import string_stability
    from symform.fleet import FleetSpec, fixed_modes

    doc.heading("8. Beyond the paper")
    doc.heading("A fleet of 6DOF REMUS 100 vehicles", level=3)
    doc.text("Regenerate with `symform fixed-modes --spec examples/remus100-fleet.toml` and "
             "`symform design --spec examples/remus100-fleet.toml`. Each vehicle is "
             "Prestero's 6DOF REMUS 100 trimmed "
             "at 1.5 m/s on its own straight, level 3D path (path-following states "
             "$\\theta_p$, $d_\\perp$, $d_z$; see "
             "[derivations/path_following_3d.md](derivations/path_following_3d.md)) and "
             "linearized by the numeric layer; the along-track formation error is the paper's "
             "$e_x$ (Eq 11 projected on the path).")
    base = FleetSpec.from_toml(_repo_root() / "examples" / "remus100-fleet.toml")
    rows = []
    for measured in (True, False):
        s6 = base.with_overrides(measure_distance=measured)
        fleet = s6.fleet()
        fm = fixed_modes(fleet, method="structured")
        rows.append(["yes" if measured else "no", str(fleet.F.shape[0]), str(len(fm.modes)),
                     str(len(fm.stable)), str(fm.formation_stabilizable)])
    doc.table(["distance measured", "fleet states", "fixed modes", "of which stable",
               "formation stabilizable"], rows)
    design6 = base.design()
    doc.text("Decentralized LQR ($Q = I$, $R = I$) on the 6DOF linearizations: largest real "
             "part of the fleet's closed-loop eigenvalues "
             f"{_fmt(design6.closed_loop.max_real_eigenvalue())}. Open loop, Prestero's "
             "coefficients make the REMUS 100 directionally unstable at 1.5 m/s (see "
             "[derivations/remus_models.md](derivations/remus_models.md)); the decentralized "
             "design stabilizes every vehicle.")

    doc.heading("Chain topology", level=3)
    doc.text("Regenerate with `symform fixed-modes --topology chain --followers 5` and "
             "`symform certify --topology chain --followers 5`. Follower $i$ regulates its "
             "distance to follower $i-1$.")
    chain = FleetSpec.from_cli(topology="chain", followers=5)
    fm = fixed_modes(chain.fleet(), method="structured")
    fm0 = fixed_modes(chain.with_overrides(measure_distance=False).fleet(), method="structured")
    ss = string_stability(chain.design().closed_loop)
    doc.table(["quantity", "value"], [
        ["lower block triangular", str(chain.fleet().lower_block_triangular)],
        ["fixed modes, distance measured", str(len(fm.modes))],
        ["fixed modes at 0 without distance", str(len(fm0.modes))],
        ["speed-error propagation gain (H-infinity)", format_number(ss.propagation_gain,
                                                                     "{:.4g}")],
        ["string stable (errors do not grow along the chain)", str(ss.string_stable)],
    ])

    doc.heading("A certificate for 100,000 followers", level=3)
    doc.text("Regenerate with `symform certify --followers 100000 --method composite --json` "
             "(add `--topology chain` for the chain). The composite certificate uses one "
             "Lyapunov matrix per distinct vehicle and the lower-block-triangular coupling: "
             "the leader's weight grows with n, and the check of the arrow-shaped coupling "
             "(Schur complement) has the same size for any n, so identical followers are "
             "solved once.")
    from symform.certify import certify_spec

    rows = []
    for topology in ("star", "chain"):
        big = FleetSpec.from_cli(followers=100_000, topology=topology)
        rows.append([topology, f"{big.design().closed_loop.Fc.shape[0]:,}",
                     *_certificate_cells(certify_spec(big, "composite"))])
    doc.table(["topology", "fleet states", *CERTIFICATE_COLUMNS], rows)

    doc.heading("Monte Carlo sweep", level=3)
    doc.text("Regenerate with `symform sweep --runs 20 --seed 0 --plot reports/figures/sweep` "
             "(on Dask; `--scheduler ADDR` for a cluster). Runs vary the initial condition, "
             "the trim speed (1.2, 1.5, 1.8 m/s), the Q scale (1, 10), the fleet size (2, 4 "
             "followers) and a communication loss at 300 s; run 0 is the paper's setup.")
    import tempfile

    from symform.sim import run_sweep

    with tempfile.TemporaryDirectory() as store:
        sweep = run_sweep(runs=20, seed=0, workers=0, store=store)
        data = sweep.to_dict()
        ctx.figures += sweep.plot(ctx.figure_dir / "sweep")
    st, pk = data["settling_time"], data["peak_formation_error"]
    doc.table(["quantity", "value"], [
        ["runs completed", f"{data['completed']} of {data['runs']}"],
        ["converged", f"{data['converged']} "
                      f"({format_number(100 * data['convergence_rate'], '{:.0f}')} %)"],
        ["settling time, median / p90 / max (s)",
         " / ".join(format_number(st[k], "{:.1f}") for k in ("median", "p90", "max"))],
        ["peak |formation error|, median / p90 / max (m)",
         " / ".join(format_number(pk[k], "{:.2f}") for k in ("median", "p90", "max"))],
    ])
    doc.image("figures/sweep.png", "Settling time and peak formation error over the sweep")

    from symform.report.broadcast import section_broadcast

    section_broadcast(doc, ctx)


SECTIONS: list[Callable[[Document, _Context], None]] = [
    _section_derivations,
    _section_models,
    _section_fleet,
    _section_design,
    _section_certificates,
    _section_simulation,
    _section_six_dof,
    _section_beyond,
]


_SECTION_NAMES = {
    _section_derivations: "derivations", _section_models: "vehicle models",
    _section_fleet: "fleet", _section_design: "design", _section_certificates: "certificates",
    _section_simulation: "simulation and sweep", _section_six_dof: "6DOF formation",
    _section_beyond: "beyond the paper",
}


def build_report(out_dir: Path | str = Path("reports"), progress: bool = False) -> list[Path]:
    """Write the paper-reproduction report and return every file written.

    Parameters
    ----------
    out_dir : path
        Output folder (default ``reports``).
    progress : bool
        Show a progress bar on the terminal.

    Returns
    -------
    list of pathlib.Path
        The Markdown and HTML report, the figures and the derivation reports.

    Raises
    ------
    SymformError
        If the folder cannot be written or a layer fails.
    """
    out_dir = Path(out_dir)
    try:
        (out_dir / "figures").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SymformError(f"cannot create report folder {out_dir}: {exc.strerror}; choose a "
                           "writable --out") from None
    ctx = _Context(out_dir=out_dir, progress=progress)
    doc = Document("Regulating a formation of a large number of vehicles: reproduction",
                   command=None)
    doc.text("This report is generated by `symform report` from the symbolic models; every "
             "number below is derived, and the paper's printed numbers appear only as the thing "
             "compared against. It regenerates byte for byte, on any machine: numbers that depend "
             "on a solver's tolerance are printed as the bounds that were verified.")
    # One unit per derivation script (the first section runs them) and per section, so
    # the bar moves during the derivations instead of sitting at 0 % and jumping.
    total = len(derivation_scripts()) + len(SECTIONS)
    with progress_bar(progress, total=total, description="report") as bar:
        ctx.bar = bar
        for section in SECTIONS:
            bar.update(description=f"report: {_SECTION_NAMES.get(section, 'section')}")
            section(doc, ctx)
            bar.advance()
    text = doc.markdown() + "\n" + provenance_markdown("symform report", out_dir)
    md = out_dir / f"{REPORT_NAME}.md"
    md.write_text(text, encoding="utf-8", newline="\n")
    html = out_dir / f"{REPORT_NAME}.html"
    html.write_text(markdown_to_html(text, doc.title), encoding="utf-8", newline="\n")
    files = [md, html, *ctx.figures]
    files += sorted((out_dir / "derivations").glob("*"))
    if (out_dir / "certificates.md").exists():
        files += [out_dir / "certificates.md",
                  write_html_page(out_dir / "certificates.md", "symform report")]
    return sorted(set(files))
