"""The solver-independent checkpoint layer (swimhpc/solvers/checkpoint.py): the atomic
file, rejection of a checkpoint that is not this task's, the drain protocol between the
pool, its worker processes and a task that checkpoints at its "period boundaries", and
resume (the continued tasks give what uninterrupted ones give, bit for bit: the toy task's
state is its whole state)."""

from __future__ import annotations

import math
import os
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from swimhpc.execution.control import Progress, StopFlag, TaskPolicy
from swimhpc.execution.local import run_inprocess, run_pool
from swimhpc.execution.schedule import Scheduler
from swimhpc.solvers import checkpoint
from swimhpc.storage import store
from _campaign_fixtures import toy_plan

PERIODS = 40
PERIOD_ENV = "SWIMHPC_TEST_TOY_PERIOD_S"  # seconds each toy period sleeps


def stepping_task(payload, outdir, writer):
    """A toy solver: PERIODS "periods" of a chaotic map (any lost or repeated step changes
    the result), each taking $SWIMHPC_TEST_TOY_PERIOD_S seconds; implements the protocol."""
    seed = 0.1 + 0.2 * (payload["coords"]["seconds"] - 1.0)
    period_s = float(os.environ.get(PERIOD_ENV, "0"))
    (Path(outdir) / f"started-{payload['id']}").touch()  # for the tests that wait on it
    path = store.checkpoint_path(outdir, payload["id"])
    with checkpoint.task(path, payload["id"], lambda: f"toy-{seed}") as ckpt:
        snap = ckpt.load("toy")
        if snap is None:
            x, hist, n0 = np.array([seed]), np.zeros(PERIODS), 0
        else:
            x, hist, n0 = snap.arrays["x"].copy(), snap.arrays["hist"].copy(), snap.step
        for n in range(n0, PERIODS):
            time.sleep(period_s)
            x = 3.9 * x * (1.0 - x)  # the logistic map: chaotic
            hist[n] = x[0]
            ckpt.boundary(n + 1, lambda: {"x": x, "hist": hist}, "toy", total=PERIODS)
        ckpt.discard()
        return {"id": payload["id"], "row": payload.get("row"), "status": "ok",
                "v_n": float(hist.sum()), "runtime": 0.0, "resumed_from": ckpt.resumed_from}


FN = f"{__name__}:stepping_task"


def ckpt_folder(outdir: Path) -> Path:
    return store.checkpoint_path(outdir, "x").parent


def run_toy(tmp_path, workers, drain_after=None, policy=None, skip=()):
    plan = toy_plan(tmp_path)
    rows = [r for r in range(len(plan)) if plan.hex(r) not in skip]
    sched = Scheduler(plan, rows, {}, poison_limit=(policy or TaskPolicy()).poison_limit)
    stop = StopFlag()
    progress = Progress(len(rows), quiet=True)
    done = {}
    finish = sched.finish

    def keep(summary, in_flight=True):  # the summaries the toy returns
        done[summary["id"]] = summary
        finish(summary, in_flight)

    sched.finish = keep
    if drain_after is not None:
        threading.Timer(drain_after, stop.set, args=("test drain",)).start()
    if workers:
        run_pool(sched, tmp_path, workers, stop, progress, fn=FN, policy=policy)
    else:
        run_inprocess(sched, tmp_path, stop, progress, fn=FN, policy=policy)
    return done, progress


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    done, _ = run_toy(tmp_path_factory.mktemp("straight"), workers=1)
    assert len(done) == 4
    return {tid: s["v_n"] for tid, s in done.items()}


@pytest.mark.parametrize("workers", [2, 0])
def test_drain_checkpoints_running_tasks_and_the_next_run_resumes(tmp_path, uninterrupted,
                                                                  workers, monkeypatch):
    # 2 s per task with worker processes (the pool sees the stop flag within 0.25 s), 0.8 s
    # in this process (the running task sees it at once)
    monkeypatch.setenv(PERIOD_ENV, "0.05" if workers else "0.02")
    done, progress = run_toy(tmp_path, workers, drain_after=0.5 if workers else 0.3)
    suspended = checkpoint.listing(ckpt_folder(tmp_path))
    assert progress.suspended == len(suspended) == (workers or 1), suspended
    assert not done  # nothing finished: the running ones suspended, the rest unstarted
    assert not list(ckpt_folder(tmp_path).glob(".*.tmp"))
    # the next run: the suspended ones resume from their step, all finish, same numbers
    done, progress = run_toy(tmp_path, workers)
    assert progress.suspended == 0 and len(done) == 4
    assert {tid: s["v_n"] for tid, s in done.items()} == uninterrupted
    resumed = {tid for tid, s in done.items() if s["resumed_from"]}
    assert resumed == set(suspended)
    assert all(0 < done[t]["resumed_from"] < PERIODS for t in resumed)
    assert not checkpoint.listing(ckpt_folder(tmp_path))  # discarded once done


