"""Native (C) compilation of CasADi functions: the one place for its options.

The compiler (``$CC``, see :func:`compiler_command`), ``$SYMFORM_NATIVE``
(:func:`native_enabled`), the flags and the time limit are decided here for every
compile in symform. Generated C code evaluates a model's functions faster than
CasADi's virtual machine (measured in benchmarks/RESULTS.md). The generated
library is cached next to the serialized functions (same key) and is never trusted
blindly. Loading a shared library runs its constructors, so before ``dlopen`` its
SHA-256 must match the one recorded in its index entry ``<stem>.so.json`` when
symform built it (a planted or altered library, or one without an entry, is rebuilt,
never loaded), and the directory must pass
:func:`symform.numeric.cache.cache_dir_problem` (else a private per-process directory
is used). After loading, it is evaluated at a fixed pseudo-random point and compared
with the virtual-machine function; a mismatch or a load failure means it is rebuilt.
Without a C compiler everything still works on the virtual machine.

The compiler runs in its own process group with a time limit
(:data:`COMPILE_TIMEOUT`); when it fails, hangs or is missing, the whole group is
killed, nothing is left in the cache, and the caller falls back to the virtual
machine. ``$SYMFORM_NATIVE=0`` turns native compilation off everywhere.
"""

from __future__ import annotations

import atexit
import ctypes
import hashlib
import json
import os
import shlex
import shutil
import signal
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from symform.numeric.strided import StridedDriver, driver_source

__all__ = [
    "COMPILE_TIMEOUT",
    "compiler_command",
    "find_compiler",
    "native_enabled",
    "load_or_compile",
    "matches_reference",
    "session_directory",
    "jit_options",
]

#: Seconds the C compiler may take before it is killed.
COMPILE_TIMEOUT = 60.0

# No FMA contraction: the compiled code then rounds exactly like CasADi's virtual machine
# (same operations in the same order), so results do not depend on which one ran.
_FLAGS = ["-O3", "-ffp-contract=off", "-shared", "-fPIC"]


def compiler_command() -> list[str] | None:
    """The C compiler command: ``$CC`` if set, else ``cc``/``gcc``/``clang`` on the PATH.

    ``$CC`` may carry arguments (``CC="ccache gcc"``, ``CC="gcc -m64"``; split like a
    shell would, never evaluated). A ``$CC`` that names no executable means no compiler
    (the virtual machine is used), not a silent switch to another compiler.
    """
    cc = os.environ.get("CC", "").strip()
    if cc:
        try:
            words = shlex.split(cc)
        except ValueError:
            return None
        path = shutil.which(words[0]) if words else None
        return [path, *words[1:]] if path else None
    for candidate in ("cc", "gcc", "clang"):
        path = shutil.which(candidate)
        if path:
            return [path]
    return None


def find_compiler() -> str | None:
    """Path of the C compiler executable of :func:`compiler_command`, or ``None``."""
    command = compiler_command()
    return None if command is None else command[0]


def native_enabled() -> bool:
    """False if ``$SYMFORM_NATIVE`` is ``0``/``false``/``no``/``off``."""
    return os.environ.get("SYMFORM_NATIVE", "1").strip().lower() not in ("0", "false", "no", "off")


def _run_compiler(command: list[str]) -> None:
    """Run the compiler in its own process group; kill the group on timeout."""
    proc = subprocess.Popen(
        command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True
    )
    try:
        _, err = proc.communicate(timeout=COMPILE_TIMEOUT)
    except subprocess.TimeoutExpired:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # the driver and cc1/as/ld it started
        except OSError:
            proc.kill()
        proc.communicate()
        raise
    if proc.returncode != 0:
        raise subprocess.CalledProcessError(proc.returncode, command, stderr=err)


def matches_reference(candidate: ca.Function, reference: ca.Function, seed: int = 7) -> bool:
    """True if ``candidate`` reproduces ``reference`` at a pseudo-random point (to 1e-12)."""
    try:
        if candidate.n_in() != reference.n_in() or candidate.n_out() != reference.n_out():
            return False
        rng = np.random.default_rng(seed)
        args = [rng.uniform(0.2, 0.8, reference.size_in(i)) for i in range(reference.n_in())]
        got = candidate.call(args)
        want = reference.call(args)
        for g, w in zip(got, want):
            g, w = np.asarray(ca.densify(g)), np.asarray(ca.densify(w))
            if g.shape != w.shape or not np.allclose(g, w, rtol=1e-12, atol=1e-12):
                return False
    except Exception:
        return False
    return True


_SESSION_DIR: Path | None = None


def session_directory() -> Path:
    """A private directory for libraries of uncached models, removed when Python exits."""
    global _SESSION_DIR
    if _SESSION_DIR is None:
        _SESSION_DIR = Path(tempfile.mkdtemp(prefix="symform-native-"))
        atexit.register(shutil.rmtree, _SESSION_DIR, ignore_errors=True)
    return _SESSION_DIR


def _sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _write_index(index: Path, stem: str, digest: str) -> None:
    """Record the library's SHA-256 (atomically) in its index entry."""
    from symform.numeric.cache import FORMAT_VERSION

    entry = {"format": FORMAT_VERSION, "casadi": ca.__version__, "stem": stem,
             "sha256": digest}
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".json", dir=index.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump(entry, fh, sort_keys=True)
        os.replace(tmp, index)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _recorded_hash_matches(lib: Path, index: Path, stem: str) -> bool:
    """True if ``lib`` is a regular file whose SHA-256 is the one its index entry records."""
    from symform.numeric.cache import FORMAT_VERSION

    try:
        if not (lib.is_file() and index.is_file()):
            return False
        entry = json.loads(index.read_text(encoding="utf-8"))
        if not isinstance(entry, dict) or entry.get("format") != FORMAT_VERSION or entry.get(
            "casadi"
        ) != ca.__version__ or entry.get("stem") != stem:
            return False
        recorded = entry.get("sha256")
        return isinstance(recorded, str) and recorded == _sha256_file(lib)
    except (OSError, ValueError):
        return False


