"""The effects registry: what is off is neither allocated nor listed as active."""

from __future__ import annotations

import numpy as np
import pytest

import swimhpc
from swimhpc.effects import Buffer, Effect, SolverSpec, allocate, assemble
from swimhpc.scene.registry import SOLVERS


def test_every_solver_declares_its_effects_with_off_forms():
    for spec in SOLVERS.values():
        assert spec.effects, spec.name
        for eff in spec.effects:
            assert eff.off_form and eff.reference and eff.doc
            assert not eff.is_on(eff.off)


@pytest.mark.parametrize("name", ["tetrahedron_up", "ring", "bead", "janus_capsule", "fluid_lbm"])
def test_off_effects_allocate_nothing(scenes_dir, name):
    path = scenes_dir / f"{name}.toml"
    full = assemble(swimhpc.load_scene(path))
    spec = full.solver
    bare = assemble(swimhpc.load_scene(path, {f"effects.{e.name}": e.off
                                              for e in spec.effects}))
    assert bare.active == ()
    assert set(b.name for b in bare.buffers) == set(b.name for b in bare.base)
    assert bare.state_bytes <= full.state_bytes
    if name != "bead":
        assert bare.state_bytes < full.state_bytes or not any(e.buffers for e in full.active)


def test_history_buffers_follow_the_scheme(scenes_dir):
    path = scenes_dir / "tetrahedron_up.toml"
    full = assemble(swimhpc.load_scene(path, {"numerics.history": "full"}))
    expo = assemble(swimhpc.load_scene(path, {"numerics.history": "exponential",
                                              "numerics.history_terms": 8}))
    hist = {b.name: b.shape for b in full.buffers}
    assert hist["basset_history"] == (full.steps + 1, 4, 3)
    assert {b.name: b.shape for b in expo.buffers}["basset_history"] == (8, 4, 3)
    off = assemble(swimhpc.load_scene(path, {"effects.basset": False,
                                             "effects.hydrodynamics": "none"}))
    assert not any("history" in b.name for b in off.buffers)


def test_allocate_gives_exactly_the_declared_buffers(scenes_dir):
    model = assemble(swimhpc.load_scene(scenes_dir / "ring.toml"))
    arrays = allocate(model)
    assert set(arrays) == {b.name for b in model.buffers}
    assert sum(a.nbytes for a in arrays.values()) == model.state_bytes


def test_kernel_key_is_structure_not_numbers(scenes_dir):
    path = scenes_dir / "tetrahedron_up.toml"
    a = assemble(swimhpc.load_scene(path))
    b = assemble(swimhpc.load_scene(path, {"shaking.amplitude": 3.0,
                                           "particle.spring_stiffness": 1e5}))
    c = assemble(swimhpc.load_scene(path, {"effects.hydrodynamics": "rpy"}))
    assert a.key == b.key != c.key


# --- a bead run allocates its declared buffers, only those, and only through allocate -------

#: arrays of the kernel arguments that are parameters computed from the scene, not state
PARAMETER_FIELDS = {"mass", "pairs", "a", "b", "c", "weights", "cp", "cq"}

BEAD_RUNS = {
    # one bare sphere, a long run sampled at every step: a stray recorder would be megabytes
    "bare bead": ("bead", {"effects.basset": False, "effects.gravity": False,
                           "effects.added_mass": False, "effects.fluid_acceleration": False,
                           "numerics.periods": 200, "numerics.transient_periods": 1,
                           "output.samples_per_period": 1600}),
    "bead, positions asked": ("bead", {"effects.basset": False, "numerics.periods": 200,
                                       "numerics.transient_periods": 1,
                                       "output.samples_per_period": 1600,
                                       "output.series": ["positions"]}),
    "full tetrahedron": ("tetrahedron_up", {"numerics.periods": 20,
                                            "numerics.transient_periods": 1,
                                            "output.samples_per_period": 400}),
}


def _arrays(value, path=()):
    """(path, array) of every array in a tree of NamedTuples."""
    import numpy as np

    if isinstance(value, np.ndarray):
        yield path, value
    elif isinstance(value, tuple):
        for name, item in zip(getattr(value, "_fields", range(len(value))), value):
            yield from _arrays(item, path + (name,))


@pytest.mark.parametrize("name", list(BEAD_RUNS))
def test_a_bead_run_allocates_exactly_its_declared_buffers(scenes_dir, name):
    """Counts every byte a run allocates (tracemalloc sees numpy's allocations; numba's own
    runtime counts those of compiled code): preparing a run allocates the declared buffers
    and the scene's parameters, integrating allocates nothing (the compiled step not even an
    argument wrapper: its kernels are borrowing), and every array the kernel gets is a
    declared buffer or a named parameter."""
    import tracemalloc

    from numba.core.runtime import _nrt_python, rtsys

    from swimhpc.beads import declare
    from swimhpc.beads import kernels
    from swimhpc.beads.run import Run

    shape, over = BEAD_RUNS[name]
    scene = swimhpc.load_scene(scenes_dir / f"{shape}.toml", over)
    Run(scene.replace({"numerics.periods": 2})).advance()        # compile or load first
    model = assemble(scene)
    names = {b.name for b in model.buffers}
    assert ("record_positions" in names) == declare.records_positions(scene)
    assert ("record_positions" in names) == (name != "bare bead")
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        run = Run(scene, model)
        prepared = tracemalloc.get_traced_memory()[0] - before
        buffers = {id(a) for a in run.buffers.values()}
        parameters = 0
        for path, array in _arrays(run.args):
            if id(array) not in buffers:
                assert path[-1] in PARAMETER_FIELDS, path
                parameters += array.nbytes
        parameters += sum(a.nbytes for a in run.fit.values() if hasattr(a, "nbytes"))
        assert buffers <= {id(a) for _, a in _arrays(run.args)}   # each one is used
        assert model.state_bytes <= prepared < model.state_bytes + parameters + 32_000
        tracemalloc.reset_peak()
        start = tracemalloc.get_traced_memory()[0]
        _nrt_python.memsys_enable_stats()
        nrt = rtsys.get_allocation_stats().alloc
        run.advance()
        # the step's kernels are borrowing (swimhpc.compiled): numba's runtime neither wraps
        # the argument arrays nor allocates anything (with reference counting it counted one
        # allocation per argument array; an allocation in a borrowing kernel does not compile)
        assert rtsys.get_allocation_stats().alloc - nrt == 0
        assert tracemalloc.get_traced_memory()[1] - start < 16_000
    finally:
        _nrt_python.memsys_disable_stats()
        tracemalloc.stop()
    assert run.step == run.n_steps and np.isfinite(run.samples()["y_c"]).all()


