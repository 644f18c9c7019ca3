"""The embedded default: run tasks in this process, or in a pool of local worker processes.

Each worker process (:class:`ChildWorker`) runs batches of tasks sent over a pipe, writes
each result to its own shard and then reports the task (the acknowledgement; the reports of
short tasks travel together, :data:`ACK_EVERY_S`). When the process dies, a result the child
wrote but had not reported yet is read back from its shard and counts as done (never run
twice); the first task of the batch without a result is the one that was running (a
*strike*: recorded in the store as an attempt without a result, counted across runs; retried
until the poison limit, then recorded ``failed``), and the unstarted rest goes back to the
queue. A task that runs longer than ``--task-timeout`` has its process killed (a strike as
well). Children ignore stop signals and die with their parent (``PR_SET_PDEATHSIG``): a
killed campaign leaves no orphan still writing results. On a drain the parent raises the
child's shared drain flag: a task of a solver that checkpoints saves its state at its next
period boundary and stops (:mod:`swimhpc.solvers.checkpoint`), the rest of the batch comes
back unstarted.

Threads: the compiled kernels (numba ``parallel=True``) use every core by default, so N local
workers on C cores would run N x C threads. Unless ``NUMBA_NUM_THREADS`` is set (the user's
choice, and what the Slurm templates set from ``--cpus-per-task``), each batch goes out with
a thread count, the cores shared among the workers that will run at once
(:func:`batch_threads`): ``C // N`` while every worker has work, more for the last tasks of a
stage or a stage of fewer tasks than workers (a campaign's sedimentation stage), when the
others idle.
"""

from __future__ import annotations

import ctypes
import importlib
import multiprocessing as mp
import os
import signal
import sys
import time
from multiprocessing.connection import wait
from pathlib import Path
from typing import Any, Callable

from swimhpc.execution.control import Progress, StopFlag, TaskPolicy, ignore_stop_signals
from swimhpc.execution.schedule import Scheduler
from swimhpc.execution.strikes import poison_diagnostic
from swimhpc.solvers import checkpoint
from swimhpc.solvers.checkpoint import SUSPENDED, UNSTARTED
from swimhpc.storage import shard as sh
from swimhpc.storage import store

DEFAULT_FN = "swimhpc.execution.worker:run_task"
#: batches in flight per local worker: the next one is queued while one runs, when what the
#: worker holds is predicted to take less than PREFETCH_S (a drain then waits that long at
#: most for queued work; long tasks travel one at a time)
PREFETCH, PREFETCH_S = 2, 0.05
#: a worker reports the tasks it finished together, at most this long after the first of them
#: (and at the end of each batch): one message and one wake-up of the master per batch of
#: short tasks instead of one per task (with 2 workers on 2 cores the master's share of the
#: CPU is taken from the workers); ``--task-timeout`` is kept to within this much
ACK_EVERY_S = 0.02
#: a worker makes its shard durable against a node crash at the end of a batch at most this
#: often (fdatasync costs about a millisecond)
SYNC_EVERY_S = 0.1


def resolve(fn: str) -> Callable:
    module, _, name = fn.partition(":")
    return getattr(importlib.import_module(module), name)


def preload(fn: str) -> None:
    """Import, in the parent, what the children's tasks import, so that a child (forked, and
    forked again after every death) starts warm: its first task is not slowed down by
    imports, which would otherwise count against ``--task-timeout``."""
    resolve(fn)
    if fn == DEFAULT_FN:
        for name in ("swimhpc.api", "swimhpc.campaign.plan", "swimhpc.storage.provenance"):
            importlib.import_module(name)


def run_one(run: Callable, payload: dict[str, Any], outdir: Path, writer) -> dict[str, Any]:
    """Run one task with the task function ``run``; a task that checkpointed and stopped on a
    drain (:class:`~swimhpc.solvers.checkpoint.Suspended`) is reported ``suspended``."""
    try:
        return run(payload, outdir, writer)
    except checkpoint.Suspended as sus:
        return {"id": payload["id"], "row": payload.get("row"), "status": SUSPENDED,
                "step": sus.step}


