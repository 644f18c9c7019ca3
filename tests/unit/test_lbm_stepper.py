"""The LBM time loop: continuation bit for bit, independence of threads and of solid-node
contents, effects that are off own no memory, the particle-free runner end to end."""

from __future__ import annotations

import json

import numba
import numpy as np
import pytest

import swimhpc
from swimhpc.effects import allocate, assemble
from swimhpc.lbm.run import Simulation


def _scene(scenes_dir, **over):
    base = {"numerics.box_cells": 10, "numerics.periods": 4, "numerics.check_every": 50}
    base.update(over)
    return swimhpc.load_scene(scenes_dir / "fluid_lbm.toml", base)


@pytest.mark.parametrize("operator", ["bgk", "mrt"])
def test_stop_and_continue_at_a_period_boundary_is_bit_identical(scenes_dir, operator):
    scene = _scene(scenes_dir, **{"numerics.collision": operator})
    model = assemble(scene)
    whole = Simulation(scene, model)
    whole.run()
    first = Simulation(scene, model)
    first.advance(first.period_steps()[1])          # stop after two of four periods
    buffers, step = first.snapshot()
    assert step == first.period_steps()[1]
    later = Simulation(scene, model)                 # a new process would do the same
    later.restore(buffers, step)
    later.run()
    assert later.state.step == whole.state.step
    done, _ = whole.snapshot()
    for name, arr in later.snapshot()[0].items():
        np.testing.assert_array_equal(arr, done[name], err_msg=name)
    a, b = whole.outcome(), later.outcome()
    assert a.scalars == b.scalars and a.protocol == b.protocol
    np.testing.assert_array_equal(a.series["u_mean"], b.series["u_mean"])


def test_a_task_drained_at_a_boundary_continues_from_its_checkpoint_bit_for_bit(
        scenes_dir, tmp_path, monkeypatch):
    """The campaign layer (swimhpc.solvers.checkpoint, as for the beads): a drain seen at
    the 2nd period boundary saves every declared buffer and the step and stops the task; the
    next run resumes from the file and gives the uninterrupted run's result bit for bit; a
    checkpoint of another scene is moved aside and that run starts over."""
    from swimhpc.api import run_scene
    from swimhpc.lbm.run import SOLVER
    from swimhpc.solvers import checkpoint

    scene = _scene(scenes_dir)
    whole, _, _ = run_scene(scene)
    assert whole.status == "ok", whole.diagnostic
    sim = Simulation(scene, assemble(scene))
    path = tmp_path / "t.ckpt"
    seen = {"n": 0}

    def drain():
        seen["n"] += 1
        return seen["n"] >= 2
    try:
        checkpoint.configure(drain=drain)
        with checkpoint.task(path, "t", scene.hash):
            with pytest.raises(checkpoint.Suspended) as sus:
                run_scene(scene)
    finally:
        checkpoint.configure()
    assert sus.value.step == sim.period_steps()[1] and path.is_file()
    with np.load(path) as data:
        meta = json.loads(bytes(data[checkpoint.META]).decode())
        assert meta["solver"] == SOLVER and meta["total"] == sim.steps
        assert set(data.files) - {checkpoint.META} == set(sim.snapshot()[0])
    starts = []     # the step each advance starts from: the resumed run starts at the file's
    advance = Simulation.advance
    monkeypatch.setattr(Simulation, "advance",
                        lambda self, until: (starts.append(self.state.step),
                                             advance(self, until))[1])
    with checkpoint.task(path, "t", scene.hash) as ckpt:
        cont, _, _ = run_scene(scene)
    monkeypatch.undo()
    assert ckpt.resumed_from == sim.period_steps()[1] == starts[0]
    assert cont.status == "ok" and cont.scalars == whole.scalars
    np.testing.assert_array_equal(cont.series["u_mean"], whole.series["u_mean"])
    # a checkpoint of another scene (another tau): rejected, the task starts over
    other = _scene(scenes_dir, **{"numerics.tau": 0.9})
    try:
        checkpoint.configure(drain=lambda: True)
        with checkpoint.task(path, "t", other.hash):
            with pytest.raises(checkpoint.Suspended):
                run_scene(other)
    finally:
        checkpoint.configure()
    with checkpoint.task(path, "t", scene.hash) as ckpt:
        again, _, _ = run_scene(scene)
    assert ckpt.resumed_from is None and again.scalars == whole.scalars
    assert list((tmp_path / checkpoint.REJECTED).glob("*.ckpt"))


def test_restore_refuses_a_foreign_snapshot(scenes_dir):
    sim = Simulation(_scene(scenes_dir), assemble(_scene(scenes_dir)))
    buffers, step = sim.snapshot()
    buffers.pop("solid")
    with pytest.raises(ValueError, match="differ"):
        sim.restore(buffers, step)


def test_results_do_not_depend_on_the_thread_count(scenes_dir):
    scene = _scene(scenes_dir, **{"numerics.box_cells": 32, "numerics.periods": 1, "numerics.transient_periods": 0,
                                  "shaking.period": 9.08e-7})     # 20 steps, 37k cells
    model = assemble(scene)
    states = []
    before = numba.get_num_threads()
    try:
        for threads in sorted({1, min(2, numba.config.NUMBA_NUM_THREADS)}):
            numba.set_num_threads(threads)
            sim = Simulation(scene, model)
            sim.run()
            states.append(sim.state.current.copy())
    finally:
        numba.set_num_threads(before)
    for s in states[1:]:
        np.testing.assert_array_equal(s, states[0])


