"""Moving spheres coupled to the lattice Boltzmann fluid (swimhpc.lbm.particles): exact mass
and momentum balance with covering and uncovering, bit-identical continuation, and the
sphere scenes' bookkeeping. Small boxes: a few seconds each."""

from __future__ import annotations

import numpy as np
import pytest

from swimhpc.effects import assemble
from swimhpc.lbm.lattice import C
from swimhpc.lbm.run import Simulation
from swimhpc.scene.load import load_scene

# one sphere of radius 3 cells falling fast (V ~ 0.02 cells per step) through a periodic
# box of 20^3: it covers and uncovers nodes at almost every step
FAST = {"numerics.box_cells": 20, "numerics.radius_cells": 3.0, "gravity.g": 60.0,
        "numerics.periods": 1, "numerics.transient_periods": 0,
        "numerics.radius_calibration": "none"}


def _sim(scenes_dir, name="sphere_lbm.toml", **over):
    scene = load_scene(scenes_dir / name, {**FAST, **over})
    return Simulation(scene, assemble(scene))


def _fluid_momentum(sim) -> np.ndarray:
    """sum over fluid nodes of sum_q c_q h_q of the current post-collision populations."""
    st = sim.state
    h = st.f.reshape(19, -1)[:, st.solid.reshape(-1) == 0].astype(np.float64)
    return C.T.astype(float) @ h.sum(axis=1)


def _sphere_momentum(sim) -> np.ndarray:
    p = sim.particle
    return (p.bodies.mass[:, None] * p.st.velocity).sum(axis=0)


def test_mass_is_conserved_to_round_off_while_the_sphere_moves(scenes_dir):
    """The fluid mass stays constant to 1e-13 (relative) over 600 steps in which the sphere
    moves ~7 cells, destroying and creating ~450 nodes: the bounce-back term adds no mass
    (the discrete surface sums vanish) and the difference between the destroyed and the
    created mass (up to 8 nodes at a time) is spread over the fluid."""
    sim = _sim(scenes_dir)
    m0 = sim.stepper.stats()["mass"]
    y0 = sim.particle.st.position[0, 1]
    events = 0
    for _ in range(600):
        before = sim.state.solid.copy()
        sim.advance(sim.state.step + 1)
        events += int(np.count_nonzero(before != sim.state.solid))
    moved = abs(sim.particle.st.position[0, 1] - y0)
    assert moved > 5.0 and events > 300
    assert abs(sim.stepper.stats()["mass"] / m0 - 1.0) < 1e-13


def test_momentum_of_fluid_and_sphere_is_conserved(scenes_dir):
    """No walls, no shaking, the weight balanced by the uniform force density on fluid and
    sphere (model.weight_balance = 'pressure'): the total momentum of fluid and sphere stays
    zero to round-off while the sphere falls (the momentum exchange, the covered and the
    uncovered nodes move momentum between them exactly)."""
    sim = _sim(scenes_dir)
    scale = 0.0
    for _ in range(6):
        sim.advance(sim.state.step + 100)
        ps = _sphere_momentum(sim)
        scale = max(scale, abs(ps[1]))
        total = _fluid_momentum(sim) + ps
        np.testing.assert_allclose(total, 0.0, atol=1e-11 * scale)
    assert scale > 10.0          # the sphere carries momentum: the balance is not trivial


def test_momentum_balance_with_the_drive(scenes_dir):
    """With the shaking drive (U > 0, no walls) the total momentum grows by exactly the drive
    F_n per unit volume times the fluid nodes and the sphere volume, step by step."""
    sim = _sim(scenes_dir, **{"shaking.amplitude": 2.0, "gravity.g": 6.0})
    p = sim.particle
    prev = _fluid_momentum(sim)[1] + _sphere_momentum(sim)[1]
    for _ in range(200):
        fluid_nodes = float(p.counts[1])
        n = sim.state.step + 1
        sim.advance(n)
        now = _fluid_momentum(sim)[1] + _sphere_momentum(sim)[1]
        expected = sim.drive.force(n) * (fluid_nodes + p.volume)
        assert now - prev == pytest.approx(expected, rel=1e-9, abs=1e-12)
        prev = now


def test_momentum_start_gives_the_sphere_the_liquids_momentum_density(scenes_dir):
    """model.initial_flow = "momentum" (swimhpc/lbm/forcing.py): the sphere starts with the
    momentum rho_f V u0(1/2) of the liquid it displaces, velocity u0(1/2) rho_f / rho_s; the
    "shaken" start gives it the liquid's velocity; the fluid is the same. Exact."""
    over = {"shaking.amplitude": 2.0, "shaking.asymmetry": 1.0}
    shaken = _sim(scenes_dir, **over)
    moment = _sim(scenes_dir, **over, **{"model.initial_flow": "momentum"})
    u_half = shaken.drive.u0(0.5)
    ratio = shaken.particle.bodies.mass[0] / shaken.particle.volume     # rho_s / rho_f = 15
    assert ratio == pytest.approx(15.0)
    assert shaken.particle.st.velocity[0, 1] == u_half != 0.0
    assert moment.particle.st.velocity[0, 1] == pytest.approx(u_half / ratio, rel=1e-15)
    assert _sphere_momentum(moment)[1] == pytest.approx(moment.particle.volume * u_half,
                                                        rel=1e-14)
    np.testing.assert_array_equal(shaken.state.f, moment.state.f)


def test_continuation_is_bit_identical(scenes_dir):
    """Stop after 150 steps, restore into a new simulation, continue: every buffer (fluid and
    spheres) equals that of the uninterrupted run bit for bit (compared in the snapshot's
    form: a population buffer's aligned start depends on its address)."""
    a = _sim(scenes_dir)
    a.advance(150)
    snap, step = a.snapshot()
    a.advance(300)
    b = _sim(scenes_dir)
    b.restore(snap, step)
    b.advance(300)
    sa, sb = a.snapshot()[0], b.snapshot()[0]
    for name, buf in sa.items():
        np.testing.assert_array_equal(buf, sb[name], err_msg=name)


def test_sphere_buffers_are_declared(scenes_dir):
    scene = load_scene(scenes_dir / "sphere_lbm.toml", FAST)
    names = {b.name for b in assemble(scene).buffers}
    assert {"sphere_position", "sphere_velocity", "sphere_orientation", "sphere_omega",
            "sphere_links", "sphere_record", "solid"} <= names
    fluid = load_scene(scenes_dir / "fluid_lbm.toml")
    assert not any(n.startswith("sphere_") for n in (b.name for b in assemble(fluid).buffers))
