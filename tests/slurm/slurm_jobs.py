"""Helpers of the end-to-end Slurm tests (tests/slurm/test_slurm_*.py): a copy of the
quickstart campaign in an awkward folder, profiles derived from ci.toml, submission, bounded
waits on jobs, and the comparison of a cube with the local run's (the ``reference`` fixture of
conftest.py)."""

from __future__ import annotations

import functools
import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import ROOT, SITES  # tests/slurm/conftest.py


@functools.cache
def quickstart_plan() -> dict:
    proc = subprocess.run([sys.executable, "-m", "swimhpc.cli", "plan", "--json",
                           str(ROOT / "campaigns" / "quickstart.toml")], capture_output=True,
                          text=True, timeout=120, check=True)
    return json.loads(proc.stdout)


def slow_faults(seconds: float = 40.0) -> str:
    """The tasks at zeta2 = 1 and 1.5 (one per value of the other axis each) sleep before
    they run: 2 x ``seconds`` of sleep in all, ``seconds`` on 2 workers (40: more than two
    1-minute chain links can do); short sleeps keep the batch a worker finishes after a drain
    short."""
    dims = quickstart_plan()["cube"]["dims"]
    assert set(dims) == {"U_over_v_s", "zeta2"}, dims
    sleep = f"sleep:{seconds / dims['U_over_v_s']:.2f}"
    return json.dumps([{"stage": "shaking", "where": {"zeta2": z}, "fault": sleep}
                       for z in (1.0, 1.5)])


TERMINAL = ("COMPLETED", "FAILED", "CANCELLED", "TIMEOUT", "NODE_FAIL", "OUT_OF_MEMORY",
            "PREEMPTED", "DEADLINE", "BOOT_FAIL")
AWKWARD = "proj with spaces/it's \"quoted\""


def swimhpc(*args: str, env: dict | None = None, timeout: float = 300
            ) -> subprocess.CompletedProcess:
    proc = subprocess.run([sys.executable, "-m", "swimhpc.cli", *args], capture_output=True,
                          text=True, timeout=timeout, env={**os.environ, **(env or {})})
    assert proc.returncode == 0, f"swimhpc {' '.join(args)}: {proc.stderr[-3000:]}"
    return proc


def copy_quickstart(folder: Path) -> Path:
    folder.mkdir(parents=True)
    shutil.copytree(ROOT / "campaigns" / "scenes", folder / "scenes")
    text = (ROOT / "campaigns" / "quickstart.toml").read_text()
    new = re.sub(r'(?m)^dir = ".*"$', 'dir = "runs/quickstart"', text)
    assert new != text
    (folder / "quickstart.toml").write_text(new)
    return folder / "quickstart.toml"


#: the profile the tests derive theirs from: ci.toml, or a site's copy of it with its own
#: partition, account and activation line ($SWIMHPC_SLURM_TEST_PROFILE; it must keep every
#: key of ci.toml, since the tests replace their values)
BASE_PROFILE = Path(os.environ.get("SWIMHPC_SLURM_TEST_PROFILE") or SITES / "ci.toml")


def profile(tmp: Path, **changes: str) -> Path:
    """The base profile with some `key = value` lines replaced (the first occurrence of
    each; ``[job]`` comes before ``[merge]``, so ``time`` is the job's)."""
    text = BASE_PROFILE.read_text()
    for key, value in changes.items():
        text, n = re.subn(rf"(?m)^{key} = .*$", f"{key} = {value}", text, count=1)
        assert n == 1, f"{BASE_PROFILE} has no line '{key} = ...'"
    path = tmp / "site.toml"
    path.write_text(text)
    return path


def submit(prof: Path, campaign: Path, kind: str, env: dict | None = None
           ) -> dict[str, str]:
    out = swimhpc("slurm", "submit", "--profile", str(prof), "--project", str(ROOT), "--kind",
                  kind, str(campaign), env=env).stdout
    jobs = dict(line.split("\t") for line in out.splitlines())
    assert set(jobs) - {"deps"} == {kind, "merge"}, out
    assert ("deps" in jobs) <= (kind == "array"), out
    return jobs


