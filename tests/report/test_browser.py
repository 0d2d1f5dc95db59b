"""The committed HTML reports, opened in a real browser (headless Chromium).

CI installs Debian's ``chromium`` (.ci/run); without it these tests skip. The DOM
that Chromium renders is checked: equations are MathML elements, no LaTeX source is
visible, every table row has as many cells as its header, every image is a real
PNG or SVG file. A screenshot is written to the test's temporary folder.
"""

from __future__ import annotations

import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import pytest

REPORTS = Path(__file__).resolve().parents[2] / "reports"
PAGES = ("paper_reproduction.html", "derivations/kinematics.html")


def _chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        exe = shutil.which(name)
        if exe:
            return exe
    pytest.skip("no chromium on the PATH (Debian: apt-get install chromium; CI installs it)")


def _run(args: list[str], timeout: float = 120.0) -> subprocess.CompletedProcess:
    base = [_chromium(), "--headless", "--no-sandbox", "--disable-gpu",
            "--disable-dev-shm-usage", "--no-first-run", "--allow-file-access-from-files",
            "--virtual-time-budget=5000"]
    return subprocess.run(base + args, capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL, check=False)


class _Dom(HTMLParser):
    """Collects visible text, math elements, table rows and image sources."""

    def __init__(self) -> None:
        super().__init__()
        self.text: list[str] = []
        self.math = 0
        self.rows: list[tuple[int, int]] = []  # (table index, cells)
        self.images: list[str] = []
        self._tables = -1
        self._cells: int | None = None
        self._skip = 0

    def handle_starttag(self, tag, attrs):
        if tag in ("style", "script", "math"):
            self._skip += 1
        if tag == "math":
            self.math += 1
        elif tag == "table":
            self._tables += 1
        elif tag == "tr":
            self._cells = 0
        elif tag in ("td", "th") and self._cells is not None:
            self._cells += 1
        elif tag == "img":
            self.images.append(dict(attrs).get("src", ""))

    def handle_endtag(self, tag):
        if tag in ("style", "script", "math"):
            self._skip -= 1
        elif tag == "tr" and self._cells is not None:
            self.rows.append((self._tables, self._cells))
            self._cells = None

    def handle_data(self, data):
        if not self._skip:
            self.text.append(data)


@pytest.mark.parametrize("page", PAGES)
def test_page_renders_in_chromium(page, tmp_path):
    path = REPORTS / page
    proc = _run(["--dump-dom", path.as_uri()])
    assert proc.returncode == 0 and "<body" in proc.stdout, proc.stderr[-1000:]
    dom = _Dom()
    dom.feed(proc.stdout)
    assert dom.math > 10, "equations are not MathML elements"
    visible = "".join(dom.text)
    for raw in ("\\begin{", "$$", "\\frac", "\\tag{"):
        assert raw not in visible, f"raw LaTeX {raw!r} is visible in {page}"
    tables: dict[int, list[int]] = {}
    for table, cells in dom.rows:
        tables.setdefault(table, []).append(cells)
    for table, counts in tables.items():
        assert len(set(counts)) == 1, f"{page}: table {table} has rows of {counts} cells"
    for src in dom.images:
        image = (path.parent / src).resolve()
        data = image.read_bytes()
        assert data.startswith(b"\x89PNG\r\n\x1a\n") or b"<svg" in data[:2000], src
    shot = tmp_path / "page.png"
    proc = _run([f"--screenshot={shot}", "--window-size=1200,1600", path.as_uri()])
    assert shot.exists() and shot.read_bytes().startswith(b"\x89PNG"), proc.stderr[-1000:]
