"""The embedded default: run tasks in this process, or in a pool of local worker processes.

Each worker process (:class:`ChildWorker`) runs batches of tasks sent over a pipe and reports
every task as it finishes, so when the process dies the master knows the one task that was
running (retried once, then recorded ``failed``) and gives the unstarted rest back to the
queue. Children ignore stop signals and die with their parent (``PR_SET_PDEATHSIG``): a
killed campaign leaves no orphan still writing results.
"""

from __future__ import annotations

import ctypes
import importlib
import multiprocessing as mp
import os
import signal
from multiprocessing.connection import wait
from pathlib import Path
from typing import Any, Callable

from swimhpc.execution.control import Progress, StopFlag, ignore_stop_signals
from swimhpc.execution.schedule import Scheduler
from swimhpc.storage import ledger

DEFAULT_FN = "swimhpc.execution.worker:run_task"


def resolve(fn: str) -> Callable:
    module, _, name = fn.partition(":")
    return getattr(importlib.import_module(module), name)


def _die_with_parent() -> None:
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except OSError:  # not Linux: orphans finish their task and exit on EOF
        pass


def _child_main(conn, outdir: str, fn: str) -> None:
    _die_with_parent()
    ignore_stop_signals()
    run = resolve(fn)
    writer = ledger.IndexWriter(Path(outdir))
    try:
        while True:
            try:
                batch = conn.recv()
            except EOFError:
                break
            if batch is None:
                break
            for payload in batch:
                conn.send(run(payload, Path(outdir), writer))
            conn.send(None)  # end of batch
    finally:
        writer.close()


class ChildWorker:
    """One worker process and the tasks it holds."""

    def __init__(self, outdir: Path, fn: str = DEFAULT_FN):
        self.outdir, self.fn = outdir, fn
        self._ctx = mp.get_context("fork")
        self.start()

    def start(self) -> None:
        self.conn, child = self._ctx.Pipe()
        self.proc = self._ctx.Process(target=_child_main, args=(child, str(self.outdir),
                                                                self.fn), daemon=True)
        self.proc.start()
        child.close()
        self.held: list[dict[str, Any]] = []
        self.busy = False

    def send(self, batch: list[dict[str, Any]]) -> None:
        self.held.extend(batch)
        self.busy = True
        self.conn.send(batch)

    def died(self) -> tuple[dict[str, Any] | None, list[dict[str, Any]], str]:
        """After the process died: (the task it was running, the unstarted ones, why)."""
        self.proc.join(5)
        code = self.proc.exitcode
        why = (f"worker process killed by {signal.Signals(-code).name}" if code and code < 0
               else f"worker process exited with status {code}")
        held, self.held = self.held, []
        return (held[0] if held else None), held[1:], why

    def run_batch(self, batch: list[dict[str, Any]]):
        """Synchronous use (one MPI worker rank): yields ("done", summary) for every
        finished task, then ("died", culprit, unstarted, why) if the process died."""
        self.send(batch)
        while self.held:
            try:
                msg = self.conn.recv()
            except (EOFError, ConnectionResetError):
                culprit, rest, why = self.died()
                self.start()
                yield ("died", culprit, rest, why)
                return
            if msg is None:
                continue
            self.held.pop(0)
            yield ("done", msg)
        self.conn.recv()  # the end-of-batch marker
        self.busy = False

    def close(self) -> None:
        try:
            self.conn.send(None)
        except (BrokenPipeError, OSError):
            pass
        self.proc.join(10)
        if self.proc.is_alive():
            self.proc.kill()


def handle_death(sched: Scheduler, culprit, rest, why: str, outdir: Path,
                 writer: ledger.IndexWriter, progress: Progress) -> None:
    """Shared by the pool and the MPI master: retry once, then record ``failed``."""
    from swimhpc.execution.worker import record_failure

    for payload in rest:
        sched.give_back(payload, died=False)
    if culprit is None:
        return
    if not sched.give_back(culprit, died=True):
        summary = record_failure(outdir, writer, culprit,
                                 f"{why} while running this task, twice; not retried again")
        sched.finish(summary, in_flight=False)
        progress.update(summary["status"])


def record_blocked(sched: Scheduler, outdir: Path, writer: ledger.IndexWriter,
                   progress: Progress) -> None:
    from swimhpc.execution.worker import record_failure

    for payload, why in sched.pop_blocked():
        summary = record_failure(outdir, writer, payload, why)
        sched.finish(summary, in_flight=False)
        progress.update(summary["status"])


def run_inprocess(sched: Scheduler, outdir: Path, stop: StopFlag, progress: Progress,
                  fn: str = DEFAULT_FN) -> None:
    """No isolation (``--workers 0``): for debugging and profiling."""
    run = resolve(fn)
    writer = ledger.IndexWriter(outdir)
    try:
        while not stop.stopped:
            record_blocked(sched, outdir, writer, progress)
            batch = sched.take(1)
            if not batch:
                break
            summary = run(batch[0], outdir, writer)
            sched.finish(summary)
            progress.update(summary["status"])
    finally:
        writer.close()


def run_pool(sched: Scheduler, outdir: Path, workers: int, stop: StopFlag,
             progress: Progress, fn: str = DEFAULT_FN) -> None:
    writer = ledger.IndexWriter(outdir)
    pool = [ChildWorker(outdir, fn) for _ in range(workers)]
    try:
        while True:
            record_blocked(sched, outdir, writer, progress)
            if not stop.stopped:
                for w in pool:
                    if not w.busy:
                        if not w.proc.is_alive():  # died between batches: a fresh one
                            w.proc.join()
                            w.start()
                        batch = sched.take(sched.guided(workers, cap=8))
                        if batch:
                            w.send(batch)
            busy = [w for w in pool if w.busy]
            if not busy:
                if stop.stopped or sched.finished or not sched.ready:
                    break
                continue
            ready = wait([w.conn for w in busy] + [w.proc.sentinel for w in busy], timeout=1.0)
            for w in busy:
                if w.conn in ready or not w.proc.is_alive():
                    _collect(w, sched, progress)
                if not w.proc.is_alive() and w.busy:
                    culprit, rest, why = w.died()
                    handle_death(sched, culprit, rest, why, outdir, writer, progress)
                    w.start()
            progress.maybe_print()
    finally:
        for w in pool:
            w.close()
        writer.close()


def _collect(w: ChildWorker, sched: Scheduler, progress: Progress) -> None:
    """Take every message a child has sent (also those sent just before it died)."""
    try:
        while w.conn.poll():
            msg = w.conn.recv()
            if msg is None:  # end of batch
                w.busy = bool(w.held)
                continue
            w.held.pop(0)
            sched.finish(msg)
            progress.update(msg["status"])
    except (EOFError, ConnectionResetError, OSError):
        pass


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover
        return max(1, os.cpu_count() or 1)
