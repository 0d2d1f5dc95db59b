"""Stability certificates for the paper's decentralized LQR design (Section III, Eq 17).

Run by ``symform derive`` (``main(out_dir)``, ``out_dir = reports/derivations``) or directly:
``python derivations/certify_paper_design.py [out_dir]``. Writes
``<out_dir>/certify_paper_design.md`` and ``.tex`` (returned, so the derivation tests check
them like every other report) and the same Markdown as ``<out_dir>/../certificates.md``,
i.e. ``reports/certificates.md`` (written but not returned: it lives outside ``out_dir``).

What it shows, for the paper's design (``paper-remus-3dof`` at 1.5 m/s, Q = I, R = I):

1. Lyapunov certificates of the closed loop for n = 2, 10 and 100,000 followers, star and
   chain topologies: monolithic LMI (n = 2) and composite (every n), each re-checked in
   numpy before it is called certified.
2. The composite leader weight a0 grows linearly with n (the Schur-complement argument).
3. The gains designed at 1.5 m/s certified with one Lyapunov function over 1.0-2.0 m/s,
   the largest certified speed interval and relative heading (Eq 10 without Eq 11).
4. L2 gain from the leader's speed to the formation errors and string stability (chain).

Numbers are printed at the precision their computation guarantees, so the report regenerates
byte-identically on any machine: eigenvalues and Lyapunov-equation results with 4 significant
digits; solver-dependent quantities (bisected decay rates, LMI optima, L2 gains) as verified
bounds rounded towards the safe side (decay rate >= 0.0827, gain <= 14.9).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from symform.certify import certify, l2_gain
from symform.certify.robust import certify_spec_robust
from symform.certify.verify import MARGIN
from symform.fleet.spec import FleetSpec
from symform.report.document import (
    Document,
    format_lower_bound,
    format_number,
    format_upper_bound,
)

SIZES = (2, 10, 100_000)
MONOLITHIC_MAX = 2  # the dense SDP at n = 10 (65 states) takes minutes: see benchmarks


def _spec(n: int, topology: str = "star") -> FleetSpec:
    return FleetSpec.from_cli(spec_path=None, followers=n, measure_distance=None,
                              topology=topology)


def _limit(reason) -> str:
    """Why a search stopped, without the trim solver's residual digits (machine-dependent)."""
    return "-" if reason is None else re.sub(r"residual \S+ remains", "a residual remains",
                                              str(reason))


def _num(x) -> str:
    return "-" if x is None else format_number(x)


def _rate(x) -> str:
    """A certified decay rate: rounded down, so it is still certified on any machine."""
    return "-" if x is None else "$\\ge$ " + format_lower_bound(x)


def _ratio(x) -> str:
    """An LMI-optimal weight ratio: the solver's tolerance leaves 2 reliable digits."""
    return "-" if x is None else "$\\ge$ " + format_lower_bound(x, digits=2, margin=0.01)


def _gain(x) -> str:
    """An L2 gain from the bounded-real LMI: an upper bound, rounded up."""
    return "-" if x is None else "$\\le$ " + format_upper_bound(x)


