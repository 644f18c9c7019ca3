"""Running campaigns locally: results, resume, failure isolation, corrupt and stale results,
shards, graceful stop."""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from _campaign_fixtures import SMALL, SWIMHPC, assert_same_cube, cli, cube_of, write_campaign

from swimhpc import codeversion
from swimhpc.campaign.plan import build_plan
from swimhpc.campaign.spec import load_campaign
from swimhpc.execution.faults import ENV
from swimhpc.execution.session import run_campaign, shard_of
from swimhpc.storage import shard as sh
from swimhpc.storage import store
from swimhpc.storage.status import status


def results_by_id(out, attempts: bool = False):
    """{task id (hex): [(status, attempt, meta), ...] of every result the store holds}
    (``attempts``: the attempt records, ``crashed`` and ``timeout``, instead)."""
    res = store.read(out)
    metas = res.meta(np.arange(len(res)))
    out = {}
    for i, tid in enumerate(res.cols["id"].tolist()):
        if (res.cols["status"][i] >= sh.FINAL) != attempts:
            continue
        out.setdefault(f"{tid:016x}", []).append(
            (sh.STATUSES[res.cols["status"][i]], int(res.cols["attempt"][i]), metas[i]))
    return out


def _run(campaign, **kw):
    kw.setdefault("quiet", True)
    return run_campaign(load_campaign(campaign), **kw)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    campaign = write_campaign(tmp_path_factory.mktemp("ref"))
    rep = _run(campaign, workers=2)
    assert rep.ran == 21 and rep.counts["ok"] == 21
    return campaign, cube_of(campaign)


def test_local_run_gives_a_complete_cube(reference):
    campaign, cube = reference
    assert dict(cube.sizes) == {"U": 6, "zeta2": 3}
    assert (cube.status.values == "ok").all()
    # v_s is the U = 0 run of the same particle; v_n / |v_s| is -1 at U -> 0
    assert np.all(cube.v_s.values < 0)
    np.testing.assert_allclose(cube.v_n_over_v_s, cube.v_n / abs(cube.v_s))
    assert cube.v_n.attrs["units"] and cube.v_n.attrs["long_name"]
    assert cube.U.attrs["sets"] == "shaking.amplitude"
    # every result carries the provenance of the process that computed it
    res = store.read(campaign.parent / "out")
    assert len(res.done_ids) == 21 and res.code_hashes == [codeversion.code_hash()]
    prov = res.provenance(0)
    for key in ("git_hash", "library_versions", "host", "code_version", "mpi_library",
                "code_hash"):
        assert key in prov, key
    assert prov["mpi_library"] == "none (not under MPI)"  # local workers
    assert res.meta(np.array([0]))[0]["protocol"]["method"] == "closed-form"


def test_in_process_run_matches_the_pool(reference, tmp_path):
    campaign = write_campaign(tmp_path)
    _run(campaign, workers=0)
    assert_same_cube(cube_of(campaign), reference[1])


def test_resume_runs_nothing_twice(tmp_path):
    campaign = write_campaign(tmp_path)
    first = _run(campaign, workers=2, stop_after=10)
    assert first.ran == 10
    second = _run(campaign, workers=2)
    assert second.already_done == 10 and second.ran == 11
    assert _run(campaign, workers=2).ran == 0
    stored = results_by_id(tmp_path / "out")
    assert len(stored) == 21 and all(len(v) == 1 for v in stored.values())  # each once


