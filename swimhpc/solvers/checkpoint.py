"""Checkpoints of long tasks: where they live, the atomic write, resume, and the drain protocol
between the runner (master, worker, the task's process) and a solver. No numba here. It
lives in the solve layer (``swimhpc.solvers``) so that a solver's runner may import it; the
execution layer (:mod:`swimhpc.execution.local`, ``worker``) configures it per process.

Where: ``<results folder>/checkpoints/<task id>.ckpt``
(:func:`swimhpc.storage.store.checkpoint_path`; the executor passes the path), one file per
task that has one (only tasks of a solver that checkpoints, and only while they are
unfinished: the file is removed once the task's result is stored, and a later run removes
those of finished tasks). The content is a NumPy ``.npz`` archive. Written
atomically: a temporary file in the same folder, fsync, rename over the old one, fsync of the
folder; a kill at any moment leaves the previous checkpoint or the new one, never a mixture.
Read with ``allow_pickle=False`` (a checkpoint is data). The file holds the solver's named
arrays and ``__meta__`` (JSON): format, task id, the hash of the task's resolved scene, the
solver, the code that wrote it (:func:`swimhpc.codeversion.code_hash`: a state belongs to the
code that computed it, docs/beads.md "Segments and checkpoints"), the step reached, the time
and host it was written; a checkpoint whose task, scene, solver, code or format does not
match, or that cannot be read, is moved to ``checkpoints/rejected/`` and the task starts from
the beginning.

The protocol a solver runner implements (beads: ``swimhpc/beads/run.py``; see
docs/campaigns.md "Checkpoints")::

    ckpt = checkpoint.current(scene.hash)  # None outside a campaign: run straight through
    snap = ckpt.load(SOLVER) if ckpt else None
    if snap is not None:                   # resume: every array of the state, and the step
        restore(snap.arrays); n0 = snap.step
    for each period boundary n (a step count, increasing):
        ... run the steps up to n ...
        if ckpt is not None:
            ckpt.boundary(n, lambda: {name: array, ...}, SOLVER, total=n_steps)

``boundary`` returns at once unless a drain was requested (then it saves the state and raises
:class:`Suspended`, which the worker reports as "suspended": not a result, not a failure; the
next run resumes from the file) or ``checkpoint_every`` seconds passed since the last save
(then it saves and returns). ``snapshot`` must return every array the continuation needs
(positions, velocities, history accumulators or windows, populations, the samples recorded so
far): the continued run must give what the uninterrupted one gives. A solver that cannot stop
at a boundary simply never calls ``boundary``; its tasks then finish when drained, and are
started near the end of a walltime only if predicted to fit (``SolverSpec.checkpoint``).

The drain request reaches the task's process through :func:`configure` (the pool's and the
MPI worker rank's child gets a shared flag that its parent sets; an in-process run uses the
run's stop flag).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import socket
import sys
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator

#: what a worker reports for a task it did not finish: ``suspended`` (drained, its state is
#: in its checkpoint) or ``unstarted`` (drained before it started); neither is a result
SUSPENDED, UNSTARTED = "suspended", "unstarted"
REJECTED = "rejected"
SUFFIX = ".ckpt"
FORMAT = 1
META = "__meta__"


class Suspended(BaseException):
    """Raised by :meth:`Checkpointer.boundary` when a drained task has saved its state.

    A ``BaseException``: it passes through the ``except Exception`` with which
    :func:`swimhpc.simulate` turns a solver's errors into a failed result."""

    def __init__(self, step: int, path: Path):
        super().__init__(f"checkpointed at step {step} in {path}")
        self.step, self.path = step, path


@dataclass(frozen=True)
class Snapshot:
    step: int
    arrays: dict[str, Any]
    meta: dict[str, Any]


# --- the drain request and the periodic interval, per process -----------------------------

