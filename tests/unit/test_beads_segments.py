"""Runs in segments: integrate [0, m), keep the checkpoint (the non-scratch buffers and the
step), continue in a fresh Run of the same scene: bit-identical to one uninterrupted run
(docs/beads.md, "Segments and checkpoints")."""

from __future__ import annotations

import numpy as np
import pytest

import swimhpc
from swimhpc.beads.run import Run

CASES = {
    # exponential history, dynamic Oseen + Basset, springs, gravity (the full model)
    "tetrahedron exponential": ("tetrahedron_up", {"numerics.periods": 3,
                                                   "numerics.transient_periods": 1,
                                                   "numerics.dt": 1e-3}),
    # window history with its tail mean, retarded co-moving separation, bending
    "ring window retarded": ("ring", {"numerics.periods": 3, "numerics.transient_periods": 1,
                                      "numerics.dt": 1e-3, "numerics.history": "window",
                                      "numerics.history_window": 0.5,
                                      "model.oseen_separation": "retarded-comoving"}),
    # graded history (issue 12): blocks, the far zone from 4 T, a 15 T window with its tail (a
    # window gets a far zone only 128 cap blocks, 10.2 T here, beyond its start:
    # graded_layout.FAR_WINDOW_BLOCKS)
    "tetrahedron graded comoving": ("tetrahedron_up", {
        "numerics.periods": 16, "numerics.transient_periods": 1, "numerics.dt": 5e-4,
        "numerics.history": "graded", "numerics.history_window": 15.0,
        "model.oseen_separation": "retarded-comoving"}),
    # full history of the Basset force with an initial slip (w0 != 0: its jump term)
    "bead full history": ("bead", {"numerics.periods": 3, "numerics.transient_periods": 1,
                                   "numerics.dt": 1e-3, "numerics.history": "full",
                                   "shaking.asymmetry": 0.5}),
}


def _scene(scenes_dir, name):
    shape, over = CASES[name]
    return swimhpc.load_scene(scenes_dir / f"{shape}.toml", over)


@pytest.mark.parametrize("name", list(CASES))
def test_a_continued_run_is_bit_identical(scenes_dir, name):
    scene = _scene(scenes_dir, name)
    whole = Run(scene)
    whole.advance()
    n = whole.n_steps
    cuts = (n // 3, n // 3 + 1, 2 * n // 3 + 7)
    # one Run advanced in pieces
    pieces = Run(scene)
    for cut in cuts:
        pieces.advance(cut)
        assert pieces.step == cut
    pieces.advance()
    # a checkpoint at each cut restored into a fresh Run (its scratch buffers are zeros)
    restored = Run(scene)
    for cut in cuts:
        restored.advance(cut)
        checkpoint = {k: v.copy() for k, v in restored.state().items()}
        restored = Run(scene)
        restored.restore(checkpoint, cut)
    restored.advance()
    for other in (pieces, restored):
        assert other.step == whole.step == n
        for key, value in whole.state().items():
            assert np.array_equal(other.state()[key], value), key
        assert np.array_equal(other.samples()["y_c"], whole.samples()["y_c"])


def test_checkpoint_is_the_non_scratch_buffers(scenes_dir):
    run = Run(_scene(scenes_dir, "ring window retarded"))
    state = set(run.state())
    assert {"positions", "velocities", "basset_history", "oseen_history", "position_history",
            "tail_mean", "initial_slip", "record_time", "record_y_c"} <= state
    assert not state & {"stages", "rhs", "hydro_matrix", "basset_integral", "disturbance"}
    assert state == {b.name for b in run.model.buffers if not b.scratch}


def test_graded_checkpoint_holds_its_blocks_and_far_zone(scenes_dir):
    run = Run(_scene(scenes_dir, "tetrahedron graded comoving"))
    state = set(run.state())
    assert {"oseen_frame", "oseen_blocks", "oseen_past", "oseen_past_t", "oseen_far_sums",
            "oseen_far_centre", "basset_blocks", "basset_far_sums",
            "tail_mean"} <= state
    assert not state & {"oseen_pieces", "oseen_nodes", "oseen_far_moments", "basset_nodes"}


def test_restore_checks_the_buffers(scenes_dir):
    run = Run(_scene(scenes_dir, "bead full history"))
    checkpoint = {k: v.copy() for k, v in run.state().items()}
    with pytest.raises(ValueError, match="checkpoint buffers"):
        run.restore({k: v for k, v in checkpoint.items() if k != "initial_slip"}, 0)
    checkpoint["positions"] = np.zeros((2, 3))
    with pytest.raises(ValueError, match="positions"):
        run.restore(checkpoint, 0)
    with pytest.raises(ValueError, match="until"):
        run.advance(run.n_steps + 1)