def test_failures_stay_local(tmp_path, monkeypatch):
    campaign = write_campaign(tmp_path)
    plan = build_plan(load_campaign(campaign))
    us = [v[0] for v in plan.spec.grid.coords()["U"]]
    faults = {"raise": us[0], "exit": us[1], "segv": us[2], "nan": us[3]}
    monkeypatch.setenv(ENV, json.dumps([{"where": {"U": u, "zeta2": 6.0}, "fault": f}
                                        for f, u in faults.items()]))
    rep = _run(campaign, workers=2)
    assert rep.counts == {"ok": 17, "failed": 3, "unstable": 1}
    cube = cube_of(campaign)
    st = {f: str(cube.status.sel(U=u, zeta2=6.0).item()) for f, u in faults.items()}
    assert st == {"raise": "failed", "exit": "failed", "segv": "failed", "nan": "unstable"}
    assert np.isnan(cube.v_n.sel(U=us[3], zeta2=6.0))
    assert (cube.status.values == "ok").sum() == 18 - 4
    stored = results_by_id(tmp_path / "out")
    diag = {}
    for t in plan.stage("shaking"):
        c = dict(t.coords)
        if c["zeta2"] == 6.0 and c["U"] in faults.values():
            (status_, attempt, meta), = stored[t.id]  # one result each
            diag[c["U"]] = (meta["diagnostic"], attempt)
    assert "injected test fault" in diag[faults["raise"]][0]
    assert "exited with status 3" in diag[faults["exit"]][0]
    assert "SIGSEGV" in diag[faults["segv"]][0]
    assert diag[faults["exit"]][1] == 2 and diag[faults["segv"]][1] == 2  # retried once
    # each death is a strike stored as an attempt record (the poison-task count)
    deaths = results_by_id(tmp_path / "out", attempts=True)
    assert sorted(len(v) for v in deaths.values()) == [2, 2]
    assert all(st == "crashed" for v in deaths.values() for st, _, _ in v)
    assert "NaN" in diag[faults["nan"]][0]
    # a failed result is a result: the next run does not repeat it
    monkeypatch.delenv(ENV)
    assert _run(campaign, workers=2).ran == 0


def test_failed_sedimentation_fails_its_dependents(tmp_path, monkeypatch):
    campaign = write_campaign(tmp_path)
    monkeypatch.setenv(ENV, json.dumps([{"stage": "sedimentation", "where": {"zeta2": 10.0},
                                         "fault": "raise"}]))
    rep = _run(campaign, workers=2)
    assert rep.counts["failed"] == 7  # the U = 0 run and the six tasks that need its v_s
    cube = cube_of(campaign)
    assert (cube.status.sel(zeta2=10.0).values == "failed").all()
    assert (cube.status.sel(zeta2=2.0).values == "ok").all()


def test_missing_tasks_merge_as_pending_and_stale_results_are_reported(tmp_path):
    campaign = write_campaign(tmp_path)
    _run(campaign, workers=2, stop_after=8)
    cube = cube_of(campaign)
    pending = cube.status.values == "pending"
    assert pending.sum() == 21 - 8 and np.isnan(cube.v_n.values[pending]).all()
    assert cube.attrs["complete"] == 0
    changed = write_campaign(tmp_path, SMALL.replace('"gravity.g" = 1.0', '"gravity.g" = 2.0'))
    st = status(load_campaign(changed))
    assert st["stale_results"] == 8 and st["stages"]["shaking"]["pending"] == 18


