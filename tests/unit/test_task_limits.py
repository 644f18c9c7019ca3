"""Per-task time limit (``--task-timeout``), the poison-task limit counted across runs (the
strikes: attempt records in the store), and the walltime rule (a task predicted to outlast
the walltime left starts only if its solver can checkpoint)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time

import numpy as np
import pytest
from _campaign_fixtures import SWIMHPC, cli, write_campaign

from swimhpc.campaign.plan import build_plan
from swimhpc.campaign.spec import load_campaign
from swimhpc.execution.control import TaskPolicy
from swimhpc.execution.faults import ENV
from swimhpc.execution.session import run_campaign
from swimhpc.storage import store

# 2 shaking tasks of 21 hang; a timeout of 3 s leaves room for a loaded machine
HANG = [{"stage": "shaking", "where": {"zeta2": 6.0, "U": u}, "fault": "sleep:60"}
        for u in (0.5, 20.0)]
TIMEOUT = 3.0


def _run(campaign, **kw):
    kw.setdefault("quiet", True)
    return run_campaign(load_campaign(campaign), **kw)


def hung_ids(campaign) -> set[str]:
    plan = build_plan(load_campaign(campaign))
    return {t.id for t in plan.stage("shaking")
            if dict(t.coords)["zeta2"] == 6.0 and dict(t.coords)["U"] in (0.5, 20.0)}


def diagnostics(outdir, ids) -> dict[str, tuple[str, str, float]]:
    """{task id: (status, diagnostic, runtime)} of the stored results of ``ids``."""
    res = store.read(outdir)
    idx = res.lookup(np.array([int(t, 16) for t in ids], dtype=np.uint64))
    assert (idx >= 0).all()
    return {tid: (str(st), meta.get("diagnostic", ""), float(res.cols["runtime"][i]))
            for tid, st, meta, i in zip(ids, res.status_of(idx), res.meta(idx), idx.tolist())}


def strikes(outdir) -> dict[str, int]:
    return {f"{i:016x}": n for i, n in store.read(outdir).attempts().items()}


def seed_strikes(outdir, tid: str, n: int, why: str) -> None:
    """Attempt records as an earlier run's master writes them."""
    from swimhpc.execution.local import LazyWriter
    from swimhpc.execution.worker import record_attempt

    writer = LazyWriter(outdir, "master")
    for k in range(n):
        record_attempt(writer, {"id": tid, "stage": "shaking", "attempt": k + 1}, "crashed",
                       why)
    writer.close()


def test_task_timeout_kills_and_the_poison_limit_fails_the_task(tmp_path, monkeypatch):
    """Tasks that hang (60 s) with --task-timeout 3: each attempt is killed after ~3 s, the
    second strike fails the task with that diagnostic; every other task is done; the whole run
    takes seconds, not minutes."""
    campaign = write_campaign(tmp_path)
    monkeypatch.setenv(ENV, json.dumps(HANG))
    start = time.monotonic()
    rep = _run(campaign, workers=2, policy=TaskPolicy(task_timeout=TIMEOUT))
    elapsed = time.monotonic() - start
    assert rep.counts == {"ok": 19, "failed": 2, "unstable": 0}, rep.line()
    assert elapsed < 40, elapsed  # 2 tasks x 2 attempts x 3 s on 2 workers, plus the rest
    hung = hung_ids(campaign)
    for status, diag, _ in diagnostics(tmp_path / "out", hung).values():
        assert status == "failed"
        assert "timed out after 3 s (--task-timeout)" in diag and "2 time(s)" in diag, diag
    assert strikes(tmp_path / "out") == {tid: 2 for tid in hung}  # tried twice, not again
    assert _run(campaign, workers=2).ran == 0  # failed is a result


