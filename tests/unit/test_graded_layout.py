"""The layout of the graded history's dynamic Oseen cover (swimhpc.beads.graded_layout, pure
Python): where the far zone exists."""

from __future__ import annotations

from swimhpc.beads import graded_layout as gl

DT, T = 2.5e-4, 0.4
SPP = 1600                      # steps per period
FAR = 5.5                       # the lab frame's far zone at ▲ U/v_s = 250, in periods


def _far(window_periods: float, run_periods: float) -> int:
    return gl.layout_for(DT, T, int(window_periods * SPP), int(run_periods * SPP), FAR).far


def test_a_window_has_a_far_zone_only_where_it_pays():
    """graded_layout.FAR_WINDOW_BLOCKS: a window shorter than the run gets the far zone only
    if it reaches 128 cap blocks (128 x 128 steps = 10.2 T here) beyond the far zone's start
    (measured break-even ~130 blocks: benchmarks/beads_graded.py far-cost); the whole history
    keeps it from two cap blocks on."""
    cap = 1 << gl.layout_for(DT, T, 40 * SPP, 40 * SPP, FAR).cap_level
    assert cap == 128
    start = int(round(FAR * SPP))
    assert _far(8, 40) == 0                             # 2.5 T beyond: blocks only
    assert _far(15.7, 40) == 0                          # 10.2 T less a few steps
    assert _far(16, 40) == start                        # 10.5 T beyond
    assert _far(40, 40) == start                        # the whole history
    assert _far(8, 8) == start                          # the whole history of a short run
    assert _far(5.5 + 3 * cap / SPP, 40) == 0
    assert gl.layout_for(DT, T, 9000, 9000, FAR).far == 0     # < 2 cap blocks beyond 8800
