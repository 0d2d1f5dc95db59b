"""Test-session setup shared by every layer's tests.

Expensive outputs are built once per test run and shared, also across pytest-xdist
workers (``-n auto`` in ``addopts``): the first worker that asks builds them under a
file lock in the run's common temporary folder, the others wait and reuse them.
Layers adding tests should use these fixtures instead of regenerating:

* ``report_build`` -> ``(out_dir, files)``: one ``symform report`` into a temporary
  folder (it also runs every derivation script into ``out_dir / "derivations"``).
* ``derivation_build`` -> the files of one ``symform derive`` (without the report).
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import matplotlib
import pytest
from filelock import FileLock

matplotlib.use("Agg")

# Compiled CasADi functions are cached on disk; tests use a private cache folder so
# that they neither read a user's cache nor leave files in it. Subprocesses (CLI
# tests) inherit the variable. Under xdist every worker is its own process: the
# controller sets the variable first and the workers inherit it, so they share one
# warm cache (writes to it are atomic, see symform.numeric.cache).
if "SYMFORM_CACHE_DIR" not in os.environ:
    os.environ["SYMFORM_CACHE_DIR"] = tempfile.mkdtemp(prefix="symform-test-cache-")


def shared_build(tmp_path_factory: pytest.TempPathFactory, name: str,
                 build: Callable[[Path], list[Path]]) -> list[Path]:
    """Run ``build(folder)`` once per test run (across xdist workers) and return its files.

    ``folder`` is ``<run's base temp>/<name>``; the list of files is stored beside it.
    """
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent  # the folder all workers of this run share
    folder = root / name
    index = root / f"{name}.files.json"
    with FileLock(str(root / f"{name}.lock")):
        if not index.exists():
            files = build(folder)
            index.write_text(json.dumps([str(p) for p in files]), encoding="utf-8")
    return [Path(p) for p in json.loads(index.read_text(encoding="utf-8"))]


@pytest.fixture(scope="session")
def report_build(tmp_path_factory) -> tuple[Path, list[Path]]:
    """One ``symform report`` of the whole run: ``(out_dir, files written)``."""
    from symform.report import build_report

    files = shared_build(tmp_path_factory, "report", build_report)
    out = Path(os.path.commonpath([str(p) for p in files]))
    return out, files


@pytest.fixture(scope="session")
def derivation_build(tmp_path_factory) -> list[Path]:
    """One ``symform derive`` of the whole run (Markdown, LaTeX, HTML): a fraction of
    :func:`report_build`'s time, so the default suite compares the derivations while the
    whole report's comparison is marked ``slow``."""
    from symform.report.derivations import run_derivations

    return sorted(shared_build(tmp_path_factory, "derivations", run_derivations))