def _certificates(doc: Document) -> None:
    rows = []
    weights = []
    for topology in ("star", "chain"):
        for n in SIZES:
            cl = _spec(n, topology).design().closed_loop
            bound = -cl.max_real_eigenvalue()
            methods = ["monolithic", "composite"] if n <= MONOLITHIC_MAX else ["composite"]
            for method in methods:
                cert = certify(cl, method=method)
                rows.append((topology, f"{n:,}", method, f"{cert.extras['n_states']:,}",
                             "yes" if cert.certified else "no", _rate(cert.decay_rate),
                             _num(bound), cert.checks.get("verification", "-")))
                if method == "composite":
                    weights.append((topology, f"{n:,}", _num(cert.blocks.get("a0")),
                                    _num(cert.blocks["a0"] / n) if topology == "star" else "-",
                                    _num(cert.blocks.get("ratio", 1.0))))
    doc.table(["topology", "followers", "method", "states", "certified",
               "decay rate alpha (1/s)", "-max Re eig (1/s)", "verification"], rows)
    doc.text(
        "The decay rate is certified: $V = \\zeta^T P \\zeta$ with $\\dot V \\le -2\\alpha V$ "
        "along Eq 17. No quadratic Lyapunov function can certify more than $-\\max "
        "\\mathrm{Re}\\,\\lambda(F_c)$; the monolithic bisection stops within 0.1 % of it, "
        "the composite certificate is built at 99 % of the slowest vehicle block's rate. "
        f"Verification margin: $\\lambda_{{min}}(P) \\ge {MARGIN:g}\\,\\lambda_{{max}}(P)$ "
        f"and $\\lambda_{{max}}(F^T P + P F + 2\\alpha P) \\le -{MARGIN:g}\\,"
        "\\lambda_{max}(P) \\max(\\|F\\|, |\\alpha|, 1)$, block-wise for the composite "
        "certificate (dense as well up to 1,500 states, in the weighted coordinates). "
        "A chain needs a Lyapunov matrix whose blocks span many orders of magnitude (the "
        "weights below); the margin test is not invariant under a change of state units, "
        "so both certificates are checked in scaled units where their $P$ is well "
        "conditioned: the composite one in its weighted coordinates, the monolithic one "
        "in diagonally scaled states $y = S^{-1}\\zeta$ (balancing of $F_c$, then the "
        "Jacobi scaling of each accepted $P$, spread of $S$ at most $10^4$), a congruence "
        "that leaves the statement unchanged. The composite rate is then below the "
        "monolithic one for both topologies, as it must be.")
    doc.heading("Composite weights", 3)
    doc.text(
        "$V = a_0 \\zeta_0^T P_0 \\zeta_0 + \\sum_i w_i z_i^T P_i z_i$ with one $P_i$ for all "
        "(identical) followers. Star: $w_i = 1$ and the arrow-shaped residual is negative "
        "definite iff $a_0 N_0 > n\\,G^T N^{-1} G$ ($N = -(F^T P + P F + 2\\alpha P)$, "
        "$G = P E$), so $a_0 = 2 n \\lambda_{max}(G^T N^{-1} G, N_0)$ grows linearly with "
        "$n$: $a_0 / n$ is the same for every fleet size. Chain: $w_i = r^{i-1}$; the "
        "block-LDL pivots stay above $N/2$ for every $i$ when "
        "$r \\le 1 / (4 \\lambda_{max}(G N^{-1} G^T, N))$, so one constant-size check "
        "covers 100,000 followers. A small $r$ is a valid but strongly discounted "
        "Lyapunov function: its transient bound grows like $r^{-(n-1)}$.")
    doc.table(["topology", "followers", "a0", "a0 / n", "weight ratio r"], weights)
    doc.text(
        "The chain's ratio trades against the decay rate. With the follower $P$ from the LMI "
        "that maximises $r$ (`chain_design=\"lmi\"`: $[[N/2, \\sqrt{2r} G], [\\sqrt{2r} "
        "G^T, N]] \\succeq I$, the invariant in LMI form) instead of the Lyapunov equation, "
        "for 100,000 followers in a chain:")
    cl = _spec(100_000, "chain").design().closed_loop
    bound = -cl.max_real_eigenvalue()
    rows = []
    for frac in (0.99, 0.5, 0.1):
        a = frac * bound
        lyap = certify(cl, method="composite", alpha=a)
        lmi = certify(cl, method="composite", alpha=a, chain_design="lmi")
        rows.append((f"{frac:g}", _num(a), "yes" if lyap.certified and lmi.certified else "no",
                     _num(lyap.blocks.get("ratio")), _ratio(lmi.blocks.get("ratio"))))
    doc.table(["alpha / bound", "alpha (1/s)", "certified", "r (Lyapunov P)", "r (LMI P)"],
              rows)