# A toy solver with every feature of the declarations (two-valued and multi-valued effects,
# parameters, buffers that depend on the value, a non-float buffer, costs, base buffers,
# steps), registered for one test at a time.
def _toy_buffers(scene, value):
    n = 3 if value == "wide" else 1
    return (Buffer("toy_state", (n, 2), doc="grows with the value"),
            Buffer("toy_flags", (n,), "int8"))


TOY = SolverSpec(
    name="toy-effects", doc="test", shapes=("bead",),
    effects=(Effect("gravity", "weight", "ref g", "no weight", needs=("gravity.g",)),
             Effect("mode", "a multi-valued effect", "ref m", "off", choices=("off", "narrow",
                                                                               "wide"),
                    off="off", buffers=_toy_buffers, cost=lambda s, v: 2.5 if v == "wide"
                    else 1.5, parameters=("fluid.viscosity",)),
             Effect("drag", "a plain on/off effect", "ref d", "none")),
    sections={}, series=(), runner="tests.no_such_module:run",
    base_buffers=lambda scene: (Buffer("base", (4,), "float32"),),
    steps=lambda scene: 17)

TOY_SCENE = {"solver": "toy-effects",
             "particle": {"shape": "bead", "bead_radius": 0.1, "density": 2.0},
             "fluid": {"density": 1.0, "viscosity": 3.0},
             "shaking": {"amplitude": 1.0, "period": 1.0}, "gravity": {"g": 9.81}}


@pytest.fixture
def toy(monkeypatch):
    from swimhpc.scene import registry

    monkeypatch.setattr(registry, "SOLVERS", dict(registry.SOLVERS))
    return registry.register(TOY)


def test_assemble_lists_active_and_inactive_effects_with_their_parameters(toy):
    model = assemble(swimhpc.load_scene(TOY_SCENE | {"effects": {"gravity": True,
                                                                 "mode": "wide"}}))
    assert [e.name for e in model.active] == ["gravity", "mode"]
    assert model.inactive == ("drag",)
    grav, mode = model.active
    assert (grav.value, grav.doc, grav.reference) == (True, "weight", "ref g")
    assert grav.parameters == {"gravity.g": 9.81} and grav.buffers == ()
    assert mode.value == "wide" and mode.parameters == {"fluid.viscosity": 3.0}
    assert [b.shape for b in mode.buffers] == [(3, 2), (3,)]   # from the effect's value
    assert (grav.cost, mode.cost) == (1.0, 2.5) and model.cost_per_step == 3.5
    assert model.steps == 17 and [b.name for b in model.base] == ["base"]
    assert [b.name for b in model.buffers] == ["base", "toy_state", "toy_flags"]
    assert model.state_bytes == 4 * 4 + 3 * 2 * 8 + 3 * 1
    assert model.key == ("toy-effects", "bead", ("gravity", True), ("mode", "wide"))
    assert model.is_on("mode") and not model.is_on("drag")
    assert model.value("mode") == "wide" and model.value("drag") is False
    with pytest.raises(KeyError):
        model.value("nope")
    narrow = assemble(swimhpc.load_scene(TOY_SCENE | {"effects": {"mode": "narrow"}}))
    assert narrow.inactive == ("gravity", "drag") and narrow.value("gravity") is False
    assert [b.shape for b in narrow.active[0].buffers] == [(1, 2), (1,)]
    assert narrow.key != model.key and narrow.cost_per_step == 1.5


def test_allocate_follows_shapes_and_dtypes(toy):
    model = assemble(swimhpc.load_scene(TOY_SCENE | {"effects": {"mode": "wide"}}))
    arrays = allocate(model)
    assert {k: (a.shape, a.dtype.name) for k, a in arrays.items()} == {
        "base": ((4,), "float32"), "toy_state": ((3, 2), "float64"),
        "toy_flags": ((3,), "int8")}
    assert all(not a.any() for a in arrays.values())
    assert Buffer("x", (2, 5), "int16").nbytes == 20 and Buffer("y", ()).nbytes == 8


def test_effect_fields_and_lookup():
    on_off, multi = TOY.effect("drag"), TOY.effect("mode")
    f = on_off.field()
    assert (f.name, f.type, f.default, f.choices, f.doc) == ("drag", bool, False, None,
                                                             "a plain on/off effect")
    f = multi.field()
    assert (f.name, f.type, f.default, f.choices) == ("mode", str, "off",
                                                     ("off", "narrow", "wide"))
    assert multi.is_on("narrow") and not multi.is_on("off") and on_off.is_on(True)
    with pytest.raises(KeyError):
        TOY.effect("nope")


def test_an_unknown_effect_is_a_key_error_naming_it():
    spec = SOLVERS["two-drag"]
    with pytest.raises(KeyError) as exc:
        spec.effect("no-such-effect")
    assert exc.value.args == ("no-such-effect",)
