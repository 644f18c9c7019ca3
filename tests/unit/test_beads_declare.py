"""The bead solver's declaration: combination rules and the buffers the runner uses."""

from __future__ import annotations

import numpy as np
import pytest

import swimhpc
from swimhpc.beads import declare
from swimhpc.effects import assemble
from swimhpc.errors import SceneError

BAD = [
    ("tetrahedron_up", {"numerics.history": "exponential", "model.oseen_separation": "retarded"},
     "model.oseen_separation", "current separation"),
    ("tetrahedron_up", {"effects.bending": True}, "effects.bending", "only the ring"),
    ("bead", {"effects.springs": True}, "effects.springs", "no springs"),
    ("tetrahedron_up", {"effects.stokes_drag": False}, "effects.basset", "unsteady part"),
    ("tetrahedron_up", {"numerics.transient_periods": 60}, "numerics.transient_periods", "<"),
    ("tetrahedron_up", {"numerics.dt": 0.3}, "numerics.dt", "T/2"),
]


@pytest.mark.parametrize("name, overrides, path, reason", BAD)
def test_bad_combinations_name_the_key(scenes_dir, name, overrides, path, reason):
    with pytest.raises(SceneError) as exc:
        swimhpc.load_scene(scenes_dir / f"{name}.toml", overrides)
    assert exc.value.path == path and reason in exc.value.reason


@pytest.mark.parametrize("scheme, length", [("full", None), ("window", "w"), ("exponential", 7)])
def test_history_buffer_shapes(scenes_dir, scheme, length):
    scene = swimhpc.load_scene(scenes_dir / "tetrahedron_up.toml",
                               {"numerics.history": scheme, "numerics.history_terms": 7,
                                "numerics.history_window": 0.5})
    shapes = {b.name: b.shape for b in assemble(scene).buffers}
    n = {"full": declare.n_steps(scene) + 1, "window": 800 + 1600 + 4, "exponential": 7}[scheme]
    assert shapes["basset_history"] == shapes["oseen_history"] == (n, 4, 3)
    assert ("oseen_samples" in shapes) == (scheme == "exponential")
    assert ("tail_mean" in shapes) == (scheme == "window")


def test_retarded_separation_keeps_positions(scenes_dir):
    scene = swimhpc.load_scene(scenes_dir / "tetrahedron_up.toml",
                               {"numerics.history": "window",
                                "model.oseen_separation": "retarded-comoving"})
    assert "position_history" in {b.name for b in assemble(scene).buffers}


def test_runner_uses_exactly_the_declared_buffers(scenes_dir, monkeypatch):
    """Every array the runner hands to the kernel comes from allocate(model)."""
    from swimhpc.beads import run as beads_run
    from swimhpc import effects

    seen = {}
    real = effects.allocate

    def spy(model):
        arrays = real(model)
        seen.update(arrays)
        return arrays

    monkeypatch.setattr(beads_run, "allocate", spy)
    scene = swimhpc.load_scene(scenes_dir / "bead.toml", {"numerics.periods": 2,
                                                         "numerics.transient_periods": 1})
    beads_run.integrate(scene)
    model = assemble(scene)
    assert set(seen) == {b.name for b in model.buffers}
    assert not any(np.all(seen[name] == 0) for name in ("basset_history", "basset_samples"))
