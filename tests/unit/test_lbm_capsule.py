"""The capsule's coupling to the lattice (swimhpc.lbm.capsule): small runs in lattice units
that check what must hold exactly or to round-off."""

from __future__ import annotations

import numpy as np
import pytest

from swimhpc.errors import InputError
from swimhpc.geometry import icosphere
from swimhpc.lbm import variable_density as vd
from swimhpc.lbm.lattice import C

from _capsule_scenes import scene, simulation  # noqa: E402


def _momentum(state):
    return np.tensordot(C.astype(float), state.populations(), axes=([0], [0]))


def test_capsule_at_rest_stays_at_rest():
    """No drive, no gravity: the reference mesh exerts no force, the fluid stays at rest to
    round-off and the nodes do not move."""
    sim = simulation(scene())
    x0 = sim.particle.x.copy()
    sim.advance(30)
    assert np.abs(sim.particle.x - x0).max() < 1e-14
    assert np.abs(sim.state.u).max() < 1e-15
    mask = sim.particle.mask
    inside = sim.particle.phi.sum()
    vol = icosphere.enclosed_volume(x0, sim.particle.triangles)
    assert abs(inside - vol) < 0.25 * vol
    assert (mask == vd.HALO).sum() > 0


def moving_box(sim, u):
    """Set the fluid and the capsule's inside to the uniform velocity ``u`` (lattice units)."""
    from swimhpc.lbm.stepper import set_equilibrium
    set_equilibrium(sim.state, 1.0, u)
    vd.set_equilibrium(sim.state.f, sim.particle.phi, sim.particle.contrast, u)


def uniform_translation(U=0.01, steps=200, **over):
    """A periodic box moving uniformly with U (inside: the capsule's momentum rho_c U); the
    mean displacement of the nodes / (U steps), and their spread about the mean / R."""
    sim = simulation(scene(effects__walls=False, numerics__periods=2, **over))
    moving_box(sim, (0.0, U, 0.0))
    x0 = sim.particle.x.copy()
    sim.advance(steps)
    disp = sim.particle.x - x0
    R = sim.scene.particle["radius"]
    return disp[:, 1].mean() / (U * steps), np.abs(disp - disp.mean(axis=0)).max() / R


def test_uniform_flow_carries_the_capsule():
    """Uniform translation is an exact solution of the continuum equations. On the lattice
    the density field's interface is resolved by a few cells, so the capsule's speed is off
    by O(interface width / R): the default field (inside fractions, two binomial passes) is
    within 2 % at R = 3.2 cells (measured -1.2 %; -0.02 % at R = 6.4, the slow validation).
    The velocity near the interface deviates by up to 7 % of U (measured), which the
    membrane resists: the nodes spread by less than 5e-3 R over a travel of 0.6 R (measured
    1.7e-3)."""
    speed, spread = uniform_translation()
    assert speed == pytest.approx(1.0, abs=0.02)
    assert spread < 5e-3


def test_gravity_force_reaches_the_fluid_exactly():
    """In a periodic box the force field carries the capsule's weight minus buoyancy,
    -(rho_c - rho_f) V g with V the mesh volume (internal membrane forces sum to zero), and
    the weight balance of the periodic box (+(rho_c - rho_f) V g spread over every node, in
    the drive) returns it: the fluid's total momentum stays zero to round-off. Without the
    balance it would grow by (rho_c - rho_f) V g per step."""
    from swimhpc.lbm.forcing import BalancedDrive

    g = 1e-5
    sim = simulation(scene(effects__walls=False, effects__gravity=True, gravity__g=g))
    p0 = _momentum(sim.state).sum(axis=(1, 2, 3))
    n = 5
    sim.advance(n)
    p1 = _momentum(sim.state).sum(axis=(1, 2, 3))
    vol = icosphere.enclosed_volume(sim.particle.x, sim.particle.triangles)
    weight = (2.0 - 1.0) * vol * g
    field = sim.state.force_field.sum(axis=(0, 1, 2))
    assert field[1] == pytest.approx(-weight, rel=1e-9)
    assert abs(field[0]) < 1e-12 * weight and abs(field[2]) < 1e-12 * weight
    drive = sim.stepper.drive
    assert isinstance(drive, BalancedDrive)
    assert drive.extra * np.prod(sim.state.shape) == pytest.approx(weight, rel=1e-12)
    assert np.abs(p1 - p0).max() < 1e-9 * weight * n