def load_or_compile(
    references: list[ca.Function], directory: Path, stem: str, drivers: Sequence[str] = ()
) -> dict[str, Any] | None:
    """Native versions of ``references`` from ``directory/stem.so``, compiled if needed.

    Parameters
    ----------
    references : list of casadi.Function
        The (virtual-machine) functions to compile into one library.
    directory : Path
        Where the shared library lives (created if missing).
    stem : str
        File name without suffix (the cache key and function name; a C identifier).
    drivers : sequence of str
        Names of references that also get the strided batch loop
        (:class:`symform.numeric.strided.StridedDriver`, under ``<name>_strided``).

    Returns
    -------
    dict name -> casadi.Function (or StridedDriver), or None
        ``None`` when no compiler is available, compilation fails, or the compiled
        code does not reproduce the references.
    """
    if not native_enabled():
        return None
    from symform.numeric.cache import ensure_cache_dir

    if ensure_cache_dir(directory) is not None:
        directory = session_directory()  # never load from (or build into) an untrusted one
    lib = directory / f"{stem}.so"
    index = directory / f"{stem}.so.json"

    def load() -> dict[str, ca.Function] | None:
        if not _recorded_hash_matches(lib, index, stem):
            return None  # planted, altered or from an older symform: rebuild, never dlopen
        out: dict[str, Any] = {}
        for ref in references:
            fun = ca.external(ref.name(), str(lib))
            if not matches_reference(fun, ref):
                return None
            out[ref.name()] = fun
        if drivers:
            handle = ctypes.CDLL(str(lib))  # the handle ca.external opened (same path)
            for ref in references:
                if ref.name() in drivers:
                    driver = StridedDriver(handle, ref)
                    if not driver_matches_reference(driver, ref):
                        return None
                    out[f"{ref.name()}_strided"] = driver
        return out

    if lib.is_file():
        try:
            loaded = load()
            if loaded is not None:
                return loaded
        except Exception:
            pass
    compiler = compiler_command()
    if compiler is None:
        return None
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=directory, prefix=".build-") as tmp:
            src = Path(tmp) / f"{stem}.c"
            gen = ca.CodeGenerator(src.name, {"with_header": False})
            for ref in references:
                gen.add(ref)
            gen.generate(str(Path(tmp)) + os.sep)
            if drivers:
                with open(src, "a", encoding="utf-8") as fh:
                    for ref in references:
                        if ref.name() in drivers:
                            fh.write(driver_source(ref.name()))
            out = Path(tmp) / f"{stem}.so"
            _run_compiler([*compiler, *_FLAGS, "-o", str(out), str(src)])
            digest = _sha256_file(out)
            # A fresh inode, so a process that already loaded the old file keeps it intact.
            os.replace(out, lib)
            _write_index(index, stem, digest)
        return load()
    except (OSError, subprocess.SubprocessError, RuntimeError, AttributeError, ValueError):
        return None


def driver_matches_reference(driver: StridedDriver, reference: ca.Function,
                             seed: int = 11) -> bool:
    """True if ``driver`` reproduces ``reference`` at three pseudo-random points (1e-12)."""
    try:
        rng = np.random.default_rng(seed)
        X = rng.uniform(0.2, 0.8, (3, reference.nnz_in(0)))
        U = rng.uniform(0.2, 0.8, (3, reference.nnz_in(1)))
        results = [np.empty(3 * size) for size in driver.out_len]
        if driver(X, U, results) != 3:
            return False
        for i in range(3):
            want = reference.call([X[i], U[i]])
            for k, w in enumerate(want):
                got = results[k][i * driver.out_len[k]:(i + 1) * driver.out_len[k]]
                w = np.asarray(ca.densify(w)).ravel(order="F")
                if not np.allclose(got, w, rtol=1e-12, atol=1e-12):
                    return False
    except Exception:
        return False
    return True


_JIT_FLAGS = ["-O2", "-ffp-contract=off"]


def jit_options() -> dict:
    """CasADi ``Function`` options that compile it to C, or ``{}`` to stay interpreted.

    The compiler is :func:`find_compiler`'s (``$CC``, else ``cc``/``gcc``/``clang``), with
    ``-O2 -ffp-contract=off`` so the compiled code rounds like CasADi's virtual machine.
    With ``$SYMFORM_NATIVE`` off or no compiler on the PATH the result is ``{}``: the
    function then runs on the SX virtual machine, with the same results.

    CasADi writes the generated ``.c``/``.so`` files into the current directory unless
    told otherwise; they go into :func:`session_directory` (private, removed at exit),
    so a user's working directory stays clean.

    Returns
    -------
    dict
        Options for ``casadi.Function(name, args, outs, options)``.
    """
    compiler = find_compiler() if native_enabled() else None
    if compiler is None:
        return {}
    # CasADi's own clean-up would run after the directory is gone (warnings at exit).
    return {"jit": True, "compiler": "shell", "jit_cleanup": False,
            "jit_options": {"compiler": compiler, "flags": list(_JIT_FLAGS),
                            "verbose": False, "cleanup": False,
                            "directory": str(session_directory()) + os.sep}}
