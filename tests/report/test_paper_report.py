"""``symform report`` regenerates the committed report byte for byte.

The regeneration (the session fixture ``report_build`` of tests/conftest.py) goes to a
temporary folder, never to ``reports/``, so these tests compare the committed files
with a fresh run on a fresh clone. Only the provenance block's library versions and
git commit are normalised (:func:`symform.report.provenance.normalise`).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from symform.report.html import markdown_to_html
from symform.report.provenance import normalise

ROOT = Path(__file__).resolve().parents[2]
COMMITTED = ROOT / "reports"


@pytest.fixture(scope="module")
def regenerated(report_build) -> tuple[Path, list[Path]]:
    return report_build


def _same(generated: Path, committed: Path) -> bool:
    if not committed.exists():
        return False
    a, b = generated.read_bytes(), committed.read_bytes()
    if a == b:
        return True
    if generated.suffix in (".md", ".html", ".tex"):
        return normalise(a.decode("utf-8")) == normalise(b.decode("utf-8"))
    return False


@pytest.mark.slow  # one full `symform report` (~75 s); CI runs it on a fresh clone
def test_report_matches_the_committed_files(regenerated):
    out, files = regenerated
    assert (out / "paper_reproduction.md") in files
    assert (out / "paper_reproduction.html") in files
    stale = [str(p.relative_to(out)) for p in files
             if not _same(p, COMMITTED / p.relative_to(out))]
    assert not stale, f"reports/ is stale for {stale}; run `symform report` and commit"


def test_committed_report_has_no_commit_path_or_time():
    text = (COMMITTED / "paper_reproduction.md").read_text(encoding="utf-8")
    block = text[text.index("## Provenance"):]
    assert "| symform | " in block and "| clarabel | " in block
    assert "| command | `symform report` |" in block
    assert "git commit" not in block and str(ROOT) not in text


@pytest.mark.slow
def test_every_committed_figure_is_regenerated(regenerated):
    out, _ = regenerated
    committed = {p.name for p in (COMMITTED / "figures").iterdir()}
    produced = {p.name for p in (out / "figures").iterdir()}
    assert committed == produced


def test_report_covers_the_paper():
    # The committed report (equal to a regeneration: test_report_matches_the_committed_files).
    out = COMMITTED
    text = (out / "paper_reproduction.md").read_text(encoding="utf-8")
    for needle in ("Eq 8", "Eq 24", "Eq 26", "Fixed modes", "K_0", "certified",
                   "Fig 2", "Fig 3", "communication lost", "Region of attraction",
                   "Beyond the paper", "6DOF REMUS", "6DOF formation",
                   "Certified region of attraction", "max |difference| < 1e-12",
                   "Chain topology", "100,000",
                   "Monte Carlo"):
        assert needle in text, needle
    # every figure the Markdown links exists
    for line in text.splitlines():
        if line.startswith("!["):
            link = line.split("](", 1)[1].rstrip(")")
            assert (out / link).exists(), link


@pytest.mark.slow
def test_regenerated_report_names_the_commit(regenerated):
    """Outside the repository the provenance block shows the git commit (when git is there)."""
    import shutil

    out, _ = regenerated
    block = (out / "paper_reproduction.md").read_text(encoding="utf-8").split("## Provenance")[1]
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("no git checkout: the commit cannot be shown")
    assert "| git commit | " in block


def test_html_renders_math_as_mathml_offline():
    page = markdown_to_html("# T\n\n$$\na_1 < b \\tag{Eq 1}\n$$\n\ninline $x_2$ here\n", "T")
    assert '<math xmlns="http://www.w3.org/1998/Math/MathML" display="block">' in page
    assert "<msub><mi>x</mi><mn>2</mn></msub>" in page
    assert '<span class="tag">(Eq 1)</span>' in page
    assert "$" not in page and "\\tag" not in page
    assert "<script" not in page and "src=\"http" not in page and "href=\"http" not in page


def test_html_links_point_to_html_pages():
    page = markdown_to_html("[a](derivations/a.md) [b](https://x.org/b.md) [c](c.md#s)\n", "T")
    assert 'href="derivations/a.html"' in page and 'href="c.html#s"' in page
    assert 'href="https://x.org/b.md"' in page


def test_committed_html_pages_exist_and_are_linked():
    page = (COMMITTED / "paper_reproduction.html").read_text(encoding="utf-8")
    assert 'href="derivations/separation_vector.html"' in page
    assert ".md\"" not in page
    for md in (COMMITTED / "derivations").glob("*.md"):
        assert md.with_suffix(".html").exists(), md.name
        assert f'href="derivations/{md.stem}.html"' in page, md.stem


def test_sweep_row_keeps_its_numbers():
    """The cell 'peak |formation error|' used to split the row and lose its numbers."""
    md = (COMMITTED / "paper_reproduction.md").read_text(encoding="utf-8")
    assert "| peak \\|formation error\\|, median / p90 / max (m) | " in md
    page = (COMMITTED / "paper_reproduction.html").read_text(encoding="utf-8")
    row = page.split("<td>peak |formation error|, median / p90 / max (m)</td>")[1]
    assert row.split("</tr>")[0].count("<td>") == 1


def test_cells_meeting_a_curve():
    import numpy as np

    from symform.sim.roa import cells_meeting

    t = np.linspace(0, 2 * np.pi, 50)
    small = (0.1 * np.cos(t), 0.1 * np.sin(t))  # inside the centre cell only
    mask = cells_meeting([-10, 0, 10], [-30, 0, 30], small)
    assert mask.sum() == 1 and mask[1, 1]
    big = (12 * np.cos(t), 40 * np.sin(t))  # crosses every cell's edges
    assert cells_meeting([-10, 0, 10], [-30, 0, 30], big)[1].all()
    assert cells_meeting([-10, 0, 10], [-30, 0, 30], big)[:, 1].all()


def test_simulated_starts_inside_the_certified_region_converge(tmp_path):
    """Issue 13 point 4: starts inside the certified ellipsoid (its d_perp x heading section)
    converge in the nonlinear simulation, and so do the report map's cells that meet it."""
    import numpy as np

    from symform.fleet import FleetSpec
    from symform.report.paper import certified_region
    from symform.sim.roa import cells_meeting
    from symform.sim.sweep import RunParams, run_sweep

    spec = FleetSpec.from_cli()
    _, (d, h) = certified_region(spec)
    # the region is the set z^T P z <= 1: its boundary points, pulled just inside
    inside = [(0.99 * d[k], 0.99 * h[k]) for k in range(0, 200, 40)] + [(0.0, 0.0)]
    cross, heading = (-40, -30, -20, -10, 0, 10, 20, 30, 40), (-90, -60, -30, 0, 30, 60, 90)
    cells = np.argwhere(cells_meeting(cross, heading, (d, h)))
    assert len(cells) >= 1
    # (the centre cell's start is the origin: one run per distinct start)
    starts = list(dict.fromkeys(inside + [(float(cross[i]), float(heading[j]))
                                          for i, j in cells]))
    runs = [RunParams(seed=0, initial_cross_track=float(c), initial_heading_deg=float(a))
            for c, a in starts]
    result = run_sweep(parameters=runs, workers=0, store=tmp_path)
    assert len(result.results) == len(runs)
    assert all(bool(r["converged"]) for r in result.results)
