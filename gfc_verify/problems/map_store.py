"""Conic maps kept on disk between runs, so a run whose structures are cached imports no CVXPY.

Building a problem's CVXPY model and compiling it costs about 0.8 s of CPU
for ``import cvxpy`` alone, before the first step; what a solve by the
default method needs is only the compiled conic map
(:class:`~.compiled.ConicMap`).  This module stores each map under a key of
everything the problem's structure depends on, and a problem module
(:meth:`~.p2_leader.LeaderProblem._build`) whose key is stored builds
stand-in leaves (:mod:`.leaves`) and solves from the map; its CVXPY model is
built only when something asks for it (a claim's check, a diagnosis, an
evaluation through CVXPY's expressions).

The key (:func:`problem_key`) is a digest of: :data:`FORMAT_VERSION`; the
installed versions of CVXPY, Clarabel, NumPy and SciPy (read with
:mod:`importlib.metadata`, importing none of them); the Python version; for
every class of the problem's MRO, its module's source and the bytecode,
constants, names, defaults and closure values of every method and the value
of every plain class attribute (so a monkeypatched or factory-made method
changes it); the sources of the map's builder (:mod:`.compiled`,
:mod:`.compile_cache`, this module, :mod:`.leaves`) and the methods of
:class:`~.compiled.ConicMap` and :class:`~.leaves.LightLeaf`; and every instance
attribute set before the model is built (the construction: matrices, sizes,
weights, bounds, radii, drop set, normal rule), floats by their bits.  A
stored entry repeats its key and format, and the npz members carry CRCs:
a corrupt, truncated, stale or foreign file is discarded and rebuilt, never
used.  When the model is built after all, its CVXPY structure digest is
compared with the one stored: a mismatch (a change no key component saw)
deletes the entry and raises :class:`StaleMapError`; the run
(:func:`gfc_verify.pipeline.run_scenario`) then deletes every entry it read
and is repeated from CVXPY alone, instead of reporting numbers of another
problem.

The CVXPY model stays the single source of truth: a map is only ever
written from CVXPY's compilation, and ``tests/test_map_store.py`` rebuilds
every stored map of every problem class of every variant from CVXPY and
compares them array for array.

Where: ``$GFC_VERIFY_CACHE_DIR`` if set (an empty value disables the store),
else the user cache directory (``$XDG_CACHE_HOME/gfc-verify``, else
``~/.cache/gfc-verify``; ``~/Library/Caches/gfc-verify`` on macOS;
``%LOCALAPPDATA%\\gfc-verify`` on Windows), in ``maps/``.  Files are
written to a temporary name and renamed (atomic on POSIX and Windows), so
concurrent runs never read half a file.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from types import CodeType

import numpy as np

__all__ = ["FORMAT_VERSION", "ENV_DIR", "StaleMapError", "Entry", "cache_dir", "problem_key",
           "load", "save", "discard", "discard_loaded", "stats", "reset", "empty_store"]

#: Bumped whenever the stored arrays' layout or meaning changes.
FORMAT_VERSION = 1

#: Environment variable relocating the store (empty: no store).
ENV_DIR = "GFC_VERIFY_CACHE_DIR"

#: Distributions whose versions enter every key.
_VERSIONED = ("cvxpy", "clarabel", "numpy", "scipy")


class StaleMapError(RuntimeError):
    """A stored map's structure differs from the CVXPY model built for its key."""


@dataclass(frozen=True, kw_only=True)
class Entry:
    """One stored structure.

    Attributes
    ----------
    key : str
        :func:`problem_key`'s hex digest.
    conic_map : ConicMap
    param_names, variable_names : tuple of str
        The names of ``problem.parameters()`` / ``problem.variables()``, in
        the map's positions.
    labels : tuple of str
        The problem's constraint families, in order.
    structure_key : bytes
        :func:`~.compile_cache.structure_key` of the CVXPY problem.
    """

    key: str
    conic_map: object
    param_names: tuple[str, ...]
    variable_names: tuple[str, ...]
    labels: tuple[str, ...]
    structure_key: bytes