def _die_with_parent() -> None:
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except OSError:  # not Linux: orphans finish their task and exit on EOF
        pass


def shares_cores() -> bool:
    """Whether local workers share out the cores: not when ``NUMBA_NUM_THREADS`` is set."""
    return not os.environ.get("NUMBA_NUM_THREADS")


def batch_threads(cores: int, busy: int, idle: int, ready: int) -> int:
    """Threads for a batch sent now to one worker: the cores shared among the workers that
    will run at once -- the ``busy`` others, this one, and as many of the ``idle`` others as
    there are ``ready`` tasks left for them; at least one."""
    return max(1, cores // (busy + 1 + min(idle, ready)))


def limit_threads(threads: int | None) -> None:
    """Make this process's compiled kernels run ``threads`` threads (None: leave them),
    bounded by the count numba started with (all the cores unless NUMBA_NUM_THREADS). A
    child applies it when its tasks are the solvers' (they import numba anyway) or numba is
    loaded already: a task function that never computes is not made to import numba."""
    if threads is None:
        return
    # numba by name: this sets a run-time count and compiles nothing, so this module is not
    # one whose edits change compiled code (swimhpc.codeversion.compiled_modules looks for
    # import statements of the compilers)
    numba = importlib.import_module("numba")
    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))


def _child_main(conn, outdir: str, fn: str, shard_name: str, drain,
                every_s: float | None) -> None:
    _die_with_parent()
    ignore_stop_signals()
    checkpoint.configure(drain=lambda: bool(drain.value), every_s=every_s)
    run = resolve(fn)
    writer = LazyWriter(Path(outdir), "worker", shard_name)
    synced = time.monotonic()
    try:
        while True:
            try:
                batch = conn.recv()
            except EOFError:
                break
            if batch is None:
                break
            if isinstance(batch, tuple):  # (batch, threads): see "Threads" above
                batch, threads = batch
                if fn == DEFAULT_FN or "numba" in sys.modules:  # a solver imports it anyway
                    limit_threads(threads)
            done: list[dict[str, Any]] = []
            first = time.monotonic()
            last = len(batch) - 1
            for k, payload in enumerate(batch):
                if drain.value:  # drained: the rest of the batch goes back unstarted
                    done.append({"id": payload["id"], "row": payload.get("row"),
                                 "status": UNSTARTED})
                else:
                    done.append(run_one(run, payload, Path(outdir), writer))
                now = time.monotonic()
                if k < last and now - first >= ACK_EVERY_S:  # the last go with the end
                    conn.send((done, False))
                    done, first = [], now
            if time.monotonic() - synced > SYNC_EVERY_S:
                writer.sync()
                synced = time.monotonic()
            conn.send((done, True))  # the last reports and the end of the batch
    finally:
        writer.close()


class LazyWriter:
    """A shard writer that creates its shard at the first append (a worker that never
    finishes a task leaves no file)."""

    def __init__(self, outdir: Path, role: str, name: str | None = None):
        self.outdir, self.role, self.name = outdir, role, name or sh.new_name()
        self._w: sh.ShardWriter | None = None

    @property
    def path(self) -> Path:
        return Path(self.outdir) / sh.SHARDS / f"{self.name}.rec"

    def append(self, result: sh.Result) -> int:
        if self._w is None:
            self._w = sh.ShardWriter(self.outdir, store.writer_header({"role": self.role}),
                                     self.name)
        return self._w.append(result)

    def sync(self) -> None:
        if self._w is not None:
            self._w.sync()

    def close(self) -> None:
        if self._w is not None:
            self._w.close()