def test_shards_partition_the_pending_tasks(reference, tmp_path):
    """The sedimentation stage runs once (``--stage sedimentation``), never in a shard; the
    shards split the shaking tasks; a shard's status says whether it has anything left."""
    from swimhpc.execution.session import selection_status

    campaign = write_campaign(tmp_path)
    spec = load_campaign(campaign)
    plan = build_plan(spec)
    ids = [t.id for t in plan.stage("shaking")]
    # the shards of a job array are computed in separate processes (on other nodes): another
    # interpreter, with another string-hash seed, must give every task the same shard
    code = ("import json, sys; from swimhpc.execution.session import shard_of; "
            "print(json.dumps([shard_of(i, 3) for i in json.load(sys.stdin)]))")
    other = subprocess.run([SWIMHPC[0], "-c", code], input=json.dumps(ids), text=True,
                           capture_output=True, env=dict(os.environ, PYTHONHASHSEED="12345"),
                           check=True).stdout
    assert json.loads(other) == [shard_of(i, 3) for i in ids]
    assert set(json.loads(other)) == {0, 1, 2}
    # a shard before its dependencies: runs nothing, says why, and is not complete
    rep = _run(campaign, workers=1, shard=(0, 3))
    mine = sum(shard_of(i, 3) == 0 for i in ids)
    assert rep.ran == 0 and rep.to_run == rep.waiting == mine > 0
    assert "wait for a sedimentation result" in rep.line()
    assert selection_status(spec, (0, 3)) | {"campaign": 0} == {
        "campaign": 0, "shard": "0/3", "stage": None, "pending": mine,
        "waiting_for_dependencies": mine, "damaged": 0, "complete": False}
    rep = _run(campaign, workers=1, stage="sedimentation")
    assert rep.ran == 3 and rep.counts["ok"] == 3
    assert selection_status(spec, stage="sedimentation")["complete"]
    for i in range(3):
        assert not selection_status(spec, (i, 3))["complete"]
        rep = _run(campaign, workers=1, shard=(i, 3))
        assert rep.ran == sum(shard_of(t, 3) == i for t in ids) and rep.waiting == 0
        st = selection_status(spec, (i, 3))
        assert st["complete"] and st["pending"] == 0
    st = status(spec)
    assert st["complete"] and st["stages"]["shaking"]["done"] == 18
    assert_same_cube(cube_of(campaign), reference[1])
    r = cli("status", "--json", "--shard", "1/3", str(campaign))
    assert r.returncode == 0 and json.loads(r.stdout)["complete"] is True, r.stderr
    for args, field in ((["--shard", "3/3"], "--shard"), (["--stage", "sedimentatio"],
                                                          "--stage"),
                        (["--stage", "sedimentation", "--shard", "0/2"], "--shard")):
        r = cli("run", *args, str(campaign))
        assert r.returncode == 2 and field in r.stderr, r.stderr


def test_status_json_and_cli(reference, capsys):
    campaign, _ = reference
    r = cli("status", "--json", str(campaign))
    assert r.returncode == 0, r.stderr
    st = json.loads(r.stdout)
    assert st["complete"] is True
    assert st["stages"]["sedimentation"] == {"done": 3, "pending": 0, "failed": 0,
                                             "unstable": 0, "total": 3}
    assert sum(v["done"] for v in st["slices"]["values"]) == 18


