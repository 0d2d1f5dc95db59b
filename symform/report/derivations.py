"""Run every literate derivation script in ``derivations/`` (``symform derive``).

Each ``derivations/<name>.py`` defines ``main(out_dir: pathlib.Path) -> list[Path]``
and writes its report (Markdown + LaTeX, see :mod:`symform.report.document`) into
``out_dir``; this module adds an offline HTML page (MathML) for every Markdown report,
with the provenance table. Scripts run in sorted file-name order; files starting with
``_`` are helpers and are skipped.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

from symform._progress import Progress
from symform._progress import progress as progress_bar
from symform.errors import SymformError

__all__ = ["derivations_dir", "derivation_scripts", "run_derivations", "write_html_page"]


def derivations_dir() -> Path:
    """The ``derivations/`` folder next to the ``symform`` package (the repository root)."""
    import symform

    return Path(symform.__file__).resolve().parent.parent / "derivations"


def derivation_scripts(folder: Path | None = None) -> list[Path]:
    """The derivation scripts, sorted by file name.

    Raises
    ------
    SymformError
        If the folder does not exist or holds no scripts.
    """
    folder = derivations_dir() if folder is None else Path(folder)
    if not folder.is_dir():
        raise SymformError(
            f"derivations folder {folder} not found; run symform derive from a source checkout "
            "(the derivation scripts are not part of an installed wheel)"
        )
    scripts = sorted(p for p in folder.glob("*.py") if not p.name.startswith("_"))
    if not scripts:
        raise SymformError(f"no derivation scripts (*.py) in {folder}; nothing to derive")
    return scripts


def _load(script: Path):
    name = f"symform_derivation_{script.stem}"
    spec = importlib.util.spec_from_file_location(name, script)
    if spec is None or spec.loader is None:  # pragma: no cover - a .py file always loads
        raise SymformError(f"cannot import derivation script {script}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except SymformError:
        raise
    except Exception as exc:
        del sys.modules[name]
        raise SymformError(
            f"derivation script {script.name} failed to import: {type(exc).__name__}: {exc}"
        ) from exc
    if not callable(getattr(module, "main", None)):
        raise SymformError(
            f"derivation script {script.name} has no main(out_dir) function; define one "
            "that writes its report and returns the written paths"
        )
    return module


def write_html_page(md_path: Path, command: str = "symform derive") -> Path:
    """Write ``<md_path stem>.html`` next to a Markdown report, with the provenance table."""
    from symform.report.html import markdown_to_html
    from symform.report.provenance import provenance_markdown

    text = md_path.read_text(encoding="utf-8")
    lines = text.splitlines()
    title = lines[0].lstrip("# ").strip() if lines else md_path.stem
    text = text.rstrip("\n") + "\n\n" + provenance_markdown(command, md_path.parent,
                                                            heading="## Provenance" not in text)
    page = md_path.with_suffix(".html")
    page.write_text(markdown_to_html(text, title), encoding="utf-8", newline="\n")
    return page


def run_derivations(
    out_dir: Path | str = Path("reports/derivations"), folder=None, only=None,
    progress: bool | Progress = False,
) -> list[Path]:
    """Run every derivation script and return the files they wrote.

    Parameters
    ----------
    out_dir : path
        Where the reports go (default ``reports/derivations``).
    folder : path, optional
        Scripts folder (default :func:`derivations_dir`).
    only : iterable of str, optional
        Run only the scripts with these stems (e.g. ``["kinematics"]``).
    progress : bool or Progress
        ``True`` shows a bar on stderr advancing per script; a
        :class:`symform._progress.Progress` handle (an enclosing command's bar) is
        advanced by one per script instead.

    Returns
    -------
    list of pathlib.Path
        In script order; each script's files followed by the HTML page of its
        Markdown report.

    Raises
    ------
    SymformError
        If the folder is missing, a name in ``only`` is unknown, a script has no
        ``main``, or a script fails.
    """
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SymformError(
            f"cannot create output directory {out_dir}: {exc.strerror}; choose a writable --out"
        ) from None
    scripts = derivation_scripts(folder)
    if only is not None:
        wanted = set(only)
        unknown = sorted(wanted - {p.stem for p in scripts})
        if unknown:
            raise SymformError(
                f"no derivation scripts named {unknown}; available: {[p.stem for p in scripts]}"
            )
        scripts = [p for p in scripts if p.stem in wanted]
    if isinstance(progress, Progress):
        return _run_scripts(scripts, out_dir, progress)
    with progress_bar(bool(progress), total=len(scripts), description="derive") as bar:
        return _run_scripts(scripts, out_dir, bar)


def _run_scripts(scripts: list[Path], out_dir: Path, bar: Progress) -> list[Path]:
    written: list[Path] = []
    for script in scripts:
        bar.update(description=f"derive {script.stem}")
        module = _load(script)
        try:
            paths = module.main(out_dir)
        except SymformError:
            raise
        except Exception as exc:
            raise SymformError(
                f"derivation script {script.name} failed: {type(exc).__name__}: {exc}"
            ) from exc
        paths = [Path(p) for p in paths or []]
        written += paths + [write_html_page(p) for p in paths if p.suffix == ".md"]
        bar.advance()
    return written