class ChildWorker:
    """One worker process and the tasks it holds."""

    def __init__(self, outdir: Path, fn: str = DEFAULT_FN, policy: TaskPolicy | None = None):
        self.outdir, self.fn = outdir, fn
        self.policy = policy or TaskPolicy()
        self._ctx = mp.get_context("fork")
        preload(fn)
        self.start()

    def start(self) -> None:
        self.conn, child = self._ctx.Pipe()
        self.shard_name = sh.new_name()
        self.acked = 0  # the shard's size after the last result the child reported
        self.drain = self._ctx.RawValue("b", 0)  # set by request_drain, read by the child
        self.proc = self._ctx.Process(target=_child_main, args=(
            child, str(self.outdir), self.fn, self.shard_name, self.drain,
            self.policy.checkpoint_every), daemon=True)
        self.proc.start()
        child.close()
        self.held: list[dict[str, Any]] = []
        self.batches = 0  # sent, and their end not yet seen
        self.task_started = time.monotonic()  # of the task it runs (the first one held)
        self.killed_for, self.killed_task = "", None  # --task-timeout
        self.last_suspended = 0
        self.broken = False  # a send found the child gone (see send)

    @property
    def busy(self) -> bool:
        return self.batches > 0

    def send(self, batch: list[dict[str, Any]], threads: int | None = None) -> None:
        """Queue a batch; ``threads``: the kernel threads its tasks run (None: leave them).
        A child that died since the last look (a task's crash) has closed its end: the
        batch is held all the same, ``broken`` is set, and the pool's death handling (the
        process is not alive and holds tasks) gives the unstarted ones back."""
        if not self.held:
            self.task_started = time.monotonic()
        self.held.extend(batch)
        self.batches += 1
        try:
            self.conn.send(batch if threads is None else (batch, threads))
        except OSError:                    # BrokenPipeError, ConnectionResetError
            self.broken = True

    def acknowledged(self, summary: dict[str, Any]) -> dict[str, Any]:
        """A task's report arrived (the next one starts now); returns its payload."""
        self.task_started = time.monotonic()
        self.acked = max(self.acked, summary.get("shard_end") or 0)
        return self.held.pop(0)

    def request_drain(self) -> None:
        """Ask the running task to checkpoint and stop, and the rest not to start."""
        self.drain.value = 1

    def overdue(self, now: float) -> bool:
        timeout = self.policy.task_timeout
        return bool(timeout and self.held and now - self.task_started > timeout)

    def kill_overdue(self) -> None:
        """``--task-timeout``: kill the process; :meth:`died` then names the reason."""
        self.killed_for = (f"timed out after {self.policy.task_timeout:g} s "
                           "(--task-timeout): worker process killed")
        stored = self.stored_since_ack(self.held)  # finished, not reported yet
        running = [p for p in self.held if p["id"] not in stored]
        self.killed_task = running[0]["id"] if running else None
        self.proc.kill()
        self.proc.join(5)

    @property
    def death_kind(self) -> str:
        """How the last death is recorded in the store: ``timeout`` or ``crashed``."""
        return "timeout" if self.killed_for else "crashed"

    def died(self) -> tuple[dict[str, Any] | None, list[dict[str, Any]], str,
                            list[dict[str, Any]]]:
        """After the process died: (the task it was running, the unstarted ones, why, the
        summaries of tasks it stored but did not report)."""
        self.proc.join(5)
        code = self.proc.exitcode
        why = self.killed_for or (
            f"worker process killed by {signal.Signals(-code).name}" if code and code < 0
            else f"worker process exited with status {code}")
        held, self.held = self.held, []
        self.batches = 0
        stored = self.stored_since_ack(held)
        held = [p for p in held if p["id"] not in stored]
        if self.killed_for and (not held or held[0]["id"] != self.killed_task):
            return None, held, why, list(stored.values())  # it finished just before the kill
        return (held[0] if held else None), held[1:], why, list(stored.values())

    def stored_since_ack(self, held: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
        """Results of ``held`` tasks in the child's shard after the last acknowledged one."""
        path = Path(self.outdir) / sh.SHARDS / f"{self.shard_name}.rec"
        try:
            data = sh.read_shard(path, self.acked)
        except FileNotFoundError:
            return {}
        want = {int(p["id"], 16): p for p in held}
        out = {}
        for rec in data.records[data.records["status"] < sh.FINAL]:
            p = want.get(int(rec["id"]))
            if p is not None:
                out[p["id"]] = {"id": p["id"], "row": p.get("row"),
                                "status": sh.STATUSES[rec["status"]],
                                "v_n": float(rec["scalars"][0]), "runtime": float(rec["runtime"])}
        return out

    def run_batch(self, batch: list[dict[str, Any]], drain_check=None):
        """Synchronous use (one MPI worker rank): yields ("done", summary) for every finished
        task, ("returned", payload) for one suspended or not started after a drain, then
        ("died", culprit, unstarted, why, kind) if the process died (or was killed for its
        timeout). ``drain_check()`` is polled while a task runs: when true, the child is
        asked to drain."""
        self.send(batch)
        end = False
        while not end:
            try:
                if not self._wait_message(drain_check):
                    self.kill_overdue()  # what it sent before is still read below, then EOF
                done, end = self.conn.recv()
            except (EOFError, ConnectionResetError, OSError):
                kind = self.death_kind
                culprit, rest, why, stored = self.died()
                self.start()
                for summary in stored:
                    yield ("done", summary)
                yield ("died", culprit, rest, why, kind)
                return
            for msg in done:
                payload = self.acknowledged(msg)
                self.last_suspended = int(msg["status"] == SUSPENDED)
                yield ("returned", payload) if msg["status"] in (SUSPENDED, UNSTARTED) else \
                    ("done", msg)
        self.batches = 0

    def _wait_message(self, drain_check) -> bool:
        """Wait until the child has something to read (a message, or EOF when it died);
        False when the running task is overdue. Polls ``drain_check`` meanwhile."""
        while True:
            now = time.monotonic()
            if self.overdue(now):
                return False
            wait_s = 0.2
            if self.policy.task_timeout:
                wait_s = min(wait_s, self.task_started + self.policy.task_timeout - now)
            if self.conn.poll(max(wait_s, 0.0)):
                return True
            if drain_check is not None and not self.drain.value and drain_check():
                self.request_drain()

    def close(self) -> None:
        try:
            self.conn.send(None)
        except (BrokenPipeError, OSError):
            pass
        self.proc.join(10)
        if self.proc.is_alive():
            self.proc.kill()


def handle_death(sched: Scheduler, culprit, rest, why: str, outdir: Path,
                 writer, progress: Progress, kind: str = "crashed") -> None:
    """Shared by the pool and the MPI master: a strike for the task that was running (an
    attempt record in the store, ``kind`` ``crashed`` or ``timeout``, synced before the task
    is retried), the unstarted rest back to the queue; at the poison limit the task is
    recorded ``failed``."""
    from swimhpc.execution.worker import record_attempt, record_failure

    for payload in rest:
        sched.give_back(payload, died=False)
    if culprit is None:
        return
    record_attempt(writer, culprit, kind, why)
    writer.sync()
    strikes = sched.attempts.get(culprit["id"], 0) + 1
    if not sched.give_back(culprit, died=True, strikes=strikes):
        summary = record_failure(outdir, writer, culprit,
                                 poison_diagnostic(strikes, why, sched.poison_limit))
        sched.finish(summary, in_flight=False)
        progress.update(summary["status"])


def give_back_or_finish(sched: Scheduler, payload: dict[str, Any] | None,
                        summary: dict[str, Any], progress: Progress) -> None:
    """A task's report: a result (finished), or suspended / unstarted after a drain (back
    to the queue; the next run resumes it from its checkpoint)."""
    if summary["status"] in (SUSPENDED, UNSTARTED):
        sched.give_back(payload if payload is not None else dict(summary), died=False)
        if summary["status"] == SUSPENDED:
            progress.suspended += 1
        return
    sched.finish(summary)
    progress.update(summary["status"])


def record_blocked(sched: Scheduler, outdir: Path, writer, progress: Progress) -> None:
    from swimhpc.execution.worker import record_failure

    for payload, why in sched.pop_blocked():
        summary = record_failure(outdir, writer, payload, why)
        sched.finish(summary, in_flight=False)
        progress.update(summary["status"])


def run_inprocess(sched: Scheduler, outdir: Path, stop: StopFlag, progress: Progress,
                  fn: str = DEFAULT_FN, policy: TaskPolicy | None = None) -> None:
    """No isolation (``--workers 0``): for debugging and profiling. A drain is seen by the
    running task through the stop flag (so a checkpointing solver suspends)."""
    policy = policy or TaskPolicy()
    checkpoint.configure(drain=lambda: stop.stopped, every_s=policy.checkpoint_every)
    run = resolve(fn)
    writer = LazyWriter(outdir, "master")
    try:
        while not stop.stopped:
            record_blocked(sched, outdir, writer, progress)
            batch = sched.take(1)
            if not batch:
                break
            give_back_or_finish(sched, batch[0], run_one(run, batch[0], outdir, writer),
                                progress)
        record_blocked(sched, outdir, writer, progress)
    finally:
        checkpoint.configure()
        writer.close()


def run_pool(sched: Scheduler, outdir: Path, workers: int, stop: StopFlag,
             progress: Progress, fn: str = DEFAULT_FN, policy: TaskPolicy | None = None
             ) -> None:
    policy = policy or TaskPolicy()
    writer = LazyWriter(outdir, "master")
    pool = [ChildWorker(outdir, fn, policy) for _ in range(workers)]
    cores = default_workers() if shares_cores() else 0
    try:
        while True:
            record_blocked(sched, outdir, writer, progress)
            if not stop.stopped:
                for w in pool:
                    if not w.busy and not w.proc.is_alive():  # died between batches
                        w.proc.join()
                        w.start()
                    while not w.broken and w.batches < PREFETCH and (not w.batches or sum(
                            sched.cost(p) for p in w.held) < PREFETCH_S):
                        batch = sched.take(sched.guided(workers, cap=64))
                        if not batch:
                            break
                        threads = None
                        if cores:
                            busy = sum(x.busy for x in pool if x is not w)
                            threads = batch_threads(cores, busy, workers - 1 - busy,
                                                    sched.ready)
                        w.send(batch, threads)
            else:
                for w in pool:
                    if w.busy and not w.drain.value:
                        w.request_drain()
            busy = [w for w in pool if w.busy]
            if not busy:
                if stop.stopped or sched.finished or not sched.ready:
                    break
                continue
            wait_s = 0.25  # how soon a stop signal reaches the running tasks
            if policy.task_timeout:
                now = time.monotonic()
                wait_s = min([wait_s] + [max(0.0, w.task_started + policy.task_timeout - now)
                                         for w in busy])
            ready = wait([w.conn for w in busy] + [w.proc.sentinel for w in busy],
                         timeout=wait_s)
            now = time.monotonic()
            for w in busy:
                if w.conn in ready or not w.proc.is_alive():
                    _collect(w, sched, progress)
                if w.proc.is_alive() and w.overdue(now):
                    w.kill_overdue()
                if not w.proc.is_alive() and w.busy:
                    _collect(w, sched, progress)  # what it sent before it died
                    kind = w.death_kind
                    culprit, rest, why, stored = w.died()
                    for summary in stored:
                        sched.finish(summary)
                        progress.update(summary["status"])
                    handle_death(sched, culprit, rest, why, outdir, writer, progress, kind)
                    w.start()
            progress.maybe_print()
        record_blocked(sched, outdir, writer, progress)
    finally:
        for w in pool:
            w.close()
        writer.close()


def _collect(w: ChildWorker, sched: Scheduler, progress: Progress) -> None:
    """Take every message a child has sent (also those sent just before it died)."""
    try:
        while w.conn.poll():
            done, end = w.conn.recv()
            for msg in done:
                give_back_or_finish(sched, w.acknowledged(msg), msg, progress)
            w.batches -= end
    except (EOFError, ConnectionResetError, OSError):
        pass


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover
        return max(1, os.cpu_count() or 1)
