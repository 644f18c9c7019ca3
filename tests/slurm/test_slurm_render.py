"""Rendered job scripts: goldens (compared only; after an intended change regenerate them
with ``python tests/slurm/update_golden.py`` and review the diff), bash syntax, quoting of
awkward paths, array folding, and nothing written on bad input."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import GOLDEN, PROFILES, ROOT, SITES, fake_target, rendered  # tests/slurm/

from swimhpc.errors import InputError
from swimhpc.slurm.profile import parse_profile
from swimhpc.slurm.render import KINDS, array_geometry, render, template_dir, write_scripts


@pytest.mark.parametrize("profile", PROFILES)
def test_golden(profile):
    """The test only reads the goldens (it never writes them, whatever the environment)."""
    scripts = rendered(profile)
    folder = GOLDEN / profile
    for name, text in scripts.items():
        golden = folder / name
        assert golden.is_file(), f"{golden} missing: run python tests/slurm/update_golden.py"
        assert text == golden.read_text(), (
            f"{name} ({profile}) differs from {golden}; if the change is intended, "
            "regenerate with `python tests/slurm/update_golden.py` and review the diff")
    assert sorted(p.name for p in folder.iterdir()) == sorted(scripts)


@pytest.mark.parametrize("profile", PROFILES)
def test_rendered_scripts_are_bash(tmp_path, profile):
    for name, text in rendered(profile).items():
        assert text.startswith("#!/bin/bash\n"), name
        assert "{{" not in text and "}}" not in text, name
        f = tmp_path / name
        f.write_text(text)
        proc = subprocess.run(["bash", "-n", str(f)], capture_output=True, text=True)
        assert proc.returncode == 0, f"{profile}/{name}: {proc.stderr}"
        if shutil.which("shellcheck"):
            proc = subprocess.run(["shellcheck", "-S", "error", str(f)], capture_output=True,
                                  text=True)
            assert proc.returncode == 0, proc.stdout


def test_every_path_survives_bash_quoting(tmp_path):
    """The SWIMHPC_* assignments, run by bash, give back the exact awkward paths."""
    text = rendered("example")["chain.sbatch"]
    lines = [ln for ln in text.splitlines() if re.match(r"^SWIMHPC_[A-Z]+=", ln)]
    assert len(lines) == 5
    script = "\n".join(lines + ['printf "%s\\n" "$SWIMHPC_PROJECT" "$SWIMHPC_CAMPAIGN" '
                                '"$SWIMHPC_OUTDIR" "$SWIMHPC_SCRIPTS" "$SWIMHPC_LOGS"'])
    out = subprocess.run(["bash", "-c", script], capture_output=True, text=True,
                         env={"HOME": "/nothome", "PATH": os.environ["PATH"]}).stdout
    t = fake_target()
    assert out.splitlines() == [str(t.project), str(t.campaign), str(t.outdir),
                                str(t.scripts), str(t.logs)]
    # no path on an #SBATCH line (sbatch does not unquote them); the log pattern escapes %
    assert not [ln for ln in text.splitlines() if ln.startswith("#SBATCH") and "/" in ln]


def test_sbatch_headers_follow_the_profile():
    text = rendered("example")["array.sbatch"]
    heads = [ln for ln in text.splitlines() if ln.startswith("#SBATCH")]
    for line in ("#SBATCH --partition=compute", "#SBATCH --account=proj_swim",
                 "#SBATCH --qos=normal", "#SBATCH --constraint=cpu&ib", "#SBATCH --mem=0",
                 "#SBATCH --exclusive", "#SBATCH --mail-type=END,FAIL", "#SBATCH --nodes=2",
                 "#SBATCH --ntasks-per-node=32", "#SBATCH --cpus-per-task=2",
                 "#SBATCH --time=1-00:00:00", "#SBATCH --signal=B:USR1@600",
                 "#SBATCH --array=0-4%50"):
        assert line in heads, line
    assert "module load gcc/12.2.0" in text and "module load python/3.11.4" in text
    merge = rendered("example")["merge.sbatch"]
    assert "#SBATCH --mem=32G" in merge and "#SBATCH --cpus-per-task=4" in merge
    generic = [ln for ln in rendered("generic")["single.sbatch"].splitlines()
               if ln.startswith("#SBATCH")]
    assert not [ln for ln in generic if "--partition" in ln or "--account" in ln]


def test_array_folds_shards_over_max_array_size():
    p = parse_profile({"array": {"max_array_size": 4, "shards": 10}})
    assert array_geometry(p, 10) == (4, 10)
    assert array_geometry(p, 3) == (3, 3)
    text = render(p, fake_target(10), ("array",))["array.sbatch"]
    assert "#SBATCH --array=0-3\n" in text and "shards=10\n" in text and "width=4\n" in text
    # the script's own shard loop (its for line, shards= and width=, run by bash with the body
    # replaced by an echo) visits every shard exactly once over the array indices
    lines = text.splitlines()
    head = [ln for ln in lines if ln.startswith(("shards=", "width="))]
    loops = [ln for ln in lines if ln.startswith("for ") and "shard" in ln]
    assert len(loops) == 2  # the runs, then the check of the same shards
    (loop,) = set(loops)
    assert loop.endswith("; do")
    seen = []
    for index in range(4):
        script = "\n".join([f"index={index}", *head, loop, 'echo "$shard"', "done"])
        out = subprocess.run(["bash", "-c", script], capture_output=True, text=True,
                             check=True).stdout.split()
        seen += [int(s) for s in out]
    assert sorted(seen) == list(range(10))


def test_launchers_and_caches():
    srun = render(parse_profile({}), fake_target(), ("single",))["single.sbatch"]
    assert ('LAUNCH=(srun --mpi=pmi2 --kill-on-bad-exit=1 --cpus-per-task="$threads" '
            '--ntasks="$SLURM_NTASKS")') in srun
    assert 'export NUMBA_CACHE_DIR="${TMPDIR:-/tmp}/swimhpc-numba-${USER:-$(id -u)}"' in srun
    assert '--ntasks-per-node=1 --cpus-per-task="$threads" "${SWIMHPC[@]}" slurm warmup' in srun
    assert "START_RETRIES=1\n" in srun and "    run_step || rc=$?\n" in srun
    p = parse_profile({"launch": {"launcher": "mpiexec", "mpiexec": "'/opt/my mpi/mpiexec' -bind-to core"},
                       "environment": {"numba_cache": "/scratch/it's/cache",
                                       "swimhpc": "python -m swimhpc.cli"}})
    mpi = render(p, fake_target(), ("single",))["single.sbatch"]
    assert "LAUNCH=('/opt/my mpi/mpiexec' -bind-to core -n \"$SLURM_NTASKS\")" in mpi
    assert "export NUMBA_CACHE_DIR='/scratch/it'\"'\"'s/cache'" in mpi
    assert "srun --nodes=1 --ntasks=1" in mpi  # a shared cache is filled once
    assert "SWIMHPC=(python -m swimhpc.cli)" in mpi
    never = parse_profile({"launch": {"start_retries": 0}})
    assert "START_RETRIES=0\n" in render(never, fake_target(), ("single",))["single.sbatch"]
    for var in ("OMP_NUM_THREADS", "NUMBA_NUM_THREADS"):
        assert f'{var}="$threads"' in mpi
    assert "threads=${SLURM_CPUS_PER_TASK:-1}" in mpi


def test_unknown_placeholder_is_an_error(tmp_path):
    (tmp_path / "single.sbatch").write_text("#!/bin/bash\necho {{nope}}\n")
    with pytest.raises(InputError, match="unknown placeholder"):
        render(parse_profile({}), fake_target(), ("single",), folder=tmp_path)


def test_write_is_atomic_and_complete(tmp_path):
    scripts = render(parse_profile({}), fake_target())
    out = tmp_path / "out"
    paths = write_scripts(scripts, out)
    assert sorted(p.name for p in paths) == sorted(f"{k}.sbatch" for k in KINDS)
    assert sorted(p.name for p in out.iterdir()) == sorted([*scripts, "logs"])  # no temp files
    assert all(os.access(p, os.X_OK) for p in paths)


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "swimhpc.cli", "slurm", *args],
                          capture_output=True, text=True, timeout=120, cwd=cwd)


def test_cli_render_all_kinds(tmp_path):
    out = tmp_path / "my scripts"
    proc = _cli("render", "--profile", str(SITES / "ci.toml"), "--out", str(out),
                str(ROOT / "campaigns" / "quickstart.toml"))
    assert proc.returncode == 0, proc.stderr
    assert [Path(p).name for p in proc.stdout.split("\n") if p] == [f"{k}.sbatch" for k in KINDS]
    assert "shards=3\n" in (out / "array.sbatch").read_text()
    proc = _cli("render", "--kind", "merge", "--profile", str(SITES / "ci.toml"), "--out",
                str(tmp_path / "m"), str(ROOT / "campaigns" / "quickstart.toml"))
    assert proc.returncode == 0 and sorted(os.listdir(tmp_path / "m")) == ["logs",
                                                                          "merge.sbatch"]


def test_cli_bad_campaign_exit_2_nothing_written(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[campaign]\nname = 'x'\n")
    out = tmp_path / "scripts"
    proc = _cli("render", "--profile", str(SITES / "ci.toml"), "--out", str(out), str(bad))
    assert proc.returncode == 2 and proc.stderr.startswith("error: ")
    assert not out.exists()


def test_templates_live_in_the_repository():
    assert template_dir().resolve() == ROOT / "slurm"  # a link in the checkout
    for kind in KINDS:
        head = (ROOT / "slurm" / f"{kind}.sbatch").read_text().splitlines()
        assert head[0] == "#!/bin/bash" and any(ln.startswith("#SBATCH --") for ln in head)


def test_warmup_compiles_one_scene_per_solver():
    from swimhpc.campaign.spec import load_campaign
    from swimhpc.commands.slurm import warmup_scenes

    scenes = warmup_scenes(load_campaign(ROOT / "campaigns" / "quickstart.toml"))
    assert list(scenes) == ["two-drag"]  # the quickstart's only solver
    proc = _cli("warmup", str(ROOT / "campaigns" / "quickstart.toml"))
    assert proc.returncode == 0, proc.stderr
    assert re.fullmatch(r"warmup \S+: two-drag in [0-9.]+ s \(status ok\)\n", proc.stdout)
