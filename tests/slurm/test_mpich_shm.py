"""The stale-segment clean-up of the job templates (slurm/_mpich_shm.bash), in bash, without
Slurm: the hash is MPICH's (32-bit FNV-1a of "JOBID.STEPID"; the end-to-end test
``test_stale_mpich_segment_hangs_a_bare_step_until_the_watchdog`` shows a real MPICH step
colliding with a name made this way), and only this job's segments are removed."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from conftest import ROOT, fnv1a  # tests/slurm/conftest.py

SCRIPT = ROOT / "slurm" / "_mpich_shm.bash"
SHM = Path("/dev/shm")


def bash(body: str, **env: str) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", "-c", f'set -euo pipefail; log() {{ echo "$*" >&2; }}; '
                           f'source "$0"; {body}', str(SCRIPT)], capture_output=True,
                          text=True, timeout=60, env={**os.environ, **env})


@pytest.mark.parametrize("text", ["1.0", "16.1", "153.1", "4000000123.63", "77.batch"])
def test_hash_is_fnv1a_of_the_step_name(text):
    proc = bash(f"mpich_shm_hash {text}")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == fnv1a(text)


def test_known_value():
    # FNV-1a("a") from the reference table of the FNV authors
    assert fnv1a("a") == "e40c292c"
    assert bash("mpich_shm_hash a").stdout == "e40c292c"


@pytest.mark.skipif(not SHM.is_dir() or not os.access(SHM, os.W_OK), reason="no writable /dev/shm")
def test_removes_only_this_jobs_segments():
    job, other = "4000000123", "4000000124"
    mine = [SHM / f"mpich_shm_{fnv1a(f'{job}.{s}')}_{n}" for s, n in ((0, 0), (1, 0), (1, 2))]
    mine.append(SHM / f"mpich_vci_{fnv1a(f'{job}.5')}_0")
    keep = [SHM / f"mpich_shm_{fnv1a(f'{other}.1')}_0",       # another job's
            SHM / f"mpich_shm_{fnv1a(f'{job}.70')}_0"]        # beyond the steps cleared
    try:
        for p in mine + keep:
            p.touch()
        proc = bash("clear_stale_mpich_shm", SLURM_JOB_ID=job)
        assert proc.returncode == 0, proc.stderr
        assert not any(p.exists() for p in mine)
        assert all(p.exists() for p in keep)
        assert f"removed 4 stale MPICH shared-memory segment(s) of job {job}" in proc.stderr
        again = bash("clear_stale_mpich_shm", SLURM_JOB_ID=job)  # nothing left: silent
        assert again.returncode == 0 and again.stderr == ""
    finally:
        for p in mine + keep:
            p.unlink(missing_ok=True)


def test_outside_a_job_does_nothing():
    env = {k: v for k, v in os.environ.items() if k != "SLURM_JOB_ID"}
    proc = subprocess.run(["bash", "-c", 'set -euo pipefail; source "$0"; '
                           "clear_stale_mpich_shm; echo done", str(SCRIPT)],
                          capture_output=True, text=True, timeout=60, env=env)
    assert proc.returncode == 0 and proc.stdout == "done\n", proc.stderr


@pytest.mark.skipif(not SHM.is_dir() or not os.access(SHM, os.W_OK), reason="no writable /dev/shm")
@pytest.mark.parametrize("srun_works", [True, False])
def test_multi_node_job_clears_through_a_step_or_at_least_here(tmp_path, srun_works):
    """With more than one node the clean-up runs as one srun step (a task per node; here a
    fake srun that runs the task locally); if that step fails, the batch node is still
    cleared."""
    fake = tmp_path / "srun"
    fake.write_text("#!/bin/bash\necho srun \"$@\" >> \"$SRUN_LOG\"\n" + (
        'while [ "$1" != bash ]; do shift; done\nexec "$@"\n' if srun_works else "exit 1\n"))
    fake.chmod(0o755)
    job = "4000000125"
    seg = SHM / f"mpich_shm_{fnv1a(f'{job}.0')}_0"
    try:
        seg.touch()
        proc = bash("clear_stale_mpich_shm_all_nodes", SLURM_JOB_ID=job, SLURM_JOB_NUM_NODES="2",
                    PATH=f"{tmp_path}:{os.environ['PATH']}", SRUN_LOG=str(tmp_path / "log"))
        assert proc.returncode == 0, proc.stderr
        assert not seg.exists()
        assert "--ntasks-per-node=1" in (tmp_path / "log").read_text()
        assert ("could not clear" in proc.stderr) is not srun_works
        assert proc.stderr.count("removed 1 stale") == 1  # once, by the step or here
    finally:
        seg.unlink(missing_ok=True)
