"""End to end against a real Slurm (CI: the one-node cluster of .ci/slurm): the quickstart
campaign through the single job, the job array (with folded shards) and the self-resubmitting
chain (walltime 1 minute: it must resubmit at least twice), each followed by the merge job;
the cube is identical to a local run; the single job also with the venv's mpiexec. A USR1 drain and a hard ``scancel`` in the middle of a
job, each followed by a resubmission, lose nothing. Every wait is bounded.

The campaign and its results live in a folder whose name has spaces and quotes. Tasks are
slowed down with the test-only fault hook ``SWIMHPC_TEST_FAULTS`` (``sleep``) where a test
needs jobs that outlive their walltime or an interruption.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import ROOT, fnv1a  # tests/slurm/conftest.py
from slurm_jobs import (AWKWARD, copy_quickstart, finish, job_field, logs_of, profile,
                        quickstart_plan, slow_faults, snapshot, status, submit, swimhpc,
                        wait_jobs, wait_results)

pytestmark = [pytest.mark.slurm, pytest.mark.usefixtures("slurm_cluster")]


@pytest.mark.parametrize("launcher", ["srun", "mpiexec"])
def test_single_job(tmp_path, reference, launcher):
    """The single job and its merge; its first launch dies in start-up (one rank exits before
    MPI_Init, as through Slurm's pmi2 limit: docs/slurm.md) and the template launches it
    again ([launch].start_retries = 1), which completes the campaign. Under srun the other
    ranks end at once (--kill-on-bad-exit); Hydra's mpiexec leaves them waiting in MPI_Init,
    so there the start-up watchdog ends them (SWIMHPC_MPI_INIT_TIMEOUT, 15 s here)."""
    campaign = copy_quickstart(tmp_path / AWKWARD)
    outdir = campaign.parent / "runs" / "quickstart"
    once = json.dumps([{"stage": "startup", "fault": f"exit-once:{tmp_path / 'died'}"}])
    env = {"SWIMHPC_TEST_FAULTS": once}
    if launcher == "mpiexec":
        env["SWIMHPC_MPI_INIT_TIMEOUT"] = "15"
    jobs = submit(profile(tmp_path, launcher=f'"{launcher}"'), campaign, "single", env=env)
    states = finish(jobs, campaign, outdir, reference, 300)
    assert states[jobs["single"]] == "COMPLETED"
    log = logs_of(outdir)
    assert "compiling the kernels" in log and "warmup " in log and "on 3 ranks" in log
    assert log.count("launching it again (retry 1 of 1)") == 1, log
    assert (tmp_path / "died").exists()


def test_a_step_that_dies_at_every_start_up_fails_after_its_retries(tmp_path):
    """A step that dies before every rank is up (a rank exits before MPI_Init, as a step that
    hits Slurm's pmi2 limit does: docs/slurm.md "Known problems") is launched again
    ([launch].start_retries = 1; test_single_job sees a second launch succeed); dying at every
    start-up, the job fails after 2 launches, with nothing run and the merge job dropped."""
    campaign = copy_quickstart(tmp_path / AWKWARD)
    outdir = campaign.parent / "runs" / "quickstart"
    always = json.dumps([{"stage": "startup", "fault": "exit"}])
    jobs = submit(profile(tmp_path, start_retries="1"), campaign, "single",
                  env={"SWIMHPC_TEST_FAULTS": always})
    states = wait_jobs(list(jobs.values()), outdir, 200)
    log = logs_of(outdir)
    assert states[jobs["single"]] == "FAILED" and states[jobs["merge"]] != "COMPLETED", log
    assert log.count("launching it again (retry 1 of 1)") == 1, log
    # status 3 is the fault's exit; srun may end the step first with the other ranks
    # terminated (143), when one rank's exit reaches it before the others'
    assert re.search(r"died in start-up \(status (3|143)\) on each of its 2 launch\(es\)", log), log
    assert all(v["done"] == 0 for v in status(campaign)["stages"].values())  # nothing ran
    assert not list((outdir / "slurm" / "logs").glob(".started-*"))


def test_job_array_with_folded_shards(tmp_path, reference):
    campaign = copy_quickstart(tmp_path / AWKWARD)
    outdir = campaign.parent / "runs" / "quickstart"
    # 3 shards over an array of at most 2 jobs: array job 0 runs shards 0 and 2
    jobs = submit(profile(tmp_path, max_array_size="2"), campaign, "array")
    assert (outdir / "slurm" / "array.sbatch").read_text().count("#SBATCH --array=0-1\n") == 1
    finish(jobs, campaign, outdir, reference, 300)
    assert job_field(jobs["array"], "JobState") == "COMPLETED"
    logs = sorted((outdir / "slurm" / "logs").glob("swimhpc-quickstart-array-*.out"))
    assert len(logs) == 2, logs_of(outdir)
    text = {f.name: f.read_text() for f in logs}
    first = next(t for n, t in text.items() if n.endswith("_0.out"))
    assert "shard 0/3" in first and "shard 2/3" in first
    assert "shard 1/3" in next(t for n, t in text.items() if n.endswith("_1.out"))


def test_chain_resubmits_until_complete(tmp_path, reference):
    campaign = copy_quickstart(tmp_path / AWKWARD)
    outdir = campaign.parent / "runs" / "quickstart"
    # walltime 1 minute, drain 40 s before it: each link dispatches until --time-limit
    # (60 - 40 s less the ~8 s its set-up and warmup take) or the USR1 (sent at Slurm's first
    # check, passed on 10 s after the run starts): some 10 s, of which MPI start-up takes a
    # few (more on a loaded machine), of the ~30 s of work on 2 workers; a drained worker
    # rank stops after its running task (the rest of its batch goes back). So 3 links at the
    # least, and many more when the machine is loaded: up to 20 are allowed
    prof = profile(tmp_path, time='"1"', signal_lead_s="40", max_resubmissions="20")
    jobs = submit(prof, campaign, "chain", env={"SWIMHPC_TEST_FAULTS": slow_faults(30.0)})
    finish(jobs, campaign, outdir, reference, 1200)
    logs = sorted((outdir / "slurm" / "logs").glob("swimhpc-quickstart-chain-*.out"))
    worked = [f for f in logs if "swimhpc run exited" in f.read_text()]
    assert len(worked) >= 3, f"the chain resubmitted fewer than twice\n{logs_of(outdir)}"
    text = logs_of(outdir)
    assert "chain link 2: queued link 3" in text or "chain link 2: running" in text
    # the chain ended on its own: its last link (highest job id) found the campaign complete
    # (at its start: "...; the chain ends here", or after its run), and no link ran out of
    # resubmissions
    last = max(logs, key=lambda f: int(re.search(r"-(\d+)\.out$", f.name).group(1)))
    assert re.search(r"chain link \d+: the campaign is complete", last.read_text()), (
        f"{last.name} does not end the chain\n{text}")
    assert "no resubmission left" not in text, text
    for f in logs:  # every link ended on its own (drained or done), none hit the walltime
        job = re.search(r"-(\d+)\.out$", f.name).group(1)
        assert job_field(job, "JobState") == "COMPLETED", f"{f.name}\n{text}"


def test_drain_and_scancel_then_resubmit_lose_nothing(tmp_path, reference):
    campaign = copy_quickstart(tmp_path / AWKWARD)
    outdir = campaign.parent / "runs" / "quickstart"
    prof = profile(tmp_path)
    slow = {"SWIMHPC_TEST_FAULTS": slow_faults(), "SWIMHPC_DRAIN_GRACE_S": "3"}

    # 1. USR1 to the batch shell (what --signal=B:USR1@N does): the runner drains, exits 0,
    #    the job exits 3 (incomplete), and the merge job is dropped
    jobs = submit(prof, campaign, "single", env=slow)
    wait_results(outdir, 30, jobs["single"])
    subprocess.run(["scancel", "--batch", "--signal=USR1", jobs["single"]], check=True,
                   timeout=20)
    states = wait_jobs(list(jobs.values()), outdir, 120)
    log = logs_of(outdir)
    assert job_field(jobs["single"], "ExitCode") == "3:0", log
    assert "USR1: draining" in log and "signal SIGUSR1" in log, log
    assert states[jobs["merge"]] != "COMPLETED" and not (outdir / "cube.nc").exists()
    st = status(campaign)
    assert not st["complete"] and st["corrupt_results"] == 0, st
    drained = snapshot(outdir)
    total = quickstart_plan()["tasks"]
    assert 30 <= len(drained) < total

    # 2. a hard scancel in the middle of a job
    jobs = submit(prof, campaign, "single", env=slow)
    wait_results(outdir, len(drained) + 40, jobs["single"])
    subprocess.run(["scancel", jobs["single"]], check=True, timeout=20)
    states = wait_jobs(list(jobs.values()), outdir, 120)
    assert states[jobs["single"]] == "CANCELLED" and states[jobs["merge"]] != "COMPLETED"
    cancelled = snapshot(outdir)
    assert all(cancelled[k] == v for k, v in drained.items())  # nothing redone or lost
    st = status(campaign)
    assert not st["complete"] and st["corrupt_results"] == 0, st

    # 3. resubmission: finishes the rest only, the cube equals the local run's
    jobs = submit(prof, campaign, "single")
    finish(jobs, campaign, outdir, reference, 300)
    final = snapshot(outdir)
    assert all(final[k] == v for k, v in cancelled.items())
    assert len(final) == total
    assert f"already done {len(cancelled)}" in logs_of(outdir)


def plant_stale_segments(job: str, steps: range) -> list[Path]:
    """What a killed step of an earlier job with the same id leaves in /dev/shm (an empty
    file is enough: a rank that finds the name takes it for a live peer's segment)."""
    planted = [Path(f"/dev/shm/mpich_shm_{fnv1a(f'{job}.{s}')}_0") for s in steps]
    for p in planted:
        p.touch()
    return planted


def sbatch_held(*args: str) -> str:
    proc = subprocess.run(["sbatch", "--hold", "--parsable", *args], capture_output=True,
                          text=True, timeout=30, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.strip().split(";")[0]


def test_stale_mpich_segment_hangs_a_bare_step_until_the_watchdog(tmp_path):
    """The failure the templates guard against, reproduced: a stale segment named after the
    step makes MPI_Init hang; the runner's start-up watchdog ends the ranks with a traceback
    (here after 8 s) instead of letting the step hold the allocation until its walltime."""
    log = tmp_path / "bare.out"
    code = "from swimhpc.execution.mpi import comm_world; comm_world(); print('MPI is up')"
    job = sbatch_held("--ntasks=3", "--time=2", f"--output={log}",
                      "--export=ALL,SWIMHPC_MPI_INIT_TIMEOUT=8", "--wrap",
                      f"srun --mpi=pmi2 -n 3 {shlex.quote(sys.executable)} -c "
                      f"{shlex.quote(code)}")
    planted = plant_stale_segments(job, range(0, 1))
    try:
        start = time.monotonic()
        subprocess.run(["scontrol", "release", job], check=True, timeout=20)
        states = wait_jobs([job], tmp_path, 100)
        text = log.read_text()
        assert states[job] == "FAILED", f"{states}\n{text}"
        assert "MPI is up" not in text and "Timeout (0:00:08)!" in text, text
        assert "comm_world" in text, text  # the traceback says where it hung
        assert time.monotonic() - start < 90
    finally:
        for p in planted:
            p.unlink(missing_ok=True)


def test_templates_remove_stale_mpich_segments_of_their_job(tmp_path, reference):
    campaign = copy_quickstart(tmp_path / AWKWARD)
    outdir = campaign.parent / "runs" / "quickstart"
    swimhpc("slurm", "render", "--profile", str(profile(tmp_path)), "--project", str(ROOT),
            "--kind", "single", str(campaign))
    logs = outdir / "slurm" / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    job = sbatch_held(f"--output={logs}/%x-%j.out", str(outdir / "slurm" / "single.sbatch"))
    planted = plant_stale_segments(job, range(0, 4))  # warmup is step 0, the run step 1
    try:
        subprocess.run(["scontrol", "release", job], check=True, timeout=20)
        states = wait_jobs([job], outdir, 300)
        text = logs_of(outdir)
        assert states[job] == "COMPLETED", f"{states}\n{text}"
        assert f"removed 4 stale MPICH shared-memory segment(s) of job {job}" in text, text
        assert not any(p.exists() for p in planted)
        st = status(campaign)
        assert st["complete"] and st["corrupt_results"] == 0, st
    finally:
        for p in planted:
            p.unlink(missing_ok=True)


def rank_pids(job: str) -> dict[int, int]:
    """{MPI rank: pid} of the runner ranks of ``job`` on this node, from their environment
    (a rank's task processes inherit it too; a rank is the one whose parent is not a runner)."""
    def read(pid: str, name: str) -> bytes:
        try:
            return Path("/proc", pid, name).read_bytes()
        except OSError:
            return b""

    out = {}
    for pid in filter(str.isdigit, os.listdir("/proc")):
        env = dict(kv.split(b"=", 1) for kv in read(pid, "environ").split(b"\0") if b"=" in kv)
        if env.get(b"SLURM_JOB_ID") != job.encode() or b"PMI_RANK" not in env:
            continue
        if b"run" not in read(pid, "cmdline").split(b"\0"):
            continue
        ppid = read(pid, "stat").rsplit(b")", 1)[-1].split()[1].decode()
        if b"swimhpc" not in read(ppid, "cmdline"):
            out[int(env[b"PMI_RANK"])] = int(pid)
    return out


def test_a_dead_rank_ends_the_step_and_a_resubmission_loses_nothing(tmp_path, reference):
    """A worker rank killed by SIGKILL (what the OOM killer does) ends the whole step at once
    (srun --kill-on-bad-exit), instead of leaving the master waiting for that rank's batch
    until the walltime; the job fails, and submitting again finishes the campaign."""
    campaign = copy_quickstart(tmp_path / AWKWARD)
    outdir = campaign.parent / "runs" / "quickstart"
    prof = profile(tmp_path)
    jobs = submit(prof, campaign, "single", env={"SWIMHPC_TEST_FAULTS": slow_faults()})
    wait_results(outdir, 30, jobs["single"])
    pids = rank_pids(jobs["single"])
    assert sorted(pids) == [0, 1, 2], pids
    killed = time.monotonic()
    os.kill(pids[2], signal.SIGKILL)
    states = wait_jobs(list(jobs.values()), outdir, 120)
    log = logs_of(outdir)
    assert time.monotonic() - killed < 60, log  # the walltime is 5 minutes
    assert states[jobs["single"]] == "FAILED" and states[jobs["merge"]] != "COMPLETED", log
    assert "launching it again" not in log, log  # it had started: never launched again
    st = status(campaign)
    assert not st["complete"] and st["corrupt_results"] == 0, st
    before = snapshot(outdir)
    jobs = submit(prof, campaign, "single")
    finish(jobs, campaign, outdir, reference, 300)
    final = snapshot(outdir)
    assert all(final[k] == v for k, v in before.items())  # nothing redone or lost
    assert len(final) == quickstart_plan()["tasks"]