def test_strikes_are_counted_across_runs(tmp_path):
    """The master is SIGKILLed right after the first strike of a hanging task (as a job that
    hits its walltime would be): the next run, with the same limit 2, gives that task one
    more attempt only, and fails it saying it was the second time."""
    campaign = write_campaign(tmp_path)
    one = {"stage": "shaking", "where": {"zeta2": 6.0, "U": 0.5}, "fault": "sleep:60"}
    env = dict(os.environ, **{ENV: json.dumps([one])})
    proc = subprocess.Popen(SWIMHPC + ["run", str(campaign), "--workers", "2", "--quiet",
                                       "--task-timeout", "3"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)
    end = time.monotonic() + 60
    while time.monotonic() < end and proc.poll() is None:
        if (tmp_path / "out").is_dir() and strikes(tmp_path / "out"):
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the master and its workers, at once
    proc.wait(timeout=30)
    (tid, n), = strikes(tmp_path / "out").items()
    assert n == 1
    r = cli("run", str(campaign), "--workers", "2", "--task-timeout", "3", env={
        ENV: json.dumps([one])})
    assert r.returncode == 0, r.stderr
    (status, diag, _), = diagnostics(tmp_path / "out", [tid]).values()
    assert status == "failed" and "2 time(s) in all, across runs" in diag, diag
    assert "timed out after 3 s" in diag
    # the retry run 1 may have started when it was killed is no strike (the job died, not
    # the task); run 2 gave it one more attempt, and that was the second strike
    assert strikes(tmp_path / "out") == {tid: 2}


def test_a_poisoned_task_is_not_dispatched_and_retry_failed_clears_it(tmp_path):
    """Strikes an earlier run recorded (written here into the store directly) at the limit:
    the task is recorded failed without running (runtime 0, the diagnostic of the last
    strike); ``--retry-failed`` runs it again and its earlier strikes no longer count (the
    fault is gone: it is ok)."""
    campaign = write_campaign(tmp_path)
    victim = sorted(hung_ids(campaign))[0]
    seed_strikes(tmp_path / "out", victim, 2, "worker process killed by SIGSEGV")
    rep = _run(campaign, workers=2, policy=TaskPolicy(poison_limit=3))
    assert rep.counts["failed"] == 0  # below a limit of 3: it ran (and is fine)
    other = sorted(hung_ids(campaign))[1]
    campaign2 = write_campaign(tmp_path / "b")
    seed_strikes(tmp_path / "b" / "out", other, 2, "worker process killed by SIGSEGV")
    rep = _run(campaign2, workers=2)  # the default limit, 2
    assert rep.ran == 21 and rep.counts["failed"] == 1, rep.line()
    (status, diag, runtime), = diagnostics(tmp_path / "b" / "out", [other]).values()
    assert status == "failed" and runtime == 0.0  # recorded by the master, never run
    assert "killed by SIGSEGV" in diag and "2 time(s)" in diag, diag
    rep = _run(campaign2, workers=2, retry_failed=True)
    assert rep.ran == 1 and rep.counts["ok"] == 1, rep.line()
    (status, _, runtime), = diagnostics(tmp_path / "b" / "out", [other]).values()
    assert status == "ok" and runtime > 0


def test_walltime_left_holds_back_tasks_that_cannot_checkpoint(tmp_path):
    """The two-drag solver cannot checkpoint: with a walltime left shorter than every
    prediction no task starts (the 3 sedimentation tasks are held back, so their 18
    dependents never become ready), and the run says why; with enough time all run."""
    campaign = write_campaign(tmp_path)
    rep = _run(campaign, workers=1, policy=TaskPolicy(walltime_left=1e-6))
    assert rep.ran == 0 and rep.held_back == 3, rep
    assert "3 not started: predicted to outlast the walltime left" in rep.line()
    assert not len(store.read(tmp_path / "out").done_ids)
    rep = _run(campaign, workers=1, policy=TaskPolicy(walltime_left=3600.0))
    assert rep.ran == 21 and rep.held_back == 0


@pytest.mark.parametrize("args, field", [
    (["--workers", "0", "--task-timeout", "5"], "--task-timeout"),
    (["--task-timeout", "0"], "--task-timeout"),
    (["--task-timeout", "nan"], "--task-timeout"),
    (["--poison-limit", "0"], "--poison-limit"),
    (["--checkpoint-every", "-1"], "--checkpoint-every"),
    (["--walltime-left", "inf"], "--walltime-left")])
def test_bad_limits_exit_2(tmp_path, args, field):
    campaign = write_campaign(tmp_path)
    r = cli("run", str(campaign), *args)
    assert r.returncode == 2 and field in r.stderr, r.stderr
    assert not (tmp_path / "out").exists()


def hang_or_store(payload, outdir, writer):
    """A toy task: stores its result at once, or hangs when ``coords["hang"]``."""
    from swimhpc.execution.worker import record

    if payload["coords"].get("hang"):
        time.sleep(60)
    return record(writer, payload, "ok", {"v_n": 1.0}, 0.0)


@pytest.mark.parametrize("ack_every", [0.0, 30.0])
def test_the_timeout_strikes_the_running_task_when_reports_travel_together(
        tmp_path, monkeypatch, ack_every):
    """A batch of two quick tasks and one that hangs, killed for its timeout: the strike
    goes to the hanging one, also when the quick ones' reports had not left the worker yet
    (``ACK_EVERY_S`` 30 s: they travel with the end of the batch); their results are read
    back from the shard as done, and nothing is given back to run again."""
    from swimhpc.execution import local

    monkeypatch.setattr(local, "ACK_EVERY_S", ack_every)  # the worker is forked after this
    child = local.ChildWorker(tmp_path, f"{__name__}:hang_or_store",
                              TaskPolicy(task_timeout=1.0))
    batch = [{"id": f"{i + 1:016x}", "row": i, "stage": "shaking",
              "coords": {"hang": i == 2}} for i in range(3)]
    try:
        events = list(child.run_batch(batch))
    finally:
        child.close()
    done = [e[1]["id"] for e in events if e[0] == "done"]
    died = [e for e in events if e[0] == "died"]
    assert sorted(done) == [batch[0]["id"], batch[1]["id"]], events
    (_, culprit, rest, why, kind), = died
    assert culprit is not None and culprit["id"] == batch[2]["id"], events
    assert rest == [] and kind == "timeout" and "--task-timeout" in why