def test_periodic_checkpoints_survive_a_kill(tmp_path, uninterrupted, monkeypatch):
    """--checkpoint-every: a task killed hard (its process killed by the task timeout here,
    twice: 2 s of work, 1 s per attempt) resumes from its last periodic checkpoint each time,
    and still gives the same number."""
    monkeypatch.setenv(PERIOD_ENV, "0.05")
    plan = toy_plan(tmp_path)
    pol = TaskPolicy(task_timeout=1.0, checkpoint_every=0.2, poison_limit=5)
    done, _ = run_toy(tmp_path, 1, policy=pol, skip={plan.hex(r) for r in range(1, 4)})
    (summary,) = done.values()
    assert summary["resumed_from"] and summary["resumed_from"] > 0
    assert summary["v_n"] == uninterrupted[summary["id"]]
    res = store.read(tmp_path)  # the two kills are strikes in the store
    assert res.attempts()[int(summary["id"], 16)] >= 1


def test_save_load_is_atomic_and_rejects_what_is_not_this_tasks(tmp_path):
    path = store.checkpoint_path(tmp_path, "a" * 16)
    ck = checkpoint.Checkpointer(path, "a" * 16, "scene-1")
    assert ck.load("toy") is None
    arrays = {"pos": np.arange(12.0).reshape(4, 3), "n": np.array([3], dtype=np.int64)}
    ck.save(7, arrays, "toy", total=10)
    assert [p.name for p in path.parent.iterdir()] == [path.name]  # no temporary left
    snap = checkpoint.Checkpointer(path, "a" * 16, "scene-1").load("toy")
    assert snap.step == 7 and snap.meta["total"] == 10
    for k, v in arrays.items():
        np.testing.assert_array_equal(snap.arrays[k], v)
        assert snap.arrays[k].dtype == v.dtype
    # another scene (v_s changed), another solver: rejected, moved aside, start over
    for other in (checkpoint.Checkpointer(path, "a" * 16, "scene-2"),):
        assert other.load("toy") is None
    assert not path.exists()
    assert len(list((path.parent / checkpoint.REJECTED).iterdir())) == 1
    ck.save(7, arrays, "toy")
    assert checkpoint.Checkpointer(path, "a" * 16, "scene-1").load("beads") is None
    # garbage and a truncated file: rejected, never an exception
    for data in (b"garbage", None):
        ck.save(7, arrays, "toy")
        if data is None:
            data = path.read_bytes()[:100]
        path.write_bytes(data)
        assert checkpoint.Checkpointer(path, "a" * 16, "scene-1").load("toy") is None
        assert not path.exists()
    assert len(list((path.parent / checkpoint.REJECTED).iterdir())) == 4


def test_boundary_saves_only_when_asked(tmp_path):
    path = store.checkpoint_path(tmp_path, "b" * 16)
    calls = []

    def snap():
        calls.append(1)
        return {"x": np.zeros(2)}

    checkpoint.configure()  # no drain, no interval: boundaries cost nothing
    ck = checkpoint.Checkpointer(path, "b" * 16, "s")
    for n in range(100):
        ck.boundary(n, snap, "toy")
    assert not calls and not path.exists()
    flag = {"drain": False}
    checkpoint.configure(drain=lambda: flag["drain"])
    try:
        ck.boundary(1, snap, "toy")
        flag["drain"] = True
        with pytest.raises(checkpoint.Suspended) as exc:
            ck.boundary(2, snap, "toy")
        assert exc.value.step == 2 and calls == [1] and path.exists()
        assert not isinstance(exc.value, Exception)  # passes through simulate's except
    finally:
        checkpoint.configure()
    assert math.isfinite(ck.last_save)
