"""The job templates on a two-node Slurm (CI: ``SLURMCI_NODES=2 .ci/slurm/start.sh``, two
slurmd on this machine, each in network, UTS and mount namespaces of its own; see
docs/slurm.md "Testing on two nodes"): the single job with MPI across both nodes (srun and
Hydra's mpiexec), the job array and the chain, each compared with a local run; the warmup
runs once per node into each node's own /tmp (``numba_cache = "node-local"``); a stale MPICH
segment in one node's private /dev/shm hangs a bare step until the watchdog, and the
templates remove such segments on every node.

What is and is not exercised: the nodes have their own addresses, hostnames, ports, /dev/shm
and /tmp, so MPI goes over TCP between them and node-local state is really per node; they
share one kernel, the CPUs, the clock and every other filesystem (the project and results
folder are shared, as on a cluster). Node failure, clock skew and a slow network are not
exercised. The tests skip unless the cluster has at least two nodes; campaigns live under
``$SWIMHPC_SLURM_SHARED`` (default ``<repo>/.slurm-tests``), which, like the project and the
Python that the jobs run, every node must see: under /tmp, which each node has its own of,
only the folders that start.sh shares are (the tests check it before they submit).
"""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT, fnv1a, skip_or_fail
from slurm_jobs import (AWKWARD, assert_same_cube, copy_quickstart, finish, job_field, logs_of,
                        profile, quickstart_plan, status, submit, swimhpc, wait_jobs)

pytestmark = [pytest.mark.slurm, pytest.mark.usefixtures("slurm_cluster")]


def node_names() -> list[str]:
    proc = subprocess.run(["sinfo", "-h", "-N", "-o", "%N %T"], capture_output=True,
                          text=True, timeout=20)
    return sorted({line.split()[0] for line in proc.stdout.splitlines()
                   if line.split()[1] in ("idle", "mixed", "allocated", "completing")})


@pytest.fixture(scope="module")
def two_nodes() -> list[str]:
    names = node_names()
    if len(names) < 2:
        skip_or_fail(f"the cluster has {len(names)} node(s) up; these tests need 2 (CI starts "
                     "one with SLURMCI_NODES=2 .ci/slurm/start.sh)", nodes=2)
    return names[:2]


def not_on_node(node: str, path: Path) -> bool:
    """Whether ``path`` is missing in ``node``'s mount namespace (False if the node is not a
    local namespace: a real node's filesystems cannot be looked at from here)."""
    pid = slurmd_pid(node)
    if pid is None:
        return False
    return subprocess.run(["nsenter", "-t", str(pid), "-m", "--", "test", "-e", str(path)],
                          timeout=20).returncode != 0


@pytest.fixture(scope="module")
def shared_base(two_nodes) -> Path:
    """The folder of the tests' campaigns, which the jobs on every node must see, as they must
    see the project and this Python: a folder under /tmp is the node's own unless start.sh
    shares it (PREFIX, its repository and $SLURMCI_SHARED_DIRS, .ci/slurm/nodes.bash)."""
    base = Path(os.environ.get("SWIMHPC_SLURM_SHARED", ROOT / ".slurm-tests")).resolve()
    base.mkdir(parents=True, exist_ok=True)
    for path in (base, ROOT, Path(sys.executable)):
        for node in two_nodes:
            if not_on_node(node, path):
                skip_or_fail(f"{path} is not visible on node {node}: the nodes have a /tmp of "
                             "their own, in which only the folders that .ci/slurm/start.sh "
                             "shares are the host's (its PREFIX, the repository it belongs to "
                             "and $SLURMCI_SHARED_DIRS); start the cluster from this clone, "
                             "name the folder in SLURMCI_SHARED_DIRS or set "
                             "SWIMHPC_SLURM_SHARED elsewhere", nodes=2)
    return base


@pytest.fixture
def shared(request, shared_base) -> Path:
    folder = shared_base / re.sub(r"[^A-Za-z0-9_.-]", "_", request.node.name)
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    yield folder
    if os.environ.get("SWIMHPC_KEEP_SLURM_TESTS") != "1":  # keep them to look at the logs
        shutil.rmtree(folder, ignore_errors=True)


def two_node_profile(folder: Path, **changes: str) -> Path:
    return profile(folder, nodes="2", ntasks_per_node="2", numba_cache='"node-local"',
                   **changes)


def hosts_of_results(outdir: Path) -> set[str]:
    """The hosts of the processes that stored the results (their shards' provenance)."""
    from swimhpc.storage import store

    res = store.read(outdir)
    return {str(res.provenance(int(i)).get("host", "")).split(".")[0]
            for i in res.final[1].tolist()}


def slurmd_pid(node: str) -> int | None:
    """The pid of ``node``'s slurmd on this machine (the CI nodes), for nsenter."""
    conf = os.environ.get("SLURM_CONF", "").encode()
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            if Path(f"/proc/{pid}/comm").read_text().strip() != "slurmd":
                continue
            args = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if node.encode() in args and (not conf or conf in args):
            return int(pid)
    return None