def job_field(job: str, name: str) -> str:
    proc = subprocess.run(["scontrol", "show", "job", "-o", job], capture_output=True,
                          text=True, timeout=20)
    m = re.search(rf"(?:^| ){name}=(\S*)", proc.stdout)
    return m.group(1) if m else ""


def logs_of(outdir: Path, jobs=None) -> str:
    """The ends of the job logs of ``outdir`` (only those of the job ids ``jobs``, if given:
    ``%x-%j.out`` and an array's ``%x-%A_%a.out``)."""
    out = []
    for f in sorted((outdir / "slurm" / "logs").glob("*.out")):
        if jobs is None or any(f.name.endswith(f"-{j}.out") or f"-{j}_" in f.name
                               for j in jobs):
            out.append(f"---- {f.name}\n{f.read_text()[-4000:]}")
    return "\n".join(out)


def wait_jobs(jobs, outdir: Path, timeout: float) -> dict[str, str]:
    """Wait (bounded) until every job has ended; returns {job: state}. On timeout cancels
    them and fails with the logs."""
    end = time.monotonic() + timeout
    states: dict[str, str] = {}
    while True:
        states = {j: job_field(j, "JobState") for j in jobs}
        if all(s in TERMINAL for s in states.values()):
            return states
        if time.monotonic() > end:
            subprocess.run(["scancel", *jobs], timeout=20)
            pytest.fail(f"jobs {states} still not done after {timeout} s\n{logs_of(outdir)}")
        time.sleep(1)


def wait_results(outdir: Path, count: int, job: str, timeout: float = 120) -> int:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        n = len(stored(outdir))
        if n >= count:
            return n
        if job_field(job, "JobState") in TERMINAL:
            pytest.fail(f"job {job} ended with only {n} results\n{logs_of(outdir)}")
        time.sleep(0.5)
    subprocess.run(["scancel", job], timeout=20)
    pytest.fail(f"fewer than {count} results after {timeout} s\n{logs_of(outdir)}")


def status(campaign: Path) -> dict:
    return json.loads(swimhpc("status", "--json", str(campaign)).stdout)


def stored(outdir: Path) -> dict[int, tuple[float, float]]:
    """{task id: (time its result was written, runtime)} of the results in the store."""
    from swimhpc.storage import store

    if not outdir.is_dir():
        return {}
    res = store.read(outdir, verify=False)
    i = res.final[1]
    return dict(zip(res.done_ids.tolist(), zip(res.cols["time"][i].tolist(),
                                              res.cols["runtime"][i].tolist())))


def snapshot(outdir: Path) -> dict[int, tuple[float, float]]:
    return stored(outdir)


def assert_same_cube(cube: Path, reference: Path) -> None:
    import xarray as xr

    with xr.open_dataset(cube) as a, xr.open_dataset(reference) as b:
        assert set(a.data_vars) == set(b.data_vars)
        for name in a.data_vars:
            if name != "runtime":  # wall-clock seconds differ from run to run
                assert a[name].identical(b[name]), name
        assert set(a.coords) == set(b.coords)
        for name in a.coords:
            assert a[name].identical(b[name]), name
        assert a["v_n"].notnull().all() and (a["status"] == "ok").all()
        assert int(a.attrs["complete"]) == 1 == int(b.attrs["complete"])
        assert json.loads(a.attrs["task_counts"]) == json.loads(b.attrs["task_counts"])


def finish(jobs: dict[str, str], campaign: Path, outdir: Path, reference: Path,
           timeout: float) -> dict[str, str]:
    states = wait_jobs(list(jobs.values()), outdir, timeout)
    assert states[jobs["merge"]] == "COMPLETED", f"{states}\n{logs_of(outdir)}"
    st = status(campaign)
    assert st["complete"] and st["corrupt_results"] == 0, st
    assert_same_cube(outdir / "cube.nc", reference)
    assert list((outdir / "plots").glob("*.png")), logs_of(outdir)
    return states
