"""Hard cases of the capsule on the lattice (issue 11): each stays stable or stops as
``unstable`` with a named diagnostic; bad set-ups are refused before they run."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from swimhpc.errors import InputError
from swimhpc.results import UnstableRun

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "unit"))
from _capsule_scenes import scene, simulation  # noqa: E402

#: the checks a capsule run may stop with
CAPSULE_CHECKS = {"membrane", "volume", "wall_contact", "nan", "mach", "density"}


def run_or_unstable(sc):
    """Run a scene; return (outcome or None, UnstableRun or None)."""
    sim = simulation(sc)
    try:
        sim.run()
    except UnstableRun as err:
        return None, err
    return sim.outcome(), None


def assert_stable_or_named(sc):
    out, err = run_or_unstable(sc)
    if err is not None:
        assert err.check in CAPSULE_CHECKS, err
        assert err.detail
        return err
    assert all(np.isfinite(v) for v in out.scalars.values())
    assert out.scalars["volume_drift"] < sc.numerics["max_volume_drift"]
    return out


@pytest.mark.slow
def test_large_deformation_at_high_amplitude():
    """A soft capsule (Ca ~ 1 against the oscillation) shaken at the Mach limit: it deforms
    strongly; the run either stays within the membrane limits or stops naming the check.
    `slow`: about 2 minutes (the slowest test of the default suite, 2026-12-23 CI durations);
    CI's slow phase runs it."""
    sc = scene(shaking__amplitude=0.1, shaking__period=100.0, effects__body_force=True,
               particle__shear_modulus=1e-4, particle__bending_modulus=0.0,
               numerics__periods=3, numerics__check_every=5)
    result = assert_stable_or_named(sc)
    if not isinstance(result, UnstableRun):
        assert result.scalars["deformation_max"] > 0.05      # it did deform


@pytest.mark.slow      # 118 s of the default suite (CI at 1e375b3): in CI's slow run
def test_janus_alpha_0_05():
    """The softest Janus capsule of the paper's range, shaken: stable, and the soft half
    deforms more than the stiff one would alone."""
    sc = scene(particle__elasticity_ratio=0.05, shaking__amplitude=0.02,
               shaking__period=100.0, effects__body_force=True, numerics__periods=3)
    result = assert_stable_or_named(sc)
    assert not isinstance(result, UnstableRun), result


def test_capsule_close_to_a_wall_stops_naming_the_wall():
    """Nodes within 1.5 cells of a wall (the stencil would spread into the solid layer)."""
    sim = simulation(scene())
    sim.particle.x[:, 0] -= sim.particle.x[:, 0].min() - 1.9
    with pytest.raises(UnstableRun) as err:
        sim.particle.check(sim.state, 1)
    assert err.value.check == "wall_contact"
    assert "x wall" in err.value.detail


def test_box_too_small_for_the_capsule_is_refused():
    with pytest.raises(InputError, match="numerics.box_cells"):
        scene(numerics__box_cells=10)


def test_coarse_mesh_on_a_fine_lattice():
    """42 nodes on R = 8 cells (edges of 4.9 cells, the kernel is 4 cells wide): refused,
    naming the key. Forced (numerics.max_mesh_spacing raised, no volume penalty) the run
    stays stable or stops naming the check; in this oscillating flow the volume drifts by
    7e-5 only (measured): leakage needs a pressure difference across the membrane, which is
    why the guard is the refusal, with the volume check (max_volume_drift) behind it."""
    with pytest.raises(InputError, match="particle.mesh_subdivisions"):
        scene(particle__radius=8.0, particle__mesh_subdivisions=1, numerics__box_cells=22)
    sc = scene(particle__radius=8.0, particle__mesh_subdivisions=1, numerics__box_cells=22,
               numerics__max_mesh_spacing=10.0, effects__volume_penalty=False,
               effects__bending=False, shaking__amplitude=0.02, shaking__period=100.0,
               effects__body_force=True, numerics__periods=4, numerics__max_volume_drift=0.02,
               numerics__check_every=5)
    assert_stable_or_named(sc)


def test_fine_mesh_on_a_coarse_lattice_is_refused():
    """642 nodes on R = 3.2 cells (edges from 0.44 cells): refused, naming the key and the
    limit. Such a mesh ran stably for short runs, but with 642 nodes on R = 4 cells (edges
    from 0.55) the capsule's deformation at U = 0.5 m/s grew by 55 % over 60 periods while
    162 nodes (from 1.10) held it constant (docs/REPRODUCTION.md, "The mesh on the
    lattice"): the guard is the refusal; lowering numerics.min_mesh_spacing accepts it."""
    with pytest.raises(InputError, match="particle.mesh_subdivisions.*min_mesh_spacing"):
        scene(particle__mesh_subdivisions=3)
    assert scene(particle__mesh_subdivisions=3, numerics__min_mesh_spacing=0.4)
    assert scene(particle__mesh_subdivisions=2)                 # edges from 0.88 cells


def test_membrane_stiffness_beyond_the_explicit_limit():
    """The membrane is advanced explicitly with the fluid velocity: a stiffness far beyond
    the stable range (G_s = 50 in lattice units, a node's force exceeds what the fluid can
    carry in one step) blows up, and the run stops naming the membrane (or the fluid)."""
    sc = scene(particle__shear_modulus=50.0, shaking__amplitude=0.01, shaking__period=100.0,
               effects__body_force=True, numerics__periods=2, numerics__check_every=2)
    out, err = run_or_unstable(sc)
    assert err is not None and err.check in CAPSULE_CHECKS, (out, err)


def test_stiff_but_stable_membrane():
    """Just inside the limit (G_s = 0.5): the run stays stable."""
    sc = scene(particle__shear_modulus=0.5, shaking__amplitude=0.01, shaking__period=100.0,
               effects__body_force=True, numerics__periods=2, numerics__check_every=2)
    result = assert_stable_or_named(sc)
    assert not isinstance(result, UnstableRun), result
