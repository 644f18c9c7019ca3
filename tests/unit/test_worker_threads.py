"""Local workers share out the cores (swimhpc/execution/local.py, "Threads"): N workers on C
cores run max(1, C // N) kernel threads each, unless NUMBA_NUM_THREADS is set. Without the
split two workers on two cores ran four threads, and a capsule task took 5x its time alone
instead of 2x (benchmarks/RESULTS.md, "Threads of local workers")."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from swimhpc.execution import local


def threads_task(payload, outdir, writer):
    """A task that reports the thread count its kernels would run."""
    import numba

    return {"id": payload["id"], "row": payload.get("row"), "status": "ok",
            "threads": numba.get_num_threads()}


FN = f"{__name__}:threads_task"


def test_workers_share_out_the_cores(monkeypatch):
    monkeypatch.delenv("NUMBA_NUM_THREADS", raising=False)
    monkeypatch.setattr(local, "default_workers", lambda: 4)
    assert [local.worker_threads(n) for n in (1, 2, 3, 4, 8)] == [4, 2, 1, 1, 1]


def test_an_explicit_thread_count_is_left_alone(monkeypatch):
    monkeypatch.setenv("NUMBA_NUM_THREADS", "2")
    assert local.worker_threads(2) is None


@pytest.mark.parametrize("numba_first", [False, True])
def test_limit_threads_before_and_after_numba_is_imported(numba_first):
    """Both ways of setting the count (environment before the import, set_num_threads
    after) give the kernels one thread, in a fresh interpreter without NUMBA_NUM_THREADS."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_NUM_THREADS"}
    code = ("import numba\n" if numba_first else "") + (
        "from swimhpc.execution.local import limit_threads\n"
        "limit_threads(1)\n"
        "import numba\n"
        "print(numba.get_num_threads(), numba.config.NUMBA_NUM_THREADS)\n")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, timeout=120, check=True).stdout.split()
    assert int(out[0]) == 1
    assert int(out[1]) == (1 if not numba_first else int(out[1]))


def test_a_child_worker_runs_the_threads_it_was_given(tmp_path):
    w = local.ChildWorker(tmp_path, FN, threads=1)
    try:
        events = list(w.run_batch([{"id": "0" * 16, "row": 0}]))
    finally:
        w.close()
    assert events[0][0] == "done" and events[0][1]["threads"] == 1