def in_node(node: str, *cmd: str) -> subprocess.CompletedProcess:
    """Run ``cmd`` in the mount namespace of ``node`` (its private /dev/shm)."""
    pid = slurmd_pid(node)
    if pid is None:
        skip_or_fail(f"node {node} is not a local namespace of this machine: cannot reach "
                     "its /dev/shm", nodes=2)
    return subprocess.run(["nsenter", "-t", str(pid), "-m", "--", *cmd], capture_output=True,
                          text=True, timeout=20, check=True)


def plant(node: str, job: str, steps: range, index: int) -> list[str]:
    names = [f"/dev/shm/mpich_shm_{fnv1a(f'{job}.{s}')}_{index}" for s in steps]
    in_node(node, "touch", *names)
    return names


def present(node: str, names: list[str]) -> list[str]:
    out = in_node(node, "bash", "-c", 'for f in "$@"; do [ -e "$f" ] && echo "$f"; done; true',
                  "_", *names).stdout
    return out.split()


def sbatch_held(*args: str, cwd: Path) -> str:
    proc = subprocess.run(["sbatch", "--hold", "--parsable", *args], capture_output=True,
                          text=True, timeout=30, cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.strip().split(";")[0]


def test_private_shm_a_stale_segment_on_the_second_node_hangs_a_bare_step(two_nodes, shared):
    """The isolation the per-node clean-up relies on: a stale segment named after the step,
    planted in the second node's /dev/shm only (invisible on the first node and on the host),
    hangs MPI_Init of a bare two-node step until the start-up watchdog ends it."""
    first, second = two_nodes
    log = shared / "bare.out"
    code = "from swimhpc.execution.mpi import comm_world; comm_world(); print('MPI is up')"
    job = sbatch_held("--nodes=2", "--ntasks-per-node=2", "--time=2", f"--output={log}",
                      "--export=ALL,SWIMHPC_MPI_INIT_TIMEOUT=8", "--wrap",
                      f"srun --mpi=pmi2 {shlex.quote(sys.executable)} -c {shlex.quote(code)}",
                      cwd=shared)
    names = plant(second, job, range(0, 1), 1)
    assert not present(first, names) and not Path(names[0]).exists()  # only on the second
    subprocess.run(["scontrol", "release", job], check=True, timeout=20)
    states = wait_jobs([job], shared, 100)
    text = log.read_text()
    assert states[job] == "FAILED", f"{states}\n{text}"
    assert "MPI is up" not in text and "Timeout (0:00:08)!" in text, text
    in_node(second, "rm", "-f", *names)


@pytest.mark.parametrize("launcher", ["srun", "mpiexec"])
def test_single_job_mpi_across_two_nodes(two_nodes, shared, reference, launcher):
    """The single template on 2 nodes x 2 ranks: the warmup compiles once per node (into
    each node's own /tmp), stale segments planted on both nodes for the job's first steps
    are removed on each node (where the nodes are namespaces of this machine), results come
    from ranks on both nodes, and the cube equals the local run's. (A launch that died in
    MPI start-up, Slurm's pmi2 limit, is launched again by the template: docs/slurm.md; the
    CI run of 2026-12-24 failed here on such a launch before the templates did so.)"""
    first, second = two_nodes
    campaign = copy_quickstart(shared / AWKWARD)
    outdir = campaign.parent / "runs" / "quickstart"
    prof = two_node_profile(shared, launcher=f'"{launcher}"')
    swimhpc("slurm", "render", "--profile", str(prof), "--project", str(ROOT), "--kind",
            "single", str(campaign))
    logs = outdir / "slurm" / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    job = sbatch_held(f"--output={logs}/%x-%j.out", str(outdir / "slurm" / "single.sbatch"),
                      cwd=shared)
    local = all(slurmd_pid(n) is not None for n in two_nodes)  # CI: nodes are namespaces here
    planted = {first: plant(first, job, range(0, 4), 0),
               second: plant(second, job, range(0, 4), 1)} if local else {}
    subprocess.run(["scontrol", "release", job], check=True, timeout=20)
    states = wait_jobs([job], outdir, 400)
    text = logs_of(outdir)
    assert states[job] == "COMPLETED", f"{states}\n{text}"
    for node, names in planted.items():
        assert f"removed 4 stale MPICH shared-memory segment(s) of job {job} on {node}" \
            in text, text
        assert not present(node, names)
    for node in (first, second):  # the warmup ran on each node, into its own cache
        assert re.search(rf"warmup {node}: two-drag in [0-9.]+ s", text), text
        if local:
            assert in_node(node, "bash", "-c", "ls -d /tmp/swimhpc-numba-*").stdout.strip()
    assert "on 4 ranks" in text
    assert hosts_of_results(outdir) == {first, second}  # worker ranks on both nodes
    st = status(campaign)
    assert st["complete"] and st["corrupt_results"] == 0, st
    cube = swimhpc("merge", str(campaign)).stdout.strip().splitlines()[-1]
    assert_same_cube(Path(cube), reference)


def died_in_mpi_init(logs: str) -> bool:
    """The logs show a step that died in MPI start-up through Slurm's pmi2 plugin (its error,
    then the start-up watchdog's traceback through comm_world or UCX's address assertion)."""
    return (("mpi/pmi2:" in logs or "UCP_OBJECT_VERSION" in logs)
            and ("comm_world" in logs or "Assertion" in logs))


def test_array_on_two_nodes(two_nodes, shared, reference):
    """The deps job, then the array (3 shards folded on 2 array jobs of 2 nodes each), then the
    merge job: the cube equals the local run's."""
    campaign = copy_quickstart(shared / AWKWARD)
    outdir = campaign.parent / "runs" / "quickstart"
    prof = two_node_profile(shared, max_array_size="2")
    for attempt in range(2):
        # a resubmission leaves out the deps job once the sedimentation stage is done (the CI
        # run of 2026-12-24: the first try's deps job completed, its array step died)
        sed_left = status(campaign)["stages"]["sedimentation"]["pending"] > 0
        assert sed_left or attempt > 0
        jobs = submit(prof, campaign, "array")
        assert set(jobs) == {"array", "merge"} | ({"deps"} if sed_left else set()), jobs
        states = wait_jobs(list(jobs.values()), outdir, 500)
        if states[jobs["merge"]] == "COMPLETED" or not died_in_mpi_init(
                logs_of(outdir, jobs.values())):
            break
        # Slurm's pmi2 limit (docs/slurm.md "Known problems"; seen in the CI rehearsals of
        # 2026-12-23): the step died in MPI_Init and dispatched nothing, the merge was
        # dropped; the documented recovery is to submit again, once
    else:
        # twice in a row: in 2 of 2 full CI rehearsals of 2026-12-23, while the test alone
        # passed 2 of 2 on the same clone; a known limit of Slurm's pmi2 plugin, not of
        # swimhpc (any other failure of either try still fails below)
        pytest.xfail("both tries died in MPI_Init through Slurm's pmi2 limit "
                     "(docs/slurm.md, Known problems)")
    finish(jobs, campaign, outdir, reference, 500)
    for i in (0, 1):
        assert job_field(f"{jobs['array']}_{i}", "ExitCode") == "0:0"
    assert hosts_of_results(outdir) == set(two_nodes)


def test_chain_on_two_nodes(two_nodes, shared, reference):
    """The chain with 2-minute links on 2 nodes (the per-node warmup and a two-node MPI
    start-up take ~10 s of each link here, so 1-minute links would have no time left to
    dispatch): it resubmits until complete and merges; the cube equals the local run's."""
    campaign = copy_quickstart(shared / AWKWARD)
    outdir = campaign.parent / "runs" / "quickstart"
    # a link dispatches from 10 s (the template's DRAIN_GRACE_S) to the 30 s its --time-limit
    # backstop allows (walltime less the lead, less the warmup), depending on when the USR1
    # comes (Slurm looks every ~30 s and may send it a minute early): the 41 tasks at
    # zeta2 = 1 sleep 100 s in all, ~33 s on 3 worker ranks, more than any one link dispatches,
    # so 2 links at least whenever the signal comes, 4 or 5 at most. (With 40 s, ~14 s on 3
    # ranks, a link whose USR1 came late finished the campaign alone: seen on a 2-core machine)
    # 20 links allowed: enough for those that die in MPI_Init under srun on a loaded machine
    # (Slurm's pmi2 limit, docs/slurm.md "Known problems": 1 of 6 links, and 6 of 9, at a load
    # of 13)
    prof = two_node_profile(shared, time='"2"', signal_lead_s="90", max_resubmissions="20")
    slow = [{"stage": "shaking", "where": {"zeta2": 1.0},
             "fault": f"sleep:{100 / quickstart_plan()['cube']['dims']['U_over_v_s']:.2f}"}]
    jobs = submit(prof, campaign, "chain", env={"SWIMHPC_TEST_FAULTS": json.dumps(slow)})
    finish(jobs, campaign, outdir, reference, 1200)
    logs = sorted((outdir / "slurm" / "logs").glob("swimhpc-quickstart-chain-*.out"))
    worked = [f for f in logs if "swimhpc run exited" in f.read_text()]
    assert len(worked) >= 2, f"the chain did not resubmit\n{logs_of(outdir)}"
    assert hosts_of_results(outdir) == set(two_nodes)
    from swimhpc.storage import store

    assert len(store.read(outdir).done_ids) == quickstart_plan()["tasks"]
