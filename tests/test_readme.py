"""Every code block of README.md is executed (or, for data blocks, parsed).

Rules, so that the README stays honest without the test re-installing itself:

* ``bash`` blocks: each line is a command; commands joined by ``&&`` run in
  order. ``pip install ...`` (that is how this environment was made) and
  ``python -m pytest ...`` (that is this very run) are the only commands not
  executed. ``symform ...`` runs :func:`symform.cli.main` in this process (the same
  code as the console script, without a new interpreter and cold caches per
  command; ``tests/cli`` covers the console script itself). The heavy commands
  (:data:`HEAVY`: the full report, the derivations and the Dask sweep, which the
  session fixtures and other tests cover too) run only with ``-m slow``, as a
  subprocess of the installed console script.
* ``python`` blocks run in one shared namespace, in README order.
* ``toml`` blocks are parsed with tomllib; a block whose first line is
  ``# file: NAME`` is written to NAME first, so later blocks can use it.

Everything runs in a temporary working directory holding a copy of
``examples/``, so nothing in the checkout is overwritten. Blocks tagged
``<!-- slow -->`` on the line before them run only with ``-m slow``.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
_BLOCK = re.compile(r"(<!-- slow -->\n)?```(\w+)\n(.*?)```", re.DOTALL)
_SKIPPED = ("pip install", "python -m pytest", "python -m venv", ". ", "source ")
HEAVY = ("symform report", "symform derive", "symform sweep")


def _blocks():
    text = README.read_text(encoding="utf-8")
    return [(m.group(2), m.group(3), bool(m.group(1))) for m in _BLOCK.finditer(text)]


def _commands(block: str):
    for line in block.splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        for part in line.split("&&"):
            part = part.strip()
            if part and not part.startswith(_SKIPPED):
                yield part


def _symform_exe() -> list[str]:
    exe = shutil.which("symform", path=os.path.dirname(sys.executable))
    return [exe] if exe else [sys.executable, "-m", "symform.cli"]


def _run_symform(command: str, argv: list[str], tmp_path: Path, in_process: bool,
                 capsys) -> None:
    if not in_process:
        proc = subprocess.run(_symform_exe() + argv[1:], cwd=tmp_path, capture_output=True,
                              text=True, timeout=1800)
        assert proc.returncode == 0, f"{command!r} failed:\n{proc.stderr[-2000:]}"
        return
    from symform.cli import main

    status = main(argv[1:])
    err = capsys.readouterr().err if capsys is not None else ""
    assert status == 0, f"{command!r} failed:\n{err[-2000:]}"


def _run_all(tmp_path: Path, include_slow: bool, capsys=None) -> int:
    shutil.copytree(ROOT / "examples", tmp_path / "examples", dirs_exist_ok=True)
    namespace: dict = {"__name__": "__readme__"}
    ran = 0
    for lang, body, slow in _blocks():
        if slow and not include_slow:
            continue
        if lang == "toml":
            first = body.splitlines()[0] if body else ""
            if first.startswith("# file:"):
                (tmp_path / first.split(":", 1)[1].strip()).write_text(body, encoding="utf-8")
            tomllib.loads(body)
        elif lang == "python":
            exec(compile(body, "README.md", "exec"), namespace)  # noqa: S102
        elif lang == "bash":
            for command in _commands(body):
                argv = shlex.split(command)
                heavy = command.startswith(HEAVY)
                if heavy and not include_slow:
                    continue
                if argv[0] == "symform":
                    _run_symform(command, argv, tmp_path, not heavy, capsys)
                    continue
                proc = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True,
                                      timeout=1800)
                assert proc.returncode == 0, f"{command!r} failed:\n{proc.stderr[-2000:]}"
        else:
            continue
        ran += 1
    return ran


def test_readme_opens_with_install_and_test_commands():
    blocks = _blocks()
    assert blocks[0][0] == "bash" and "pip install -e" in blocks[0][1]
    assert blocks[1][0] == "bash" and "python -m pytest" in blocks[1][1]


def test_readme_code_blocks_run(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert _run_all(tmp_path, include_slow=False, capsys=capsys) > 0


def test_heavy_commands_are_in_the_readme():
    """The commands left to the slow test are really there (so that test is not empty)."""
    commands = [c for lang, body, _ in _blocks() if lang == "bash" for c in _commands(body)]
    assert {h for h in HEAVY if any(c.startswith(h) for c in commands)} == set(HEAVY)


@pytest.mark.slow
def test_readme_slow_blocks_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _run_all(tmp_path, include_slow=True)