def test_sigterm_drains_and_exits_0(tmp_path):
    campaign = write_campaign(tmp_path)
    env = dict(os.environ, **{ENV: json.dumps([{"fault": "sleep:0.3"}])})
    proc = subprocess.Popen(SWIMHPC + ["run", str(campaign), "--workers", "2"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out = tmp_path / "out"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if len(store.read(out).done_ids) >= 4:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 0, stderr
    assert "stopped early" in stdout and "SIGTERM" in stderr
    res = store.read(out)
    assert 4 <= len(res.done_ids) < 21
    assert not res.problems and not list((out / sh.SHARDS).glob("*.rec"))  # all compacted
    assert _run(campaign, workers=2).ran == 21 - len(res.done_ids)
    assert status(load_campaign(campaign))["complete"]


def test_usr1_at_any_moment_never_kills_the_run(tmp_path):
    """USR1 every 20 ms for the whole life of `swimhpc run` from its exec on (start-up with
    USR1 ignored as the templates start ranks, dispatch, drain and interpreter shutdown, where
    CPython would put SIG_DFL back): the run always drains and exits 0, and a second run
    completes the campaign. (Linux: waits for the exec in /proc.)"""
    campaign = write_campaign(tmp_path)
    proc = subprocess.Popen(["bash", "-c", 'trap "" USR1; exec "$@"', "_", *SWIMHPC, "run",
                             str(campaign), "--workers", "2"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    exe = Path(f"/proc/{proc.pid}/exe")
    while "python" not in exe.resolve().name:  # bash has run its trap and exec'd Python
        time.sleep(0.001)
    sent = 0
    end = time.monotonic() + 120
    while proc.poll() is None and time.monotonic() < end:
        proc.send_signal(signal.SIGUSR1)
        sent += 1
        time.sleep(0.02)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 0, f"{proc.returncode} after {sent} signals: {stderr}"
    assert sent > 10
    _run(campaign, workers=2)
    assert status(load_campaign(campaign))["complete"]


def test_early_usr1_drains_before_any_task(tmp_path):
    """A stop signal that arrives while `swimhpc run` is still starting (Slurm's --signal can
    come early) drains the run: exit 0, nothing half-written, and a second run completes.
    The parent ignores USR1 until Python installs its handler, as the Slurm templates do."""
    campaign = write_campaign(tmp_path)
    proc = subprocess.Popen(["bash", "-c", 'trap "" USR1; exec "$@"', "_", *SWIMHPC, "run",
                             str(campaign), "--workers", "2"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    time.sleep(0.5)
    proc.send_signal(signal.SIGUSR1)
    time.sleep(0.5)
    proc.send_signal(signal.SIGUSR1)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0, stderr
    out = tmp_path / "out"
    if out.exists():
        assert not store.read(out).problems
    _run(campaign, workers=2)
    assert status(load_campaign(campaign))["complete"]


def test_started_file_is_written_once_up_and_never_by_a_death_in_start_up(tmp_path):
    """`run --started-file` (what the Slurm templates decide a relaunch by): written once
    the run is up; a process that dies in start-up (the test-only fault before MPI_Init)
    exits non-zero without it, having written nothing."""
    campaign = write_campaign(tmp_path)
    up = tmp_path / "started"
    died = cli("run", str(campaign), "--started-file", str(up), env={
        ENV: json.dumps([{"stage": "startup", "fault": "exit"}])})
    assert died.returncode == 3 and not up.exists(), died.stderr
    assert not (tmp_path / "out").exists()  # nothing written
    proc = cli("run", str(campaign), "--started-file", str(up), "--workers", "1")
    assert proc.returncode == 0, proc.stderr
    assert re.fullmatch(r"started on 1 rank\(s\), pid [0-9]+\n", up.read_text())
    assert status(load_campaign(campaign))["complete"]


def test_plot_writes_pngs_and_crossings(reference, tmp_path):
    campaign, cube = reference
    r = cli("plot", str(campaign.parent / "out" / "cube.nc"), "--out", str(tmp_path / "p"))
    assert r.returncode == 0, r.stderr
    names = sorted(p.name for p in (tmp_path / "p").iterdir())
    assert "small_phase_U_zeta2.png" in names and "small_1d_U.png" in names
    rows = (tmp_path / "p" / "crossings.csv").read_text().splitlines()
    assert rows[0] == "zeta2,U"
    from swimhpc.analysis.phase import crossings

    for row in rows[1:]:
        z, u = map(float, row.split(","))
        line = cube.v_n_over_v_s.sel(zeta2=z)
        assert u in crossings(cube.U.values, line.values)
        i = np.searchsorted(cube.U.values, u)
        assert line.values[i - 1] * line.values[i] <= 0
    assert math.isfinite(float(rows[1].split(",")[1]))


ACCURACY = f"""
[campaign]
name = "accuracy"
scene = "{SMALL.split('scene = "')[1].split('"')[0]}"

[set]
"numerics.method" = "ode"
"shaking.asymmetry" = 0.3
"numerics.stages" = 2

[axes.steps]
key = "numerics.steps_per_half"
values = [8, 32, 128, 512]

[output]
dir = "out"
series = true
"""


def test_accuracy_campaign_with_series(tmp_path):
    campaign = write_campaign(tmp_path, ACCURACY)
    rep = _run(campaign, workers=2)
    assert rep.counts["ok"] == 4  # no axis needs v_s: no sedimentation stage
    cube = cube_of(campaign)
    assert "y_c" in cube and cube.y_c.dims == ("steps", "series_t")
    assert np.isfinite(cube.y_c.values).all()
    assert np.isfinite(cube.v_s.values).all()  # the solver's own v_s (gravity off: 0)
    r = cli("plot", str(campaign.parent / "out" / "cube.nc"), "--out", str(tmp_path / "p"))
    assert r.returncode == 0, r.stderr
    table = (tmp_path / "p" / "accuracy_steps.csv").read_text().splitlines()
    assert table[0] == "steps,v_n,runtime_s,abs_error" and len(table) == 5
    errors = [float(line.split(",")[3]) for line in table[1:]]
    assert errors[-1] == 0.0 and errors[0] > errors[1] > errors[2] > 0  # converges to 512
    assert (tmp_path / "p" / "accuracy_accuracy_steps.png").exists()


def test_retry_failed_runs_failed_tasks_again(tmp_path, monkeypatch, reference):
    campaign = write_campaign(tmp_path)
    monkeypatch.setenv(ENV, json.dumps([{"where": {"zeta2": 2.0}, "fault": "raise"}]))
    assert _run(campaign, workers=2).counts["failed"] == 7
    monkeypatch.delenv(ENV)
    assert _run(campaign, workers=2).ran == 0  # failed is a result
    rep = _run(campaign, workers=2, retry_failed=True)
    assert rep.ran == 7 and rep.counts["ok"] == 7
    assert_same_cube(cube_of(campaign), reference[1])  # the success counts
    stored = results_by_id(tmp_path / "out")  # the failures are kept, not deleted
    assert sum(1 for v in stored.values() if [s for s, _, _ in v] == ["failed", "ok"]) == 7


def test_inline_scene_and_sedimentation_always(tmp_path, reference):
    from swimhpc.scene.load import read_toml
    import tomllib

    scene = read_toml(SMALL.split('scene = "')[1].split('"')[0])
    lines = ["[campaign]", 'name = "inline"', 'sedimentation = "always"', "",
             '[set]', '"effects.gravity" = true', '"gravity.g" = 1.0', "",
             "[axes.zeta2]", 'key = "two_drag.zeta2"', "values = [2.0, 6.0]", "",
             "[output]", 'dir = "out"', ""]
    for section, table in scene.items():
        if isinstance(table, dict):
            lines.append(f"[scene.{section}]")
            lines += [f"{k} = {json.dumps(v)}" for k, v in table.items()]
        else:  # top-level scene keys (solver, name) go before the first table
            lines.insert(0, f"scene.{section} = {json.dumps(table)}")
    text = "\n".join(lines)
    tomllib.loads(text)
    campaign = write_campaign(tmp_path, text)
    plan = build_plan(load_campaign(campaign))
    assert len(plan.stage("sedimentation")) == 2
    _run(campaign, workers=1)
    cube = cube_of(campaign)
    ref = reference[1]
    np.testing.assert_allclose(cube.v_s.values, ref.v_s.isel(U=0).sel(zeta2=[2.0, 6.0]).values)


def test_unimplemented_solver_stops_before_writing(tmp_path, monkeypatch, capsys):
    """A declared shape without its solver coupling stops the run with exit 3 and writes
    nothing; planning it still works. Every declared shape runs now, so the test declares
    one: the lattice Boltzmann solver with only the particle-free fluid implemented (its
    spec replaced in the registry of this process; the CLI runs in process)."""
    import dataclasses

    from _campaign_fixtures import ROOT

    from swimhpc.cli import main
    from swimhpc.scene.registry import SOLVERS

    monkeypatch.setitem(SOLVERS, "lbm", dataclasses.replace(SOLVERS["lbm"],
                                                            implemented=("none",)))
    fluid = (ROOT / "campaigns" / "scenes" / "fluid_lbm.toml").read_text()
    assert '[particle]\nshape = "none"\n' in fluid
    scene = tmp_path / "tetrahedron_lbm.toml"
    scene.write_text(fluid.replace('[particle]\nshape = "none"\n', (
        '[particle]\nshape = "tetrahedron"\norientation = "up"\nbead_radius = 2e-6\n'
        'bond_length = 5e-6\nspring_stiffness = 1e-3\ndensity = 2000.0\n')))
    text = f"""
[campaign]
scene = "{scene}"
[axes.U]
key = "shaking.amplitude"
values = [0.01, 0.02]   # model (= lattice) units: Mach 0.035, 0.07
[output]
dir = "out"
"""
    campaign = write_campaign(tmp_path, text)
    assert main(["run", str(campaign)]) == 3
    assert "not implemented" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
    assert main(["plan", str(campaign)]) == 0
