"""Reading and writing user-named files safely.

Special files (FIFOs, devices, directories, sockets) are refused *before* they are
opened, so a FIFO cannot block and ``/dev/zero`` cannot exhaust memory; reads are
bounded in size; decode and OS errors become one-line :class:`SymformError`s that
quote the path, never the file's content. Output paths are checked before the work
that produces them starts.
"""

from __future__ import annotations

import os
import stat
import tomllib
from pathlib import Path
from typing import Any

from symform.errors import SpecError, SymformError

__all__ = ["MAX_INPUT_BYTES", "read_text_file", "parse_toml", "check_output_path",
           "check_output_dir", "short_path"]

#: Largest vehicle or spec file symform reads (a real one is a few kB).
MAX_INPUT_BYTES = 4 * 1024 * 1024
_MAX_PATH_CHARS = 1024


def short_path(path: str | os.PathLike) -> str:
    """A path for a message, shortened in the middle when absurdly long."""
    text = os.fspath(path)
    return text if len(text) <= 120 else f"{text[:60]}...{text[-40:]}"


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def read_text_file(path: str | os.PathLike, *, what: str,
                   error: type[SymformError] = SpecError,
                   max_bytes: int = MAX_INPUT_BYTES) -> str:
    """Read a UTF-8 text file named by a user, refusing special and oversized files.

    Raises
    ------
    SymformError
        ``error`` with a message naming ``what`` and the path.
    """
    text_path = os.fspath(path)
    if not text_path:
        raise error(f"{what}: the path is empty; give a file name")
    if len(text_path) > _MAX_PATH_CHARS:
        raise error(f"{what}: the path is {len(text_path)} characters long; "
                    f"give a path of at most {_MAX_PATH_CHARS}")
    try:
        info = os.stat(text_path)
    except FileNotFoundError:
        raise error(f"{what} {short_path(text_path)} does not exist") from None
    except OSError as exc:
        raise error(f"{what} {short_path(text_path)} cannot be read: "
                    f"{exc.strerror or exc}") from None
    if not stat.S_ISREG(info.st_mode):
        raise error(f"{what} {short_path(text_path)} is {_kind(info.st_mode)}; "
                    "give a regular TOML file")
    if info.st_size > max_bytes:
        raise error(f"{what} {short_path(text_path)} is {info.st_size} bytes, larger than "
                    f"the {max_bytes} bytes a {what} may have")
    try:
        # O_NONBLOCK: should the file have been swapped for a FIFO since the stat,
        # opening it still returns at once.
        fd = os.open(text_path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as fh:
            if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
                raise error(f"{what} {short_path(text_path)} is not a regular file")
            raw = fh.read(max_bytes + 1)
    except OSError as exc:
        raise error(f"{what} {short_path(text_path)} cannot be read: "
                    f"{exc.strerror or exc}") from None
    if len(raw) > max_bytes:
        raise error(f"{what} {short_path(text_path)} is larger than {max_bytes} bytes")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{what} {short_path(text_path)} is not UTF-8 text (byte {exc.start}); "
                    "give a TOML text file") from None


def parse_toml(text: str, *, what: str, error: type[SymformError] = SpecError) -> dict[str, Any]:
    """Parse TOML text, turning syntax errors and pathological nesting into ``error``."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{what} is not valid TOML: {exc}") from None
    except RecursionError:
        raise error(f"{what} nests arrays or tables too deeply to be a vehicle or fleet "
                    "description; flatten it") from None


def check_output_path(path: str | os.PathLike, *, what: str, overwrite: bool = True) -> Path:
    """Check, before any work, that a file can be written at ``path``.

    The parent directory must exist and be writable, ``path`` must not be a directory or
    special file, and with ``overwrite=False`` must not exist.
    """
    text = os.fspath(path)
    if not text.strip():
        raise SpecError(f"{what}: the path is empty; give a file name")
    if len(text) > _MAX_PATH_CHARS:
        raise SpecError(f"{what}: the path is {len(text)} characters long")
    target = Path(text)
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise SpecError(f"{what}: the directory {short_path(parent)} does not exist; create it "
                        "or choose another path")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise SpecError(f"{what}: the directory {short_path(parent)} is not writable; "
                        "choose another path")
    if target.exists() or target.is_symlink():
        if target.is_dir():
            raise SpecError(f"{what}: {short_path(target)} is a directory; give a file path")
        if not target.is_file():
            raise SpecError(f"{what}: {short_path(target)} is not a regular file")
        if not overwrite:
            raise SpecError(f"{what}: {short_path(target)} already exists; remove it or "
                            "choose another path")
        if not os.access(target, os.W_OK):
            raise SpecError(f"{what}: {short_path(target)} is not writable")
    return target


def check_output_dir(path: str | os.PathLike, *, what: str) -> Path:
    """Check that ``path`` is, or can be created as, a writable directory."""
    text = os.fspath(path)
    if not text.strip():
        raise SpecError(f"{what}: the directory name is empty")
    target = Path(text)
    probe = target
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise SpecError(f"{what}: {short_path(probe)} exists and is not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise SpecError(f"{what}: {short_path(probe)} is not writable; choose another directory")
    return target
