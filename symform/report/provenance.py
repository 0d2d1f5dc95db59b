"""Provenance of a generated report: which release, libraries and command made it.

Committed reports must regenerate byte-identically (see :mod:`symform.report.paper`),
so the block records only what is fixed for a release and an environment: the
symform version, the versions of the numerical libraries and the command. A git
commit is shown only when the report is written *outside* the repository (a
committed file can never name the commit that contains it), and never a path or
a time. Tests compare reports with :func:`normalise` applied, which blanks the
library versions (a fresh environment may resolve newer releases).
"""

from __future__ import annotations

import re
import subprocess
from importlib import metadata
from pathlib import Path

__all__ = ["LIBRARIES", "MARKER", "provenance_rows", "provenance_markdown", "normalise"]

#: Libraries whose versions are recorded, in this order.
LIBRARIES = ("sympy", "casadi", "cvxpy", "clarabel", "numpy", "scipy", "matplotlib")

#: The heading that starts the block; everything after it is provenance.
MARKER = "## Provenance"

_VERSION_ROW = re.compile(
    r"^\| (?P<name>[A-Za-z0-9_.-]+) \| [^|\n]* \|$"  # Markdown
    r"|<td>(?P<hname>[A-Za-z0-9_.-]+)</td>\n<td>[^<]*</td>",  # HTML
    re.MULTILINE,
)
_COMMIT_ROW = re.compile(
    r"^\| git commit \| [^|\n]* \|\n|<tr>\n<td>git commit</td>\n<td>[^<]*</td>\n</tr>\n",
    re.MULTILINE,
)
_MARKERS = (MARKER, "<h2>Provenance</h2>")


def _version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "not installed"


def _repo_root() -> Path:
    import symform

    return Path(symform.__file__).resolve().parent.parent


def _git_commit(root: Path) -> str | None:
    try:
        proc = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"],
                              capture_output=True, text=True, timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    commit = proc.stdout.strip()
    return commit if proc.returncode == 0 and re.fullmatch(r"[0-9a-f]{7,40}", commit) else None


def provenance_rows(command: str, out_dir: Path | str | None = None) -> list[list[str]]:
    """``[name, value]`` rows: symform, the libraries, the command, maybe the commit.

    Parameters
    ----------
    command : str
        The command that produced the report, e.g. ``"symform report"``.
    out_dir : path, optional
        Where the report is written; the git commit is added only when this is
        outside the repository.
    """
    import symform

    rows = [["symform", symform.__version__]]
    rows += [[name, _version(name)] for name in LIBRARIES]
    rows.append(["command", f"`{command}`"])
    root = _repo_root()
    if out_dir is not None and not Path(out_dir).resolve().is_relative_to(root):
        commit = _git_commit(root)
        if commit is not None:
            rows.append(["git commit", commit])
    return rows


def provenance_markdown(command: str, out_dir: Path | str | None = None,
                        heading: bool = True) -> str:
    """The provenance block as Markdown (a heading and a two-column table)."""
    lines = [MARKER, ""] if heading else []
    lines += ["| what | version |", "|---|---|"]
    lines += [f"| {name} | {value} |" for name, value in provenance_rows(command, out_dir)]
    return "\n".join(lines) + "\n"


def normalise(text: str) -> str:
    """``text`` with the provenance block's library versions and git commit blanked.

    The symform version and the command are kept: they are fixed by the commit.
    """
    for marker in _MARKERS:
        head, sep, tail = text.partition(marker)
        if sep:
            break
    else:
        return text
    tail = _COMMIT_ROW.sub("", tail)

    def blank(m: re.Match) -> str:
        if m.group("name") in LIBRARIES:
            return f"| {m.group('name')} | * |"
        if m.group("hname") in LIBRARIES:
            return f"<td>{m.group('hname')}</td>\n<td>*</td>"
        return m.group(0)

    return head + sep + _VERSION_ROW.sub(blank, tail)
