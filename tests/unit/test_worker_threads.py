"""Local workers share out the cores (swimhpc/execution/local.py, "Threads"): each batch runs
the cores shared among the workers that will run at once, unless NUMBA_NUM_THREADS is set.
Without it two workers on two cores ran four threads, and a lone task (a sedimentation
stage) would run one thread while the other core idles (benchmarks/worker_threads.py)."""

from __future__ import annotations

import os
import subprocess
import sys

import numba  # loaded here, so the forked children apply the thread counts at once

from swimhpc.execution import local
from _campaign_fixtures import toy_plan


def threads_task(payload, outdir, writer):
    """A task that reports the thread count its kernels would run."""
    return {"id": payload["id"], "row": payload.get("row"), "status": "ok",
            "threads": numba.get_num_threads()}


FN = f"{__name__}:threads_task"


def test_the_cores_are_shared_among_the_workers_that_run_at_once():
    # 4 cores, 2 workers: both busy (or one busy and a task ready for the idle one): 2 each
    assert local.batch_threads(4, busy=1, idle=0, ready=9) == 2
    assert local.batch_threads(4, busy=0, idle=1, ready=3) == 2
    # the last task, the other worker idle with nothing to do: all 4 cores
    assert local.batch_threads(4, busy=0, idle=1, ready=0) == 4
    # 4 workers on 2 cores: never below one; 3 workers, 2 running: 2 // 2
    assert local.batch_threads(2, busy=3, idle=0, ready=5) == 1
    assert local.batch_threads(2, busy=1, idle=1, ready=0) == 1


def test_an_explicit_thread_count_is_left_alone(monkeypatch):
    monkeypatch.setenv("NUMBA_NUM_THREADS", "2")
    assert not local.shares_cores()
    monkeypatch.delenv("NUMBA_NUM_THREADS")
    assert local.shares_cores()


def _child_threads(tmp_path, threads):
    w = local.ChildWorker(tmp_path, FN)
    try:
        w.send([{"id": "0" * 16, "row": 0}], threads)
        done, end = w.conn.recv()
    finally:
        w.close()
    return done[0]["threads"]


def test_a_child_runs_the_threads_its_batch_names(tmp_path):
    assert _child_threads(tmp_path, 1) == 1
    assert _child_threads(tmp_path, None) == numba.config.NUMBA_NUM_THREADS


def test_limit_threads_in_a_fresh_interpreter():
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_NUM_THREADS"}
    code = ("from swimhpc.execution.local import limit_threads\n"
            "limit_threads(1)\n"
            "import numba\n"
            "print(numba.get_num_threads())\n")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, timeout=120, check=True).stdout.split()
    assert int(out[0]) == 1


def sleeping_task(payload, outdir, writer):
    """Holds its worker for a moment and reports its kernel threads."""
    import time

    time.sleep(0.3)
    return threads_task(payload, outdir, writer)


def _pool_threads(tmp_path, n_tasks, workers):
    """Thread counts of the tasks of a toy campaign run by ``run_pool``."""
    from swimhpc.execution.control import Progress, StopFlag
    from swimhpc.execution.schedule import Scheduler

    plan = toy_plan(tmp_path, range(1, n_tasks + 1))
    sched = Scheduler(plan, list(range(len(plan))), {}, poison_limit=2)
    got, finish = [], sched.finish

    def keep(summary, in_flight=True):
        got.append(summary["threads"])
        finish(summary, in_flight)

    sched.finish = keep
    local.run_pool(sched, tmp_path, workers, StopFlag(), Progress(len(plan), quiet=True),
                   fn=f"{__name__}:sleeping_task")
    return got


def test_the_pool_gives_a_lone_task_every_core_and_shares_them_otherwise(tmp_path,
                                                                          monkeypatch):
    monkeypatch.delenv("NUMBA_NUM_THREADS", raising=False)
    cores = local.default_workers()
    assert _pool_threads(tmp_path / "one", 1, 2) == [cores]
    shared = _pool_threads(tmp_path / "four", 4, 2)
    assert len(shared) == 4 and min(shared) == max(1, cores // 2)


def test_a_batch_sent_to_a_child_that_just_died_is_held_not_raised(tmp_path):
    """The race of a crashing task (seen in a CI run of test_failures_stay_local): the pool
    prefetches a batch to a child that died a moment before. The send must not raise
    BrokenPipeError out of the pool: the batch is held, the worker marked broken, and
    died() returns the held tasks for the death handling to give back."""
    w = local.ChildWorker(tmp_path, FN)
    try:
        w.proc.kill()
        w.proc.join(5)
        first, second = {"id": "1" * 16, "row": 1}, {"id": "2" * 16, "row": 2}
        w.send([first], 1)
        w.send([second], 1)
        assert w.broken and w.busy
        culprit, rest, why, stored = w.died()
        assert culprit == first and rest == [second] and "SIGKILL" in why and not stored
        w.start()
        assert not w.broken
    finally:
        w.close()
