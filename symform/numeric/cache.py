"""On-disk cache of a model's compiled CasADi functions.

An entry is one JSON file named by its key: the SHA-256 of the model's substituted
expression (:func:`expression_fingerprint` of ``f``, the states and the inputs), the
CasADi version, the source of the translating code (:func:`translator_fingerprint`)
and this module's format version. The fingerprint is a Merkle hash
of the expression DAG: each node's digest covers its class name and its children's
digests (atoms: exact text - symbol name and assumptions, exact float mantissa), so it
identifies the same content as ``sympy.srepr`` but visits each shared subexpression
once (``srepr`` walks the tree, repeating shared subexpressions). The file holds the key
again, the serialized functions (``casadi.Function.serialize``) and a SHA-256 checksum of
each. A load re-checks all of them and the functions' input/output shapes; any
mismatch or parse error counts as a miss and the entry is rebuilt and rewritten.
Writes go to a temporary file in the same directory followed by ``os.replace``, so
a reader never sees half an entry.

A second kind of entry, ``source-<hash>.json``, maps a *source fingerprint* (a hash of
whatever the model is built from, e.g. a vehicle's TOML bytes and the building code;
:func:`symform.vehicles.fingerprint.source_fingerprint`) to the expression key and the
few facts a :class:`~symform.numeric.NumericModel` needs without its SymPy model
(name, state and input names, input bounds, reference speed). It is checksummed and
validated the same way; on any defect the model is built from source again.

Location: ``$SYMFORM_CACHE_DIR`` if set, else the platform's user cache directory
(``platformdirs.user_cache_dir("symform")``) with a ``numeric`` subdirectory.

Trust: the cache holds compiled shared libraries that are ``dlopen``ed, so the directory
is created with mode 0700 and is used only if it is owned by the current user and not
writable by group or others (:func:`cache_dir_problem`). A directory that fails this is
not an error: nothing is read from it or written to it, models are built afresh and
native libraries are compiled into a private per-process directory; ``cache_status``
says ``"disabled (...)"`` with the reason. A compiled library is loaded only after its
SHA-256 matches the one recorded in its index entry (``<stem>.so.json``) when it was
built (:mod:`symform.numeric.compiled`).
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import stat
import tempfile
from collections.abc import Mapping
from pathlib import Path

import casadi as ca

__all__ = [
    "FORMAT_VERSION",
    "ENV_VAR",
    "default_cache_dir",
    "cache_key",
    "expression_fingerprint",
    "FunctionCache",
    "source_key",
    "cache_dir_problem",
    "ensure_cache_dir",
]

#: 6: native libraries carry a SHA-256 index entry; older entries are rebuilt.
FORMAT_VERSION = 6
ENV_VAR = "SYMFORM_CACHE_DIR"


def default_cache_dir() -> Path:
    """The cache directory: ``$SYMFORM_CACHE_DIR`` or the user cache dir of symform."""
    env = os.environ.get(ENV_VAR)
    if env:
        return Path(env).expanduser()
    import platformdirs

    return Path(platformdirs.user_cache_dir("symform")) / "numeric"


def cache_dir_problem(directory: str | os.PathLike) -> str | None:
    """Why ``directory`` must not be trusted as a cache, or ``None`` if it may be.

    A directory that does not exist yet is fine (it is created with mode 0700). An
    existing one must be a directory owned by the current user and not writable by
    group or others: anyone who can write there could plant a library that symform
    would load.
    """
    try:
        info = os.stat(directory)
    except (FileNotFoundError, NotADirectoryError):
        return None  # created on the first write (which fails quietly if it cannot)
    except (OSError, ValueError) as exc:
        return f"cache directory {directory} cannot be inspected ({exc})"
    if not stat.S_ISDIR(info.st_mode):
        return f"cache path {directory} is not a directory"
    if hasattr(os, "getuid") and info.st_uid != os.getuid():
        return f"cache directory {directory} is not owned by the current user"
    if info.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return (f"cache directory {directory} is writable by group or others "
                f"(mode {stat.S_IMODE(info.st_mode):o}); chmod 700 it to use the cache")
    return None


def ensure_cache_dir(directory: str | os.PathLike) -> str | None:
    """Create ``directory`` (mode 0700) if needed; the reason it cannot be used, or None."""
    problem = cache_dir_problem(directory)
    if problem is not None:
        return problem
    try:
        Path(directory).mkdir(mode=0o700, parents=True, exist_ok=True)
    except OSError as exc:
        return f"cache directory {directory} cannot be created ({exc.strerror or exc})"
    return cache_dir_problem(directory)


def _atom_text(node) -> str:
    kind = type(node).__name__
    if node.is_Symbol:
        extra = f":{node.dummy_index}" if hasattr(node, "dummy_index") else ""
        return f"{kind}:{node.name}{extra}:{sorted(node.assumptions0.items())!r}"
    if node.is_Float:
        return f"{kind}:{node._mpf_!r}"
    return f"{kind}:{node}"


def expression_fingerprint(*groups) -> str:
    """Hex digest identifying the content of SymPy expressions (in order).

    Parameters
    ----------
    *groups : iterables of sympy expressions
        E.g. the states, the inputs and the entries of ``f``; the grouping is part of
        the digest.
    """
    memo: dict = {}
    total = hashlib.sha256()
    for group in groups:
        total.update(b"|group|")
        for root in group:
            stack = [(root, False)]
            while stack:
                node, children_done = stack.pop()
                if node in memo:
                    continue
                args = node.args
                if not args:
                    memo[node] = hashlib.blake2b(
                        _atom_text(node).encode(), digest_size=20
                    ).digest()
                    continue
                if children_done:
                    h = hashlib.blake2b(type(node).__name__.encode(), digest_size=20)
                    h.update(len(args).to_bytes(4, "little"))
                    for a in args:
                        h.update(memo[a])
                    memo[node] = h.digest()
                    continue
                stack.append((node, True))
                stack.extend((a, False) for a in args if a not in memo)
            total.update(memo[root])
    return total.hexdigest()


_TRANSLATOR_FILES = ("translate.py", "functions.py")


@functools.lru_cache(maxsize=1)
def translator_fingerprint() -> str:
    """SHA-256 of the code that turns an expression into the cached functions
    (``translate.py``, ``functions.py``): a fix there makes every older entry stale."""
    here = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for name in _TRANSLATOR_FILES:
        h.update(name.encode() + b"\0" + (here / name).read_bytes())
    return h.hexdigest()


def cache_key(expression_text: str) -> str:
    """Hash of the expression text, the CasADi version, the translating code and the
    cache format."""
    h = hashlib.sha256()
    h.update(f"symform-numeric-cache/{FORMAT_VERSION}\n".encode())
    h.update(f"casadi/{ca.__version__}\n".encode())
    h.update(f"translator/{translator_fingerprint()}\n".encode())
    h.update(expression_text.encode())
    return h.hexdigest()


def source_key(fingerprint: str) -> str:
    """Hash of a source fingerprint, the CasADi version and the cache format."""
    return cache_key(f"source:{fingerprint}")


def _check_manifest(model: dict) -> None:
    """Raise ``ValueError`` unless ``model`` is a well-formed source manifest."""
    if not isinstance(model.get("name"), str):
        raise ValueError("name is not a string")
    key = model.get("key")
    if not (isinstance(key, str) and len(key) == 64 and all(c in "0123456789abcdef" for c in key)):
        raise ValueError("expression key is malformed")
    names = []
    for field in ("states", "inputs"):
        value = model.get(field)
        if not (isinstance(value, list) and all(isinstance(n, str) for n in value)):
            raise ValueError(f"{field} is not a list of names")
        names += value
    if len(set(names)) != len(names):
        raise ValueError("state and input names are not unique")
    bounds = model.get("input_bounds")
    if not isinstance(bounds, dict):
        raise ValueError("input_bounds is not a table")
    for name, pair in bounds.items():
        if name not in model["inputs"] or not (
            isinstance(pair, list) and len(pair) == 2
            and all(isinstance(b, (int, float)) for b in pair) and pair[0] <= pair[1]
        ):
            raise ValueError(f"input bound of {name!r} is malformed")
    speed = model.get("reference_speed")
    if speed is not None and not isinstance(speed, (int, float)):
        raise ValueError("reference_speed is not a number")


def _read_entry(path: Path, id_field: str, expected: str) -> dict:
    """A cache file's JSON, checked for format, CasADi version and identity.

    Raises ``ValueError`` (or a JSON/IO error) on any mismatch: callers treat every
    exception as "rebuild, never trust".
    """
    entry = json.loads(path.read_text(encoding="utf-8"))
    if entry.get("format") != FORMAT_VERSION:
        raise ValueError("format version differs")
    if entry.get("casadi") != ca.__version__:
        raise ValueError("CasADi version differs")
    if entry.get(id_field) != expected:
        raise ValueError(f"{id_field} differs")
    return entry


def _checksum(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


class FunctionCache:
    """A directory of serialized CasADi function sets, one file per key.

    Parameters
    ----------
    directory : path-like
        Where entries live; created on the first write.
    """

    def __init__(self, directory: str | os.PathLike) -> None:
        self.directory = Path(directory)
        #: Outcome of the last :meth:`load`: ``"hit"``, ``"miss"``, ``"invalid: <why>"``
        #: or ``"refused: <why>"`` (an untrusted directory, see :func:`cache_dir_problem`).
        self.last_status = "unused"
        #: Why the directory is not used at all, or ``None``.
        self.problem = cache_dir_problem(self.directory)

    def path(self, key: str) -> Path:
        return self.directory / f"{key}.json"

    def load(
        self, key: str, shapes: Mapping[str, tuple[list, list]]
    ) -> dict[str, ca.Function] | None:
        """The functions stored under ``key``, or ``None`` if absent, corrupt or stale.

        Parameters
        ----------
        key : str
            Entry key from :func:`cache_key`.
        shapes : mapping name -> (input shapes, output shapes)
            Every function expected, with the shapes it must have; an entry that lacks
            one or disagrees is not trusted.
        """
        if self.problem is not None:
            self.last_status = f"refused: {self.problem}"
            return None
        path = self.path(key)
        if not path.is_file():
            self.last_status = "miss"
            return None
        try:
            entry = _read_entry(path, "key", key)
            functions: dict[str, ca.Function] = {}
            for name, (in_shapes, out_shapes) in shapes.items():
                item = entry["functions"][name]
                text = item["data"]
                if _checksum(text) != item["sha256"]:
                    raise ValueError(f"checksum of {name} differs")
                fun = ca.Function.deserialize(text)
                got_in = [list(fun.size_in(i)) for i in range(fun.n_in())]
                got_out = [list(fun.size_out(i)) for i in range(fun.n_out())]
                if got_in != [list(s) for s in in_shapes] or got_out != [
                    list(s) for s in out_shapes
                ]:
                    raise ValueError(f"shapes of {name} differ")
                functions[name] = fun
        except Exception as exc:  # any defect means: rebuild, never trust
            self.last_status = f"invalid: {exc}"
            return None
        self.last_status = "hit"
        return functions

    def store(self, key: str, functions: Mapping[str, ca.Function]) -> Path | None:
        """Write ``functions`` under ``key`` atomically; returns the path (``None`` on failure).

        A cache that cannot be written (read-only directory, full disk) is not an
        error: the functions are simply rebuilt next time.
        """
        items = {}
        for name, fun in functions.items():
            text = fun.serialize()
            items[name] = {"data": text, "sha256": _checksum(text)}
        entry = {
            "format": FORMAT_VERSION,
            "casadi": ca.__version__,
            "key": key,
            "functions": items,
        }
        return self._write(self.path(key), entry)

    # ------------------------------------------------------ source manifests
    def source_path(self, fingerprint: str) -> Path:
        return self.directory / f"source-{source_key(fingerprint)}.json"

    def load_source(self, fingerprint: str) -> dict | None:
        """The manifest stored for ``fingerprint``, or ``None`` if absent, corrupt or stale.

        Returns
        -------
        dict or None
            ``name``, ``key`` (expression key of the functions), ``states``,
            ``inputs``, ``input_bounds`` (name -> [lo, hi]), ``reference_speed``.
        """
        if self.problem is not None:
            self.last_status = f"refused: {self.problem}"
            return None
        path = self.source_path(fingerprint)
        if not path.is_file():
            self.last_status = "miss"
            return None
        try:
            entry = _read_entry(path, "fingerprint", fingerprint)
            model = entry["model"]
            if _checksum(json.dumps(model, sort_keys=True)) != entry.get("sha256"):
                raise ValueError("checksum of the manifest differs")
            _check_manifest(model)
        except Exception as exc:  # any defect means: build from source, never trust
            self.last_status = f"invalid: {exc}"
            return None
        self.last_status = "hit"
        return model

    def store_source(self, fingerprint: str, model: Mapping) -> Path | None:
        """Write the manifest ``model`` for ``fingerprint`` atomically (``None`` on failure)."""
        model = json.loads(json.dumps(dict(model), sort_keys=True))
        entry = {
            "format": FORMAT_VERSION,
            "casadi": ca.__version__,
            "fingerprint": fingerprint,
            "model": model,
            "sha256": _checksum(json.dumps(model, sort_keys=True)),
        }
        return self._write(self.source_path(fingerprint), entry)

    def _write(self, target: Path, entry: dict) -> Path | None:
        self.problem = self.problem or ensure_cache_dir(self.directory)
        if self.problem is not None:
            return None
        try:
            fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".json", dir=self.directory)
            try:
                with os.fdopen(fd, "w", encoding="utf-8") as fh:
                    json.dump(entry, fh, sort_keys=True)
                os.replace(tmp, target)
            except BaseException:
                Path(tmp).unlink(missing_ok=True)
                raise
        except OSError:
            return None
        return target
