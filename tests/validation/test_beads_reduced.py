"""Reduced models: switching effects off gives the reduced model exactly.

With no hydrodynamic interaction, no Basset force and no gravity, every bead of the
tetrahedron obeys (m + m_f/2) dv/dt = (3/2) m_f du0/dt - zeta_b (v - u0): the beads move
together (the springs stay at rest length) with the analytic single-bead A and phi of
eqs. (def_A), (def_phi) with M -> m + m_f/2, M_f -> 3 m_f/2 (swimhpc.physics.two_drag).
Without added mass and F^(0), M = m and M_f = 0.
"""

from __future__ import annotations

import math

import pytest

import swimhpc
from swimhpc.physics.two_drag import amplitude_phase
from validation.conftest import oscillation_fit, sphere_of

OFF = {"effects.hydrodynamics": "none", "effects.basset": False, "gravity.g": 0.0,
       "numerics.periods": 8, "numerics.transient_periods": 4,
       "output.samples_per_period": 100}


@pytest.mark.parametrize("added_mass", [True, False])
def test_tetrahedron_without_interactions_is_the_single_bead_model(scenes_dir, run_samples,
                                                                   added_mass):
    over = dict(OFF, **{"effects.added_mass": added_mass,
                        "effects.fluid_acceleration": added_mass})
    scene = swimhpc.load_scene(scenes_dir / "tetrahedron_up.toml", over)
    s = run_samples(scene)
    T = scene.shaking["period"]
    sp = sphere_of(scene)
    M, Mf = ((sp["m"] + sp["m_f"] / 2, 1.5 * sp["m_f"]) if added_mass else (sp["m"], 0.0))
    A, phi = amplitude_phase(sp["zeta"], M, Mf, 2 * math.pi / T, scene.shaking["amplitude"])
    amp, phase = oscillation_fit(s["time"], s["y_c"], T, 4 * T)
    assert amp == pytest.approx(float(A), rel=1e-7)
    assert phase == pytest.approx(float(phi), abs=1e-7)
    # the shape does not change: every bond stays at b
    pos = s["positions"]
    d01 = abs(((pos[:, 0] - pos[:, 1]) ** 2).sum(-1) ** 0.5 - scene.particle["bond_length"])
    assert d01.max() < 1e-12


def test_light_apex_keeps_the_tetrahedron_upright(scenes_dir, run_samples):
    """Appendix B: alpha = 0.6 makes bead 0 (the apex) lighter at the same mean density; a
    sedimenting tetrahedron keeps the light bead on top and the centre of mass (mass-weighted)
    lies below the geometric centre."""
    scene = swimhpc.load_scene(scenes_dir / "tetrahedron_up.toml", {
        "particle.bead_density_ratio": 0.6, "shaking.amplitude": 0.0,
        "numerics.periods": 4, "numerics.transient_periods": 2})
    s = run_samples(scene)
    assert s["mass"][0] == pytest.approx(0.6 * s["mass"][1], rel=1e-12)
    assert s["mass"].mean() == pytest.approx(3600.0 * 4 / 3 * math.pi * 1e-3, rel=1e-12)
    pos = s["positions"][-1]
    assert pos[0, 1] > pos[1:, 1].max()
    assert s["y_c"][-1] < pos[:, 1].mean()