def test_fluid_results_ignore_what_the_solid_nodes_hold(scenes_dir):
    """The pre-pass writes every solid slot a fluid node pulls; the rest is never read."""
    scene = _scene(scenes_dir, **{"numerics.periods": 1, "numerics.transient_periods": 0})
    model = assemble(scene)
    clean, dirty = Simulation(scene, model), Simulation(scene, model)
    solid = dirty.state.solid.astype(bool)
    f = dirty.state.f
    rng = np.random.default_rng(0)
    f[:, solid] = rng.standard_normal(f[:, solid].shape) * 1e3
    clean.run()
    dirty.run()
    fluid = ~solid
    np.testing.assert_array_equal(dirty.state.f[:, fluid], clean.state.f[:, fluid])


def test_off_effects_own_no_memory(scenes_dir):
    full = assemble(_scene(scenes_dir))
    bare = assemble(_scene(scenes_dir, **{"effects.walls": False,
                                          "effects.body_force": False}))
    names = {b.name for b in bare.buffers}
    assert names == {"populations_a", "populations_b", "fluid_record"}
    assert {"solid", "wall_links", "wall_force"} <= {b.name for b in full.buffers}
    assert not {"force_field", "rho", "velocity"} & ({b.name for b in full.buffers})
    assert bare.state_bytes < full.state_bytes
    assert bare.cost_per_step < full.cost_per_step
    arrays = allocate(full)
    assert sum(a.nbytes for a in arrays.values()) == full.state_bytes
    # the body-force terms are compiled out when the body force is off
    sim = Simulation(_scene(scenes_dir, **{"effects.body_force": False}),
                     assemble(_scene(scenes_dir, **{"effects.body_force": False})))
    assert sim.stepper._kernel_force(1) is None
    sim = Simulation(_scene(scenes_dir), full)
    assert sim.stepper._kernel_force(1) is not None


def test_periodic_box_without_walls_oscillates_uniformly(scenes_dir):
    scene = _scene(scenes_dir, **{"effects.walls": False})
    ds = swimhpc.simulate(scene)
    assert ds.attrs["status"] == "ok", ds.attrs["diagnostic"]
    assert ds["u_deviation"] < 2e-3 and ds["mass_drift"] < 1e-14
    from swimhpc.variables import TIME_DIM

    assert ds["u_mean"].dims == (TIME_DIM,) and ds[TIME_DIM].size == 4 * 20 + 1


def test_simulate_the_fluid_scene_from_the_command_line(scenes_dir, tmp_path, capsys):
    from swimhpc.cli import main

    out = tmp_path / "fluid.nc"
    assert main(["simulate", str(scenes_dir / "fluid_lbm.toml"), "--json", "-o",
                 str(out)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["status"] == "ok" and summary["u_deviation"] < 1e-3
    import xarray as xr

    with xr.open_dataset(out) as ds:
        assert ds.attrs["status"] == "ok"
        proto = json.loads(ds.attrs["protocol"])
        assert proto["solver"] == "lbm" and proto["steps"] == 800
        assert ds["u_mean"].size == 81


def test_describe_prints_the_lattice(scenes_dir, capsys):
    from swimhpc.cli import main

    assert main(["describe", str(scenes_dir / "fluid_lbm.toml")]) == 0
    text = capsys.readouterr().out
    for word in ("cells = 26 x 24 x 26", "tau = 0.73768", "Mach = ", "Re_box", "St_box",
                 "steps_per_period = 199.99", "populations_a = ", "walls = +",
                 "body_force = +"):
        assert word in text, word
    info = swimhpc.describe(_scene(scenes_dir))
    lattice = next(v for k, v in info["summary"].items() if k.startswith("lattice"))
    assert lattice["U_lattice"] == pytest.approx(0.03, rel=1e-3)
    assert lattice["Mach"] == pytest.approx(0.03 * 1.8 * 3 ** 0.5, rel=1e-3)


def test_a_start_from_rest_keeps_the_offset_in_a_periodic_box(scenes_dir):
    """model.initial_flow = "rest" (swimhpc/lbm/forcing.py): the momentum grows by the same
    F_n from zero, so a box periodic in all directions moves uniformly with u0(t) - u0(1/2)
    for ever. u_deviation (against u0) is then |u0(1/2)| / U (eps + w/2) to the timing's
    O(w^2) (2e-3, the shaken start's tolerance above), and the mean velocity plus u0(1/2)
    is u0 at the samples to the same tolerance; the Mach check counts the offset."""
    from swimhpc.lbm import forcing, units

    scene = _scene(scenes_dir, **{"effects.walls": False, "model.initial_flow": "rest"})
    ds = swimhpc.simulate(scene)
    assert ds.attrs["status"] == "ok", ds.attrs["diagnostic"]
    drive = forcing.drive(scene)
    U, eps = drive.amplitude, scene.shaking["asymmetry"]
    assert float(ds["u_deviation"]) == pytest.approx(abs(drive.u0(0.5)) / U, abs=2e-3)
    t = ds[list(ds["u_mean"].dims)[0]].values / units.lattice_units(scene).dt
    u0 = np.array([drive.u0(x) for x in t])
    shifted = ds["u_mean"].values / units.lattice_units(scene).to_model(1.0, units.VELOCITY)
    assert np.max(np.abs(shifted + drive.u0(0.5) - u0)) < 2e-3 * U
    shaken = _scene(scenes_dir, **{"effects.walls": False})
    assert units.mach(scene) == pytest.approx(units.mach(shaken) * units.peak_factor(eps, eps)
                                              / units.peak_factor(eps))