_LOADED: dict[str, Entry] = {}
_SOURCES: dict[str, bytes] = {}
_VERSIONS: list[bytes] = []
_STATS = {"hits": 0, "misses": 0, "rejected": 0, "writes": 0, "write_errors": 0,
          "delete_errors": 0}


def cache_dir() -> Path | None:
    """The directory of stored maps; None when ``$GFC_VERIFY_CACHE_DIR`` is set empty.

    Also None when no home directory is known (and no variable names one).
    """
    env = os.environ.get(ENV_DIR)
    if env is not None:
        return Path(env) / "maps" if env else None
    try:
        return _user_cache_dir() / "gfc-verify" / "maps"
    except RuntimeError:  # Path.home() with no HOME and no passwd entry
        return None


def _user_cache_dir() -> Path:
    if sys.platform == "win32":
        return Path(os.environ.get("LOCALAPPDATA") or Path.home() / "AppData" / "Local")
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Caches"
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    # the XDG specification: a relative path is invalid and ignored
    return Path(xdg) if os.path.isabs(xdg) else Path.home() / ".cache"


def _versions() -> bytes:
    if not _VERSIONS:
        from importlib.metadata import PackageNotFoundError, version

        parts = [repr(sys.version_info[:2])]
        for dist in _VERSIONED:
            try:
                parts.append(f"{dist}={version(dist)}")
            except PackageNotFoundError:
                parts.append(f"{dist}=none")
        _VERSIONS.append(";".join(parts).encode())
    return _VERSIONS[0]


def _source(module: str) -> bytes:
    found = _SOURCES.get(module)
    if found is None:
        path = getattr(sys.modules.get(module), "__file__", None)
        found = hashlib.blake2b(Path(path).read_bytes() if path else module.encode(),
                                digest_size=16).digest()
        _SOURCES[module] = found
    return found


def _const(h, value) -> None:
    if isinstance(value, CodeType):
        _code(h, value)
    elif isinstance(value, frozenset):  # its repr's order follows string hashing
        h.update(repr(sorted(map(repr, value))).encode())
    elif isinstance(value, tuple):
        h.update(b"(")
        for v in value:
            _const(h, v)
        h.update(b")")
    else:
        h.update(repr(value).encode())


def _code(h, code: CodeType) -> None:
    h.update(code.co_code)
    h.update(repr((code.co_names, code.co_varnames, code.co_freevars)).encode())
    for value in code.co_consts:
        _const(h, value)


def _freeze(h, value) -> bool:
    """Hash one construction value; False when it has no stable digest."""
    if isinstance(value, np.ndarray):
        if value.dtype == object:
            return False
        h.update(f"nd{value.dtype.str}{value.shape}".encode())
        h.update(np.ascontiguousarray(value).tobytes())
    elif isinstance(value, bool | np.bool_ | int | np.integer | str) or value is None:
        h.update(f"{type(value).__name__}:{value!r}".encode())
    elif isinstance(value, float | np.floating):
        h.update(f"f{float(value).hex()}".encode())
    elif isinstance(value, tuple | list):
        h.update(f"seq{len(value)}(".encode())
        if not all(_freeze(h, v) for v in value):
            return False
        h.update(b")")
    else:
        return False
    return True


def _function(h, func, seen: frozenset = frozenset()) -> bool:
    """Hash a function's bytecode, defaults and closure values; False if one has no digest.

    The closure matters for a method made by a factory (``make(2.0)`` and
    ``make(3.0)`` share their bytecode; only the cell's value differs).  A
    cell holding a function is hashed as that function; any other cell value
    must have a stable digest (:func:`_freeze`), else the class is not stored.
    """
    if id(func) in seen:  # a closure over itself (a recursive inner function)
        h.update(b"self")
        return True
    seen = seen | {id(func)}
    _code(h, func.__code__)
    if not _freeze(h, tuple(getattr(func, "__defaults__", None) or ())):
        return False
    kwdefaults = getattr(func, "__kwdefaults__", None) or {}
    if not _freeze(h, tuple(sorted(kwdefaults.items()))):
        return False
    for cell in getattr(func, "__closure__", None) or ():
        try:
            value = cell.cell_contents
        except ValueError:  # a cell not filled yet
            h.update(b"empty-cell")
            continue
        inner = getattr(value, "__func__", value)
        if getattr(inner, "__code__", None) is not None:
            if not _function(h, inner, seen):
                return False
        elif isinstance(value, type):
            h.update(f"class:{value.__module__}.{value.__qualname__}".encode())
        elif not _freeze(h, value):
            return False
    return True