def test_centroid_series_follow_a_sideways_flow():
    """The x_c, z_c series (the lateral centroid, e.g. migration towards a wall) move with a
    uniform flow (U_x, 0, U_z) = (0.01, 0, -0.005) in a periodic box, and y_c stays put: the
    slopes within 2 % of U (the interface, as in the test above), y_c within 1e-3 cells, and
    the series start at the capsule's initial centre."""
    ux, uz = 0.01, -0.005
    sim = simulation(scene(effects__walls=False, numerics__periods=2))
    moving_box(sim, (ux, 0.0, uz))
    sim.run()
    ser = sim.outcome().series
    t = ser["time"]
    assert np.polyfit(t, ser["x_c"], 1)[0] == pytest.approx(ux, rel=0.02)
    assert np.polyfit(t, ser["z_c"], 1)[0] == pytest.approx(uz, rel=0.02)
    assert np.abs(ser["y_c"] - ser["y_c"][0]).max() < 1e-3
    from swimhpc.lbm.capsule import initial_centre
    start = initial_centre(sim.state.shape)          # dx = 1: lattice coordinates
    assert (ser["x_c"][0], ser["z_c"][0]) == pytest.approx((start[0], start[2]), abs=1e-9)


def _start(flow):
    """A heavy capsule (rho_c = 2 rho_f) shaken with eps = 1 in a periodic box, no gravity:
    its fitted drift over periods 3-6, the capsule's excess lattice mass, the box's and the
    initial momentum (all three at step 0)."""
    sim = simulation(scene(effects__walls=False, effects__body_force=True,
                           shaking__amplitude=0.005, shaking__asymmetry=1.0,
                           numerics__periods=6, numerics__transient_periods=3,
                           model__initial_flow=flow))
    excess = sim.particle.contrast * sim.particle.phi.sum()
    momentum = _momentum(sim.state)[1].sum()
    sim.run()
    return sim.outcome().scalars["v_n"], excess, momentum, sim


def test_momentum_start_leaves_no_mean_flow():
    """Periodic box, no walls, no gravity: the momentum in the frame of u0 is conserved
    exactly (forcing.py: Pi + (rho_c - rho_f) V u0(t) = const), and the relative motion is
    Galilean invariant, so the two starts differ by a boost of the whole box by the momentum
    the "shaken" start puts in too many, contrast * sum(phi) * u0(1/2) / mass. Checked: the
    initial momenta to round-off; the drift difference to 3 % of that boost (measured 1.2 %;
    4 % over periods 1-3: the lattice's Galilean invariance holds to O(Ma^2) and the start's
    near field relaxes); the "momentum" start's own drift below 1 % of it (measured 0.02 %:
    the capsule's nonlinear drift at Re ~ 0.1 is far smaller)."""
    v_shaken, excess, p_shaken, sim = _start("shaken")
    v_moment, _, p_moment, _ = _start("momentum")
    u_half = sim.drive.u0(0.5)
    cells = sim.state.f[0].size
    assert p_shaken == pytest.approx((cells + excess) * u_half, rel=1e-12)
    assert p_moment == pytest.approx(cells * u_half, rel=1e-12)
    boost = excess * u_half / (cells + excess)
    assert v_shaken - v_moment == pytest.approx(boost, rel=0.03)
    assert abs(v_moment) < 0.01 * abs(boost)


def test_capsule_scene_is_refused_when_too_coarse_or_too_close():
    with pytest.raises(InputError, match="particle.radius"):
        scene(particle__radius=2.0)
    with pytest.raises(InputError, match="numerics.box_cells"):
        scene(numerics__box_cells=9)