_DRAIN: Callable[[], bool] = lambda: False  # noqa: E731
_EVERY: float | None = None
_CURRENT: "Checkpointer | None" = None


def configure(drain: Callable[[], bool] | None = None, every_s: float | None = None) -> None:
    """Set, for this process, how a drain request is seen and how often to checkpoint."""
    global _DRAIN, _EVERY
    _DRAIN = drain or (lambda: False)
    _EVERY = every_s


def drain_requested() -> bool:
    return bool(_DRAIN())


def current(scene: str | None = None) -> "Checkpointer | None":
    """The checkpointer of the task this process is running (None outside a campaign).

    With ``scene`` (the hash of the scene the caller is about to run): None unless that is
    the task's own scene, so that a run of another scene inside a task (a solver's helper
    run, e.g. at U = 0) never saves into, or resumes from, the task's checkpoint."""
    if scene is not None and _CURRENT is not None and _CURRENT.scene != scene:
        return None
    return _CURRENT


@contextlib.contextmanager
def task(path: Callable[[], Path] | Path, tid: str, scene_key: Callable[[], str]
         ) -> Iterator["Checkpointer"]:
    """Make a task's checkpointer (its file at ``path()``) :func:`current` while it runs;
    ``path()`` and ``scene_key()`` (the hash of its resolved scene) are computed only if the
    task loads or saves a checkpoint: a task of a solver that never checkpoints (the
    closed-form two-drag model, microseconds of physics) pays nothing for it."""
    global _CURRENT
    ckpt = Checkpointer(path, tid, scene_key, _EVERY)
    old, _CURRENT = _CURRENT, ckpt
    try:
        yield ckpt
    finally:
        _CURRENT = old


