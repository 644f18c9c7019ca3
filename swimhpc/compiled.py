"""The one way swimhpc compiles kernels: :func:`njit`, numba's ``njit(cache=True)`` with a safe
disk cache. Import it (``from swimhpc.compiled import njit``) in every module that holds
kernels; never from the package's ``__init__``, the CLI or a command that computes nothing.

The disk cache (docs/beads.md, "How kernels are compiled and cached"):

* **Folder.** ``$NUMBA_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/swimhpc/numba`` (default
  ``~/.cache/swimhpc/numba``), and in it one subfolder per code version,
  ``swimhpc-<compiled_hash>`` (:func:`swimhpc.codeversion.compiled_hash`: the modules that
  can change compiled code). Numba's cache index checks only the source file of the cached
  function, not the modules whose functions and constants it compiled in; with the code hash
  in the folder name an edit of any of them gives a new folder, so stale machine code cannot
  be loaded. Old folders are never read again and can be deleted at any time.
* **One process, one code.** The hash is that of the files as this process imported swimhpc
  (:mod:`swimhpc.codeversion` takes the snapshot). If the source changed on disk since then,
  importing a kernel module now would combine new code with old modules already in memory:
  :class:`~swimhpc.errors.CodeChangedError` says so instead (checked as each kernel module is
  imported; start a new process).
* **Unusable folder** (read-only home, a folder that cannot be created or written): one
  :class:`~swimhpc.errors.KernelCacheWarning`, and the kernels are compiled in memory in this
  process only (``cache=False``). Numba would otherwise fall back silently to other places
  (``__pycache__`` next to the source, where no code hash separates versions).
* **Concurrent processes.** Numba writes each file atomically, but a function's index and
  its data files are separate files: two processes saving different signatures of one
  function at once can leave an index that names the other's data file (numba issues #4807,
  #10128). Every load and save of a cached kernel therefore holds a lock on
  ``<folder>/.lock`` (``fcntl.flock``: shared to load, exclusive to save). Where the file
  system has no locks, one warning, and numba's own atomic writes are all there is.

Compile options are passed through: ``@njit``, ``@njit(inline="always")``,
``@njit(fastmath={"reassoc", "contract"})``; one is swimhpc's own, ``@njit(borrowing=True)``:

* **Borrowing kernels.** A kernel that only *borrows* arrays -- it never allocates one,
  returns one or keeps one beyond the call; its caller owns them -- is compiled without
  numba's reference counting (numba's ``_nrt=False``; the functions it calls inherit it). By
  default numba increfs every array of every tuple argument on entry to a function and
  decrefs it on exit (atomic operations; its pruning pass removes them only from functions
  whose arguments are bare arrays, not the named tuples of arrays the bead kernels take): 25
  arrays in and out of each call of the graded history's sums, about a quarter of the graded
  step's time (docs/beads.md, "How kernels are compiled and cached", item 3). A borrowing
  kernel that allocates after all fails to compile ("NRT required but not enabled");
  tests/unit/test_compiled_borrowing.py checks that the compiled code of a borrowing kernel
  has no reference counting left.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import threading
import warnings
from pathlib import Path

import numba

from swimhpc import codeversion
from swimhpc.errors import CodeChangedError, KernelCacheWarning

#: environment variables of the cache folder (numba's own, then XDG)
CACHE_ENV = "NUMBA_CACHE_DIR"


def base_folder() -> Path:
    """The cache folder before the code-version subfolder (see the module docstring)."""
    value = os.environ.get(CACHE_ENV, "").strip()
    if value:
        return Path(value).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME", "").strip()
    return (Path(xdg) if xdg else Path.home() / ".cache") / "swimhpc" / "numba"


def _check_unchanged() -> None:
    changed = codeversion.changed_since_start()
    if changed:
        shown = ", ".join(changed[:5]) + (" ..." if len(changed) > 5 else "")
        raise CodeChangedError(
            f"the swimhpc source changed on disk since this process imported it ({shown}); "
            "loading the compiled kernels now would combine new and old code in one process. "
            "Start a new process.")


def _usable(folder: Path) -> str | None:
    """None if the folder can be created and written, else the reason."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()
    except OSError as exc:
        return f"{type(exc).__name__}: {exc.strerror or exc}"
    return None


def choose_folder(base: Path) -> Path | None:
    """The code-version folder under ``base``, or None (with one KernelCacheWarning) if it
    cannot be created or written."""
    folder = base / f"swimhpc-{codeversion.compiled_hash()}"
    why = _usable(folder)
    if why is None:
        return folder
    warnings.warn(f"numba disk cache off: cannot use {folder} ({why}); every process compiles "
                  f"its kernels (seconds per effect structure). Set {CACHE_ENV} to a writable "
                  "folder.", KernelCacheWarning, stacklevel=3)
    return None


_check_unchanged()
#: the cache folder of this code version, or None (kernels compiled in memory only)
FOLDER: Path | None = choose_folder(base_folder())

_held = threading.local()
_checked: set[str] = set()
_lock_warned = False


@contextlib.contextmanager
def _locked(exclusive: bool):
    """Hold ``<FOLDER>/.lock`` (not re-entrant across this process's own nested calls: the
    outermost one locks)."""
    global _lock_warned
    if getattr(_held, "depth", 0):
        _held.depth += 1
        try:
            yield
        finally:
            _held.depth -= 1
        return
    import fcntl

    fd = None
    try:
        fd = os.open(FOLDER / ".lock", os.O_RDWR | os.O_CREAT, 0o666)
        fcntl.flock(fd, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
    except OSError as exc:
        if not _lock_warned:
            _lock_warned = True
            warnings.warn(f"no file lock in {FOLDER} ({exc}); concurrent processes rely on "
                          "numba's atomic writes only", KernelCacheWarning, stacklevel=4)
    _held.depth = 1
    try:
        yield
    finally:
        _held.depth = 0
        if fd is not None:
            os.close(fd)   # releases the lock


def _guard(cache) -> None:
    """Wrap a dispatcher's cache so that loads and saves hold the folder lock."""
    load, save = cache.load_overload, cache.save_overload

    def load_overload(sig, target_context):
        with _locked(exclusive=False):
            return load(sig, target_context)

    def save_overload(sig, data):
        with _locked(exclusive=True):
            return save(sig, data)

    cache.load_overload, cache.save_overload = load_overload, save_overload


def njit(fn=None, *, borrowing: bool = False, **options):
    """``numba.njit(cache=True, **options)`` into :data:`FOLDER` (``cache=False`` if there is
    none). Use as ``@njit`` or ``@njit(inline="always")``; ``borrowing=True``: no reference
    counting (module docstring, "Borrowing kernels")."""
    if "cache" in options or "_nrt" in options:
        raise TypeError("swimhpc.compiled.njit sets cache and _nrt itself")
    if borrowing:
        options["_nrt"] = False

    def decorate(func):
        if func.__module__ not in _checked:      # once per kernel module, as it is imported
            _check_unchanged()
            _checked.add(func.__module__)
        if FOLDER is None:
            return numba.njit(cache=False, **options)(func)
        # numba's locator reads config.CACHE_DIR when the dispatcher is made: point it at the
        # code-version folder for this decoration only, so other numba users are unaffected
        saved = numba.config.CACHE_DIR
        numba.config.CACHE_DIR = str(FOLDER)
        try:
            dispatcher = numba.njit(cache=True, **options)(func)
        finally:
            numba.config.CACHE_DIR = saved
        _guard(dispatcher._cache)
        return dispatcher

    return decorate(fn) if fn is not None else decorate