def _robust(doc: Document) -> None:
    # the default search, as `symform certify --method robust` and the report: one figure
    cert = certify_spec_robust(_spec(2))
    again = certify_spec_robust(_spec(2), envelope_proof="interval", search=False)
    env = cert.envelope
    iv, found = env.largest_speed_interval, env.search
    doc.table(["quantity", "value"], [
        ("speed grid (m/s)", f"{_num(env.speed[0])} to "
                             f"{_num(env.speed[1])}, {cert.extras['grid_points']} points"),
        ("certified (common Lyapunov function)", "yes" if cert.certified else "no"),
        ("common decay rate (1/s)", _rate(cert.decay_rate)),
        ("closed loop affine in speed", "yes" if env.affine_in_speed else "no"),
        ("envelope status", f"{env.status}: "
                            f"{cert.extras.get('speed_dependence', 'no symbolic basis')}"),
        ("verification", str(cert.extras.get("verification", "-"))),
        ("largest certified speed interval (m/s)",
         "-" if iv is None else f"{_num(iv[0])} to {_num(iv[1])}"),
        ("why it stops there", _limit(found.get("speed_interval_limit"))),
        ("largest certified relative heading (deg)", _num(env.largest_heading_deg)),
        ("why it stops there", _limit(found.get("heading_limit"))),
        ("second method: interval arithmetic on the same speeds",
         f"{again.envelope.status}, decay rate {_rate(again.decay_rate)} 1/s"),
    ])
    doc.text(
        "Eq 10 about a relative heading $\\Delta\\bar\\psi$ between the paths adds "
        "$+U \\sin\\Delta\\bar\\psi$ on the follower's $\\theta_p$ to $D$ and "
        "$[\\cos\\Delta\\bar\\psi, -\\sin\\Delta\\bar\\psi, 0, -U\\sin\\Delta\\bar\\psi, 0]$ "
        "to $E$ (see `symform.certify.heading`). "
        "The speed envelope is proved on the whole interval, not on a grid: SymPy solves the "
        "straight-line trim symbolically and shows that $A(s)$, $B(s)$ are polynomials of "
        "degree 2 in the trim speed $s$, so with the fixed gains $F_c$ is affine in "
        "$(s, s^2)$. On $[a, b]$ the arc $(s, s^2)$ lies in the triangle with vertices "
        "$(a, a^2)$, $(b, b^2)$ and $((a+b)/2, ab)$ (the chord and the end tangents); the "
        "Lyapunov residual of a fixed weighted $P$ is affine in $F_c$, so one common "
        "Lyapunov function at the three vertices proves every speed in between. Every "
        "certificate is also proved in exact rational arithmetic (Bareiss $LDL^T$ of $P$ "
        "and of the residual, per distinct block). "
        "The one envelope figure is the certified speed range above (the JSON `envelope`). "
        "The largest speed interval is searched symmetrically about the design speed "
        "(each candidate interval proved the same way): its upper end is where the vehicle "
        "can no longer be trimmed (thrust at its bound), and the lower end is only the "
        "mirror image of the upper one, not a trim limit. The relative heading is "
        "searched on boxes (speed range) x $[-h, h]$, each proved with the hull triangles "
        "of $(s, s^2)$ times triangles around arcs of $(\\cos, \\sin)$. "
        "For models that SymPy cannot show polynomial in the speed, the fallback is "
        "interval arithmetic (`symform.certify.envelope_interval`): the trim curve is "
        "enclosed by Krawczyk's test, $F_c$ on sub-intervals in a mean-value form (two "
        "vertex closed loops plus an entrywise remainder), and the grid's Lyapunov "
        "function is proved at every vertex in exact arithmetic at the rate "
        "$\\alpha + \\beta$, where $\\beta$ bounds the remainder in the metric of $P$; "
        "the table's second method runs it on the paper's spec as a cross-check, at half "
        "the grid's decay rate (the other half absorbs the remainder).")


def _l2(doc: Document) -> None:
    star = l2_gain(_spec(2).design().closed_loop)
    chain = l2_gain(_spec(10, "chain").design().closed_loop)
    doc.table(["quantity", "value"], [
        ("star: L2 gain u_0 -> e_x (each follower)", _gain(star.error_gain)),
        ("chain: L2 gain u_0 -> e_x, follower 1", _gain(chain.error_gain)),
        ("chain: speed propagation gain", _num(chain.propagation_gain)),
        ("chain: string stable (errors do not grow)", str(chain.string_stable)),
        ("chain: gains of followers 1..10",
         ", ".join(_gain(g) for g in chain.per_follower)),
        ("verified (Hamiltonian test)", str(star.verified and chain.verified)),
    ])
    doc.text(
        "Bounded-real lemma: $\\min g$ s.t. $[[F^T P + P F + c^T c, P b], [b^T P, -g]] "
        "\\preceq 0$, $P \\succeq 0$, $\\gamma = \\sqrt{g}$, where $b$ is the error row the "
        "source's speed enters (Eq 26's last column) and $c$ picks $e_x$ (or the follower's "
        "own speed $u$ for the propagation gain $H$). Along a chain $e_{k+1} = H e_k$; "
        "$H(0) = 1$ because a follower settles at its source's speed, and here "
        "$\\|H\\|_\\infty = 1$: the peak is at DC, so the errors do not grow.")


def build() -> Document:
    doc = Document("Stability certificates for the paper's design")
    doc.text(
        "The closed loop of the decentralized LQR design (Eq 28 ff.) of `paper-remus-3dof` "
        "at 1.5 m/s with Q = I, R = I, the leader broadcasting and every follower "
        "measuring its along-track distance (Eq 26-27). Generated by "
        "`derivations/certify_paper_design.py` with `symform.certify`.")
    doc.heading("Lyapunov certificates of Eq 17")
    _certificates(doc)
    doc.heading("Robust certificate over the speed and heading envelope")
    _robust(doc)
    doc.heading("L2 gain and string stability")
    _l2(doc)
    return doc


def main(out_dir: Path | str = Path("reports/derivations")) -> list[Path]:
    """Write the report into ``out_dir`` and ``reports/certificates.md`` beside it."""
    out_dir = Path(out_dir)
    doc = build()
    paths = doc.write(out_dir, "certify_paper_design")
    (out_dir.parent / "certificates.md").write_text(doc.markdown(), encoding="utf-8",
                                                    newline="\n")
    return paths


if __name__ == "__main__":
    for path in main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("reports/derivations")):
        print(path)
    print(Path(sys.argv[1] if len(sys.argv) > 1 else "reports/derivations").parent
          / "certificates.md")
