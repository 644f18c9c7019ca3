"""The graded history (issue 12) against the exact window sum with the same window, in the
whole solver (dynamic Oseen + Basset + added mass, the retarded separations).

Cases of the issue: the tetrahedron ▲ at rho/rho_f = 15 (``pair`` springs) at U/v_s = 160
and 250 (v_s = 0.0300, the 12-period value of docs/REPRODUCTION.md) and the ring at eps = 1,
U = 5.1 (v_s = 0.0269). Requirement: |v_n(graded) - v_n(window)| <= 2e-3 v_s. The graded sum
differs from the window sum by its block quadrature, the far zone and the extrapolation of the
dynamic Oseen sum to the later Runge-Kutta stages (graded_history docstring); each run prints
its difference. ``benchmarks/beads_graded.py accuracy`` prints the same table.

* default: ▲ U/v_s = 250, both retarded separations, 3 periods (fit 1-3), a 0.5 T window
  (blocks, the straddling block, the Basset far zone with the window and the tail; with a
  tail model the dynamic Oseen sum is evaluated at every stage, run.oseen_every_stage):
  measured 4.8e-4 (retarded) and 5.9e-4 v_s (co-moving). Before the Basset memory had its own
  cover (far zone from 64 intervals) it was 7e-5 and 2.3e-4; with the whole history the new
  cover is as close to ``full`` as the old (1.8e-4 against 2.1e-4 v_s), and against an
  independent quadrature the two covers agree to 1e-4 with and without a window
  (tests/physics/test_graded_history.py); `benchmarks/beads_graded.py basset-cover` prints the
  solver-level figures. Why the window moved the solver's difference is not understood
  (docs/beads.md, "The graded scheme");
* slow: every case, 40 periods (fit 10-40; the ring 20, fit 5-20), a 1 T window (the window
  sums cost 3-15 min each here). Measured: benchmarks/RESULTS.md, "Graded history of the
  retarded kernels".
"""

from __future__ import annotations

import pytest

import swimhpc
from swimhpc.beads.run import Run
from swimhpc.observables import fit_window, mean_velocity

V_S = {"tetrahedron_up": 0.0300, "ring": 0.0269}
CASES = {"tetra160": ("tetrahedron_up", {"shaking.amplitude": 160 * 0.0300,
                                          "model.spring_convention": "pair"}),
         "tetra250": ("tetrahedron_up", {"shaking.amplitude": 250 * 0.0300,
                                          "model.spring_convention": "pair"}),
         "ring": ("ring", {"shaking.amplitude": 5.1, "shaking.asymmetry": 1.0})}


def _v_n(scenes_dir, case, scheme, separation, periods, transient, window):
    shape, over = CASES[case]
    scene = swimhpc.load_scene(scenes_dir / f"{shape}.toml", {
        **over, "numerics.dt": 1e-3, "numerics.periods": periods,
        "numerics.transient_periods": transient, "numerics.history": scheme,
        "numerics.history_window": window, "model.oseen_separation": separation})
    run = Run(scene)
    run.advance()
    s = run.samples()
    T = scene.shaking["period"]
    return mean_velocity(s["time"], s["y_c"], fit_window(T, periods, transient), T)["v_n"]


def _compare(scenes_dir, case, separation, periods, transient, window):
    exact = _v_n(scenes_dir, case, "window", separation, periods, transient, window)
    graded = _v_n(scenes_dir, case, "graded", separation, periods, transient, window)
    diff = abs(graded - exact) / V_S[CASES[case][0]]
    print(f"{case} {separation}, window {window} T, {periods} periods: v_n window {exact:.5e}, "
          f"graded {graded:.5e}, |diff| = {diff:.1e} v_s")
    return diff


@pytest.mark.parametrize("separation", ["retarded", "retarded-comoving"])
def test_graded_matches_the_window_sum_reduced(scenes_dir, separation):
    assert _compare(scenes_dir, "tetra250", separation, 3, 1, 0.5) <= 2e-3


@pytest.mark.slow
@pytest.mark.parametrize("case, separation, periods, transient", [
    ("tetra160", "retarded", 40, 10), ("tetra160", "retarded-comoving", 40, 10),
    ("tetra250", "retarded", 40, 10), ("tetra250", "retarded-comoving", 40, 10),
    ("ring", "retarded", 20, 5)])
def test_graded_matches_the_window_sum(scenes_dir, case, separation, periods, transient):
    """The ring's window sum costs 4.7x the tetrahedron's per step (56 pairs): 20 periods."""
    assert _compare(scenes_dir, case, separation, periods, transient, 1.0) <= 2e-3


def _graded_run(scenes_dir, dt, periods, window, every_stage):
    from swimhpc.beads import run as R

    shape, over = CASES["tetra250"]
    scene = swimhpc.load_scene(scenes_dir / f"{shape}.toml", {
        **over, "numerics.dt": dt, "numerics.periods": periods,
        "numerics.transient_periods": 1, "numerics.history": "graded",
        "numerics.history_window": window, "model.oseen_separation": "retarded"})
    R.EVERY_STAGE = every_stage
    try:
        run = Run(scene)
    finally:
        R.EVERY_STAGE = None
    return scene, run


def test_the_oseen_sum_is_extrapolated_only_without_a_tail(scenes_dir):
    """The rule of run.oseen_every_stage: the whole history evaluates the dynamic Oseen sum
    every ~T/400 (every 4th step at the paper's dt = 2.5e-4) and extrapolates; a window
    shorter than the run (a tail model) evaluates it at every stage."""
    _, whole = _graded_run(scenes_dir, 2.5e-4, 3, 3.0, None)
    g = whole.args[3].oseen.graded
    assert (g.every_stage, g.every) == (False, 4)
    _, windowed = _graded_run(scenes_dir, 2.5e-4, 3, 0.5, None)
    g = windowed.args[3].oseen.graded
    assert (g.every_stage, g.every) == (True, 1)


def test_the_extrapolated_oseen_sum_matches_every_stage(scenes_dir):
    """▲ U/v_s = 250, retarded, the whole history, dt = 1e-3, 3 periods (fit 1-3): v_n with
    the extrapolated dynamic Oseen sum against every stage. Measured 3.2e-6 v_s (40 periods
    and dt = 2.5e-4: benchmarks/beads_graded.py extrapolation); tolerance 1e-4 v_s."""
    got = []
    for every_stage in (True, None):
        scene, run = _graded_run(scenes_dir, 1e-3, 3, 3.0, every_stage)
        run.advance()
        s = run.samples()
        T = scene.shaking["period"]
        got.append(mean_velocity(s["time"], s["y_c"], fit_window(T, 3, 1), T)["v_n"])
    diff = abs(got[1] - got[0]) / V_S["tetrahedron_up"]
    print(f"extrapolated vs every stage: |diff| = {diff:.1e} v_s")
    assert diff <= 1e-4