class Checkpointer:
    """Saving and loading the checkpoint of one task."""

    def __init__(self, path: Callable[[], Path] | Path, tid: str,
                 scene_key: Callable[[], str] | str, every_s: float | None = None):
        self.tid, self.every_s = tid, every_s
        self._path, self._scene = path, scene_key
        #: whether the task looked for its checkpoint or saved one (:meth:`load`,
        #: :meth:`save`): only then can it have a file to discard (one left by an earlier
        #: attempt whose task now fails before looking is removed by a later run's clean-up
        #: of finished tasks)
        self.consulted = False
        self.last_save = time.monotonic()
        self.saves = 0
        self.resumed_from: int | None = None

    @property
    def path(self) -> Path:
        if callable(self._path):
            self._path = Path(self._path())
        return self._path

    @property
    def scene(self) -> str:
        if callable(self._scene):
            self._scene = self._scene()
        return self._scene

    # reading -------------------------------------------------------------------------------
    def load(self, solver: str) -> Snapshot | None:
        """The last checkpoint of this task, or None (none, or rejected: see the module)."""
        import numpy as np

        self.consulted = True
        if not self.path.is_file():
            return None
        try:
            with np.load(self.path, allow_pickle=False) as data:
                meta = json.loads(bytes(data[META]).decode())
                arrays = {k: data[k] for k in data.files if k != META}
        except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError) as exc:
            self.reject(f"unreadable ({type(exc).__name__}: {exc})")
            return None
        want = {"format": FORMAT, "task": self.tid, "scene": self.scene, "solver": solver,
                "code": code()}
        bad = {k: meta.get(k) for k, v in want.items() if meta.get(k) != v}
        if bad or not isinstance(meta.get("step"), int):
            self.reject(f"does not belong to this task (found {bad or meta.get('step')!r})")
            return None
        self.resumed_from = meta["step"]
        return Snapshot(meta["step"], arrays, meta)

    def resume(self, solver: str, fresh: Callable[[], Any], total: int) -> Any:
        """``fresh()`` (a new run with ``restore(arrays, step)``), continued from this task's
        last checkpoint when it has one whose step lies inside (0, total) and whose arrays the
        run accepts; otherwise the checkpoint is moved aside and a new ``fresh()`` returned."""
        run = fresh()
        snap = self.load(solver)
        if snap is None:
            return run
        try:
            if not 0 < snap.step < total:
                raise ValueError(f"step {snap.step} is not inside the run's (0, {total})")
            run.restore(snap.arrays, snap.step)
        except ValueError as exc:  # not this run's buffers: start over (kept for inspection)
            self.reject(f"does not fit this run ({exc})")
            run = fresh()
        return run

    def reject(self, reason: str) -> None:
        """Move an unusable checkpoint aside (kept for inspection); the task starts over."""
        self.resumed_from = None
        dst = self.path.parent / REJECTED / f"{self.path.stem}.{int(time.time() * 1e6)}{SUFFIX}"
        try:
            dst.parent.mkdir(parents=True, exist_ok=True)
            os.replace(self.path, dst)
        except OSError:
            pass
        print(f"swimhpc: checkpoint of task {self.tid} {reason}: moved to {dst}; the task "
              "starts from the beginning", file=sys.stderr, flush=True)

    # writing -------------------------------------------------------------------------------
    def boundary(self, step: int, snapshot: Callable[[], dict[str, Any]],
                 solver: str, total: int | None = None) -> None:
        """Called by a solver at every period boundary (see the module docstring)."""
        if drain_requested():
            self.save(step, snapshot(), solver, total)
            raise Suspended(step, self.path)
        if self.every_s is not None and time.monotonic() - self.last_save >= self.every_s:
            self.save(step, snapshot(), solver, total)

    def save(self, step: int, arrays: dict[str, Any], solver: str,
             total: int | None = None) -> Path:
        """Write the checkpoint atomically (see the module docstring)."""
        import numpy as np

        self.consulted = True
        meta = {"format": FORMAT, "task": self.tid, "scene": self.scene, "solver": solver,
                "code": code(), "step": int(step), "total": None if total is None else int(total),
                "written": time.time(), "host": socket.gethostname()}
        if META in arrays:
            raise ValueError(f"a checkpoint array may not be called {META}")
        buf = io.BytesIO()
        np.savez(buf, **{META: np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)},
                 **{k: np.ascontiguousarray(v) for k, v in arrays.items()})
        write_atomic_bytes(self.path, buf.getvalue())
        self.last_save = time.monotonic()
        self.saves += 1
        return self.path

    def discard(self) -> None:
        """The task's result is recorded: its checkpoint is of no more use."""
        if not self.consulted:
            return
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()


def code() -> str:
    """The code a checkpoint belongs to (the package source this process imported)."""
    from swimhpc import codeversion

    return codeversion.code_hash()


def write_atomic_bytes(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}.{os.getpid()}.{time.monotonic_ns()}.tmp"
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise
    fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def listing(folder: Path) -> list[str]:
    """The task ids that have a checkpoint in ``folder``."""
    try:
        return sorted(e.name[:-len(SUFFIX)] for e in os.scandir(folder)
                      if e.name.endswith(SUFFIX) and not e.name.startswith(".") and e.is_file())
    except FileNotFoundError:
        return []


def remove(folder: Path, tids) -> None:
    """Remove the checkpoints of ``tids`` (their tasks' results are stored)."""
    for tid in tids:
        with contextlib.suppress(FileNotFoundError):
            (Path(folder) / f"{tid}{SUFFIX}").unlink()


def sweep(folder: Path, older_than_s: float = 3600.0) -> None:
    """Remove temporary files older than ``older_than_s`` (a write cut by a kill; younger
    ones may be another job's, writing now)."""
    now = time.time()
    try:
        entries = list(os.scandir(folder))
    except FileNotFoundError:
        return
    for entry in entries:
        if entry.name.startswith(".") and entry.name.endswith(".tmp"):
            with contextlib.suppress(OSError):
                if now - entry.stat().st_mtime > older_than_s:
                    os.unlink(entry.path)