def _class(h, klass) -> bool:
    """Hash the methods and plain attributes of ``klass``'s own namespace."""
    for name, attr in sorted(vars(klass).items()):
        func = getattr(attr, "__func__", attr)
        func = getattr(func, "fget", func)
        if getattr(func, "__code__", None) is not None:
            h.update(name.encode())
            if not _function(h, func):
                return False
        elif isinstance(attr, bool | int | float | str | tuple) or attr is None:
            h.update(name.encode())
            if not _freeze(h, attr):
                return False
    return True


#: The modules that turn a CVXPY problem into the stored map and back (their
#: sources enter every key: a map built by other builder code is never read).
_BUILDER_FILES = ("compiled.py", "compile_cache.py", "map_store.py", "leaves.py")


def _builder_sources() -> bytes:
    found = _SOURCES.get("builder")
    if found is None:
        h = hashlib.blake2b(digest_size=16)
        for name in _BUILDER_FILES:
            h.update(name.encode())
            h.update((Path(__file__).parent / name).read_bytes())
        found = _SOURCES["builder"] = h.digest()
    return found


def _builder_classes() -> tuple[type, ...]:
    """The classes whose methods build and read a stored map (a patched method changes keys)."""
    from gfc_verify.problems.compiled import ConicMap
    from gfc_verify.problems.leaves import LightLeaf

    return (ConicMap, LightLeaf)


def problem_key(problem) -> str | None:
    """The store's key for ``problem`` as constructed so far (see the module docstring).

    Parameters
    ----------
    problem : LeaderProblem or a subclass
        Called before its model is built: its instance attributes are its construction.

    Returns
    -------
    str or None
        A hex digest; None when the store is disabled or an attribute has no
        stable digest (such a problem is built with CVXPY every time).
    """
    if cache_dir() is None:
        return None
    h = hashlib.blake2b(digest_size=20)
    h.update(f"format{FORMAT_VERSION}".encode())
    h.update(_versions())
    h.update(_builder_sources())
    for klass in (*type(problem).__mro__[:-1], *_builder_classes()):
        h.update(f"{klass.__module__}.{klass.__qualname__}".encode())
        h.update(_source(klass.__module__))
        if not _class(h, klass):
            return None
    for name, value in sorted(vars(problem).items()):
        h.update(name.encode())
        if not _freeze(h, value):
            return None
    return h.hexdigest()


def _path(key: str) -> Path | None:
    root = cache_dir()
    return None if root is None else root / f"{key}.npz"


def _names(arrays, name: str) -> tuple[str, ...]:
    return tuple(str(s) for s in arrays[name])


def load(key: str) -> Entry | None:
    """The stored entry of ``key``, or None (absent, unreadable, corrupt or not this key's).

    A file that is there but fails any check is deleted (it is rebuilt on
    this run's compile).
    """
    from gfc_verify.problems.compiled import ConicMap

    found = _LOADED.get(key)
    if found is not None:
        _STATS["hits"] += 1
        return found
    path = _path(key)
    if path is None or not path.is_file():
        _STATS["misses"] += 1
        return None
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {name: npz[name] for name in npz.files}  # reads every member: CRCs
        if int(arrays["format"]) != FORMAT_VERSION or str(arrays["key"]) != key:
            raise ValueError("another format or key")
        conic_map = ConicMap.from_arrays(arrays)
        entry = Entry(key=key, conic_map=conic_map, param_names=_names(arrays, "param_names"),
                      variable_names=_names(arrays, "variable_names"),
                      labels=_names(arrays, "labels"),
                      structure_key=arrays["structure_key"].tobytes())
        if (len(entry.param_names) != len(conic_map.param_shapes)
                or len(entry.variable_names) != len(conic_map.variable_shapes)):
            raise ValueError("names and shapes disagree")
    except Exception:  # noqa: BLE001 - any failure to read means: not a usable entry
        _STATS["rejected"] += 1
        _STATS["misses"] += 1
        _unlink(path)
        return None
    _LOADED[key] = entry
    _STATS["hits"] += 1
    return entry


