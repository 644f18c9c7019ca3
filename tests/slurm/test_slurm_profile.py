"""Site profiles: the shipped ones load; bad ones name the key, exit 2 and write nothing."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from swimhpc.slurm.profile import ProfileError, SiteProfile, load_profile, time_seconds

SITES = Path(__file__).resolve().parents[2] / "slurm" / "sites"
QUICKSTART = Path(__file__).resolve().parents[2] / "campaigns" / "quickstart.toml"


@pytest.mark.parametrize("name", ["ci", "example", "generic"])
def test_shipped_profiles_load(name):
    p = load_profile(SITES / f"{name}.toml")
    assert isinstance(p, SiteProfile) and p.name == name
    assert p.signal_lead_s < p.time_s
    with pytest.raises(AttributeError):
        p.nodes = 3  # frozen


def test_example_profile_values():
    p = load_profile(SITES / "example.toml")
    assert (p.partition, p.account, p.qos, p.constraint) == ("compute", "proj_swim", "normal",
                                                             "cpu&ib")
    assert (p.nodes, p.ntasks_per_node, p.cpus_per_task, p.ntasks) == (2, 32, 2, 64)
    assert p.time_s == 24 * 3600 and p.modules == ("gcc/12.2.0", "python/3.11.4")
    assert p.extra_sbatch == ("--exclusive", "--mail-type=END,FAIL") and p.throttle == 50
    assert (p.task_timeout, p.poison_limit, p.checkpoint_every) == (14400.0, 2, 1800.0)
    assert load_profile(SITES / "ci.toml").task_timeout is None


@pytest.mark.parametrize("text,seconds", [("30", 1800), ("05:30", 330), ("01:02:03", 3723),
                                          ("2-0", 172800), ("1-01:30", 91800),
                                          ("1-00:00:10", 86410)])
def test_slurm_times(text, seconds):
    assert time_seconds(text) == seconds


BAD = [
    ("[job]\nnodes = 0\n", "job.nodes", "must be >= 1"),
    ("[job]\nnodes = \"2\"\n", "job.nodes", "must be an integer"),
    ("[job]\ntime = \"1 hour\"\n", "job.time", "is not a Slurm time"),
    ("[job]\npartition = \"a b\"\n", "job.partition", "is not a Slurm partition name"),
    ("[job]\naccount = \"x;rm -rf ~\"\n", "job.account", "is not a Slurm account name"),
    ("[job]\nmem = \"lots\"\n", "job.mem", "is not a Slurm memory size"),
    ("[job]\nextra_sbatch = [\"--comment='$(id)'\"]\n", "job.extra_sbatch[0]",
     "is not an sbatch option"),
    ("[job]\nextra_sbatch = \"--exclusive\"\n", "job.extra_sbatch", "must be a list"),
    ("[job]\nntasks_per_nod = 4\n", "job.ntasks_per_nod", "did you mean 'ntasks_per_node'"),
    ("[jobs]\nnodes = 1\n", "jobs", "unknown key (did you mean 'job'?)"),
    ("[environment]\nmodules = [\"gcc 12\"]\n", "environment.modules[0]", "is not a module"),
    ("[environment]\nactivate = \"source a\\nrm -rf /\"\n", "environment.activate",
     "single line"),
    ("[environment]\nnumba_cache = \"relative/dir\"\n", "environment.numba_cache",
     "absolute path"),
    ("[environment]\nswimhpc = \"'unclosed\"\n", "environment.swimhpc", "cannot split"),
    ("[launch]\nlauncher = \"aprun\"\n", "launch.launcher", "must be one of srun, mpiexec"),
    ("[array]\nmax_array_size = 0\n", "array.max_array_size", "must be >= 1"),
    ("[chain]\nmax_resubmissions = -1\n", "chain.max_resubmissions", "must be >= 0"),
    ("[launch]\nstart_retries = -1\n", "launch.start_retries", "must be >= 0"),
    ("[launch]\nstart_retries = 11\n", "launch.start_retries", "must be <= 10"),
    ("[launch]\nstart_retries = true\n", "launch.start_retries", "must be an integer"),
    ("[job]\ntime = \"2\"\n[chain]\nsignal_lead_s = 120\n", "chain.signal_lead_s",
     "must be shorter than job.time"),
    ("[merge]\nplot = \"yes\"\n", "merge.plot", "must be true or false"),
    ("[run]\ntask_timeout = 0\n", "run.task_timeout", "must be > 0"),
    ("[run]\ntask_timeout = \"1h\"\n", "run.task_timeout", "must be a number of seconds"),
    ("[run]\ncheckpoint_every = inf\n", "run.checkpoint_every", "must be > 0"),
    ("[run]\npoison_limit = 0\n", "run.poison_limit", "must be >= 1"),
    ("[run]\ntask_timeut = 5\n", "run.task_timeut", "did you mean 'task_timeout'"),
    ("job = 3\n", "job", "must be a table"),
    ("[job\n", "<toml>", "not valid TOML"),
]


@pytest.mark.parametrize("text,path,reason", BAD, ids=[b[1] for b in BAD])
def test_bad_profile_names_the_key(tmp_path, text, path, reason):
    f = tmp_path / "site.toml"
    f.write_text(text)
    with pytest.raises(ProfileError) as exc:
        load_profile(f)
    assert exc.value.path == path
    assert reason in exc.value.reason
    assert exc.value.exit_code == 2 and str(f) in str(exc.value)


def test_missing_profile(tmp_path):
    with pytest.raises(ProfileError, match="no such profile"):
        load_profile(tmp_path / "nope.toml")


@pytest.mark.parametrize("text,path", [BAD[0][:2], BAD[6][:2], BAD[17][:2]])
def test_cli_bad_profile_exit_2_nothing_written(tmp_path, text, path):
    f = tmp_path / "site.toml"
    f.write_text(text)
    out = tmp_path / "scripts"
    proc = subprocess.run([sys.executable, "-m", "swimhpc.cli", "slurm", "render", "--profile",
                           str(f), "--out", str(out), str(QUICKSTART)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert f"{path}:" in proc.stderr and proc.stderr.startswith("error: ")
    assert not out.exists()
