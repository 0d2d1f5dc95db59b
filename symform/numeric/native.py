"""Native (C-compiled) versions of a model's ``rhs`` and ``jacobian``, per model.

:class:`NativeFunctions` owns the libraries of one :class:`~symform.numeric.NumericModel`:
it loads a library that is already in the cache or compiles one, on demand (a large
batch, an explicit :meth:`~symform.numeric.NumericModel.native` call: the caller waits)
or in a background thread (single linearizations: a cached library is loaded and
verified, or after :data:`NATIVE_HOT_CALLS` calls one is compiled, while the calls keep
running on CasADi's virtual machine and switch to the compiled code when it is ready,
so a loop of single calls never waits for the compiler or the loader). Compiler choice,
``$CC``, ``$SYMFORM_NATIVE``, flags, the time limit and the integrity checks of a
library are :mod:`symform.numeric.compiled`'s.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import casadi as ca

from symform.errors import SpecError
from symform.numeric.strided import DRIVER_VERSION

__all__ = ["NativeFunctions", "NATIVE_THRESHOLD", "NATIVE_HOT_CALLS", "NAMES"]

#: Batches of at least this many points use the C-compiled functions (compiled once per
#: model and cached on disk).
NATIVE_THRESHOLD = 1000
#: After this many single :meth:`~symform.numeric.NumericModel.linearize` calls the model
#: starts compiling (or loading the cached) native Jacobian in a background thread.
NATIVE_HOT_CALLS = 200
#: The functions that have native versions.
NAMES = ("rhs", "jacobian")

#: name -> casadi.Function, and ``<name>_strided`` -> StridedDriver.
Library = dict[str, Any]


def check_name(name: str) -> None:
    """Raise :class:`SpecError` unless ``name`` is ``"rhs"`` or ``"jacobian"``."""
    if name not in NAMES:
        raise SpecError(f"native functions are 'rhs' and 'jacobian', not {name!r}")


class NativeFunctions:
    """The compiled libraries of one model (loaded or compiled lazily, thread-safe).

    Parameters
    ----------
    key : str
        The model's expression key (names the library files).
    directory : Path or None
        The cache directory; ``None`` (no trusted cache) compiles into a private
        per-process directory.
    enabled : bool
        ``False`` never compiles nor loads (the model's ``native=False``).
    references : callable name -> list of casadi.Function
        The virtual-machine functions to put in the library of ``name``.
    """

    def __init__(self, key: str, directory: Path | None, enabled: bool,
                 references: Callable[[str], list[ca.Function]]) -> None:
        self.key = key
        self.directory = directory
        self.enabled = bool(enabled)
        self._references = references
        self._libraries: dict[str, Library | None] = {}
        self._build_lock = threading.Lock()  # one load/compile at a time
        self._threads: dict[str, threading.Thread] = {}
        self._single_calls = 0

    def stem(self, name: str) -> str:
        """File name of the library of ``name`` without suffix (a C identifier)."""
        # The version of the strided batch loop (symform.numeric.strided) the library
        # holds is in its name: a process that loaded an older library never gets it
        # back from dlopen (which matches by path) for a rebuilt one.
        return f"symform_{self.key[:32]}_s{DRIVER_VERSION}_{name}"

    def attempted(self, name: str) -> bool:
        """Whether loading/compiling ``name`` has finished (successfully or not)."""
        return name in self._libraries

    def loaded(self, name: str) -> Library | None:
        """The library of ``name`` if it is loaded, else ``None`` (never compiles)."""
        return self._libraries.get(name)

    def available(self, name: str) -> bool:
        """A compiled library for ``name`` exists in the cache but is not loaded yet."""
        return (
            self.enabled
            and name not in self._libraries
            and self.directory is not None
            and (self.directory / f"{self.stem(name)}.so").is_file()
            and (self.directory / f"{self.stem(name)}.so.json").is_file()
        )

    def library(self, name: str) -> Library | None:
        """The library of ``name``: loaded from the cache or compiled now (blocking).

        Waits for a background compile of the same library instead of starting a
        second one. ``None`` if native code is off or impossible (no C compiler).
        """
        check_name(name)
        if not self.enabled:
            return None
        if name not in self._libraries:
            with self._build_lock:
                if name not in self._libraries:
                    self._libraries[name] = self._load_or_compile(name)
        return self._libraries[name]

    def count_single_call(self) -> None:
        """Count one single linearization; the :data:`NATIVE_HOT_CALLS`-th starts the
        background compile of the Jacobian (the calls go on on the virtual machine)."""
        self._single_calls += 1
        if self._single_calls == NATIVE_HOT_CALLS and self.enabled:
            self.compile_in_background("jacobian")

    def compile_in_background(self, name: str) -> None:
        """Start loading/compiling ``name`` in a thread (no-op if done or running).

        The thread is not a daemon: a process that exits while it runs waits for the
        compiler (bounded by :data:`symform.numeric.compiled.COMPILE_TIMEOUT`), so no
        half-built file is left in the cache.
        """
        check_name(name)
        if not self.enabled or name in self._libraries or name in self._threads:
            return
        thread = threading.Thread(target=self._background, args=(name,),
                                  name=f"symform-native-{name}")
        self._threads[name] = thread
        thread.start()

    def wait(self, timeout: float | None = None) -> bool:
        """Wait for background compiles; True if none is running any more."""
        for thread in list(self._threads.values()):
            thread.join(timeout)
        return not any(t.is_alive() for t in self._threads.values())

    def _background(self, name: str) -> None:
        try:
            self.library(name)
        except Exception:  # a background failure means: stay on the virtual machine
            with self._build_lock:
                self._libraries.setdefault(name, None)

    def _load_or_compile(self, name: str) -> Library | None:
        from symform.numeric import compiled

        if not compiled.native_enabled():
            return None  # before building the references: nothing to compile them for
        if self.directory is None:
            self.directory = compiled.session_directory()
        return compiled.load_or_compile(self._references(name), self.directory,
                                        self.stem(name), drivers=(name,))