def save(key: str, conic_map, param_names, variable_names, labels, structure_key: bytes) -> None:
    """Store a map compiled by CVXPY under ``key`` (atomically; errors only counted).

    Names must be unique (they bind the stand-in leaves to the model's); a
    structure whose names repeat is not stored.
    """
    path = _path(key)
    if path is None or key in _LOADED or len(set(param_names)) != len(param_names) \
            or len(set(variable_names)) != len(variable_names):
        return
    arrays = conic_map.to_arrays()
    arrays.update(format=np.array(FORMAT_VERSION), key=np.array(key),
                  param_names=np.array(param_names, dtype=str),
                  variable_names=np.array(variable_names, dtype=str),
                  labels=np.array(labels, dtype=str),
                  structure_key=np.frombuffer(structure_key, dtype=np.uint8))
    tmp_name = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path.parent, prefix=".tmp-", suffix=".npz",
                                         delete=False) as tmp:
            tmp_name = tmp.name
            np.savez(tmp, **arrays)
            tmp.flush()
            os.fsync(tmp.fileno())
        os.chmod(tmp_name, 0o644)  # a temporary file is the owner's only; a cache is not
        os.replace(tmp_name, path)
    except OSError:
        _STATS["write_errors"] += 1
        if tmp_name is not None:
            Path(tmp_name).unlink(missing_ok=True)
        return
    _LOADED[key] = Entry(key=key, conic_map=conic_map, param_names=tuple(param_names),
                         variable_names=tuple(variable_names), labels=tuple(labels),
                         structure_key=structure_key)
    _STATS["writes"] += 1


def discard(key: str) -> None:
    """Forget and delete the entry of ``key`` (a stale one: see :class:`StaleMapError`)."""
    _LOADED.pop(key, None)
    path = _path(key)
    if path is not None:
        _unlink(path)


def _unlink(path: Path) -> None:
    """Delete a rejected entry; a store the user cannot write (a shared cache) is only counted.

    The entry is then never used in this process (it is not in ``_LOADED``
    and a rebuilt map is not written over it either).
    """
    try:
        path.unlink(missing_ok=True)
    except OSError:
        _STATS["delete_errors"] += 1


def discard_loaded() -> tuple[str, ...]:
    """Forget and delete every entry this process has read or written; their keys.

    After a :class:`StaleMapError` every map the run used is suspect (what the
    key missed for one structure it likely missed for the others).
    """
    keys = tuple(_LOADED)
    for key in keys:
        discard(key)
    return keys


def stats() -> dict[str, int]:
    """``hits``, ``misses``, ``rejected`` (discarded files), ``writes``, ``write_errors``,
    ``delete_errors`` (rejected files that could not be deleted)."""
    return dict(_STATS)


def reset() -> None:
    """Forget the entries loaded in this process and zero the counters (tests, benchmarks)."""
    _LOADED.clear()
    for k in _STATS:
        _STATS[k] = 0


@contextlib.contextmanager
def empty_store(enabled: bool = True):
    """Inside the block: a new, empty store in a temporary directory (none if not ``enabled``).

    For timings that must not depend on what earlier runs stored
    (``gfc-verify bench``); the previous store and the entries loaded before
    are back afterwards.
    """
    previous, loaded, counts = os.environ.get(ENV_DIR), dict(_LOADED), dict(_STATS)
    with tempfile.TemporaryDirectory() as tmp:
        os.environ[ENV_DIR] = tmp if enabled else ""
        reset()
        try:
            yield
        finally:
            if previous is None:
                os.environ.pop(ENV_DIR, None)
            else:
                os.environ[ENV_DIR] = previous
            _LOADED.clear()
            _LOADED.update(loaded)
            _STATS.update(counts)
