"""Simple shear between sliding walls (swimhpc.lbm.shear, effects.shear_flow)."""

from __future__ import annotations

import numpy as np
import pytest

import swimhpc
from swimhpc.effects import assemble
from swimhpc.errors import InputError
from swimhpc.lbm.lattice import C
from swimhpc.lbm.run import Simulation

SHEAR = {
    "solver": "lbm", "name": "shear_unit",
    "particle": {"shape": "none"},
    "fluid": {"density": 1.0, "viscosity": 0.0791},
    "shaking": {"amplitude": 0.0, "period": 100.0},
    "shear": {"rate": 1e-3},
    "effects": {"walls": True, "shear_flow": True, "body_force": False},
    "numerics": {"dx": 1.0, "tau": 0.7373, "box_cells": 12, "collision": "mrt",
                 "periods": 3, "transient_periods": 1},
}


def _velocity(state):
    f = state.populations()
    rho = f.sum(0)
    return np.tensordot(C.astype(float), f, axes=([0], [0])) / rho


@pytest.mark.parametrize("collision", ["bgk",   # mrt: 86-108 s of the default suite, CI's slow run
                                       pytest.param("mrt", marks=pytest.mark.slow)])
def test_linear_profile_is_exact(collision):
    """The linear shear profile between the sliding x walls, with the z walls moving at the
    local shear velocity, holds over 300 steps to 1e-5 of the wall speed: halfway
    bounce-back reproduces a linear profile for any tau, and the wall term is first order in
    the wall velocity, so what remains is O(u_w^2) (measured 9e-7 of u_w, in the corners
    where x and z walls meet; 1.4e-7 in the middle plane); the cross-flow u_x, u_z is a
    compressibility effect of order Ma^2 = (u_w/c_s)^2 = 1.1e-4 (measured 9e-5 of u_w).
    Leaving the z walls at rest instead would give errors of order u_w."""
    data = {**SHEAR, "numerics": {**SHEAR["numerics"], "collision": collision}}
    sc = swimhpc.load_scene(data)
    sim = Simulation(sc, assemble(sc))
    sim.advance(300)
    u = _velocity(sim.state)
    nx, ny, nz = sim.state.shape
    x = np.arange(nx, dtype=float)
    want = 1e-3 * (x - (nx - 1) / 2)
    fluid = sim.state.solid == 0
    err = np.abs(u[1] - want[:, None, None])[fluid].max()
    wall_speed = 1e-3 * 12 / 2
    assert err < 1e-5 * wall_speed
    assert np.abs(u[0][fluid]).max() < 2e-4 * wall_speed
    assert np.abs(u[2][fluid]).max() < 2e-4 * wall_speed


def test_shear_needs_walls_and_a_rate():
    data = {**SHEAR, "effects": {**SHEAR["effects"], "walls": False}}
    with pytest.raises(InputError, match="effects.shear_flow"):
        swimhpc.load_scene(data)
    data = {**SHEAR, "shear": {}}
    with pytest.raises(InputError, match="shear.rate"):
        swimhpc.load_scene(data)
