"""The graded history (issue 12) against the exact window sum with the same window, in the
whole solver (dynamic Oseen + Basset + added mass, the retarded separations).

Cases of the issue: the tetrahedron ▲ at rho/rho_f = 15 (``pair`` springs) at U/v_s = 160
and 250 (v_s = 0.0300, the 12-period value of docs/REPRODUCTION.md) and the ring at eps = 1,
U = 5.1 (v_s = 0.0269). Requirement: |v_n(graded) - v_n(window)| <= 2e-3 v_s. The graded sum
differs from the window sum by its block quadrature, the far zone and the extrapolation of the
dynamic Oseen sum to the later Runge-Kutta stages (graded_history docstring); each run prints
its difference. ``benchmarks/beads_graded.py accuracy`` prints the same table.

* default: ▲ U/v_s = 250, both retarded separations, 3 periods (fit 1-3), a 0.5 T window
  (blocks, the straddling block, the Basset far zone with the window and the tail; the
  dynamic Oseen sum extrapolated, run.graded_every_stage): measured 5.3e-5 (retarded) and
  2.2e-4 v_s (co-moving). From the Basset memory's own cover (far zone from 64 intervals) to
  2026-12-24 it was 4.7e-4 and 5.8e-4, first order in dt: at the step where the window first
  filled (n = W + 1) the later stages dropped the window's oldest interval, the first one,
  from the Basset far zone (a missing m_out = 0 case, graded_history._basset_far): an error
  at one step, hence O(h); `benchmarks/beads_graded.py basset-cover`
  prints the solver-level figures;
* slow: every case, 40 periods (fit 10-40; the ring 20, fit 5-20), a 1 T window (the window
  sums cost 3-15 min each here). Measured: benchmarks/RESULTS.md, "Graded history of the
  retarded kernels".
"""

from __future__ import annotations

import math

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


def _fitted_v_n(scene, run, periods, transient):
    """v_n of an advanced run by the solver's protocol (fit over periods transient..periods)."""
    s = run.samples()
    T = scene.shaking["period"]
    return mean_velocity(s["time"], s["y_c"], fit_window(T, periods, transient), T)["v_n"]


def _v_n(scenes_dir, case, scheme, separation, periods, transient, window):
    shape, over = CASES[case]
    scene = swimhpc.load_scene(scenes_dir / f"{shape}.toml", {
        **over, "numerics.dt": 1e-3, "numerics.periods": periods,
        "numerics.transient_periods": transient, "numerics.history": scheme,
        "numerics.history_window": window, "model.oseen_separation": separation})
    run = Run(scene)
    run.advance()
    return _fitted_v_n(scene, run, periods, transient)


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


def test_the_graded_sums_are_not_taken_at_every_stage_by_default(scenes_dir):
    """The rule of run.graded_every_stage: the dynamic Oseen sum is evaluated every ~T/400
    (every 4th step at the paper's dt = 2.5e-4) and extrapolated, the Basset sum is taken at
    stage 0 at every stage offset (rk4: 0, h/2, h), with the whole history and with a window
    shorter than the run (a tail model) alike; EVERY_STAGE = True forces every stage."""
    for window in (3.0, 0.5):
        _, run = _graded_run(scenes_dir, 2.5e-4, 3, window, None)
        eff = run.args[3]
        assert (eff.oseen.graded.every_stage, eff.oseen.graded.every) == (False, 4)
        assert eff.basset.graded.every_stage is False
        assert list(eff.basset.graded.offsets / 2.5e-4) == [0.0, 0.5, 1.0]
        assert list(eff.basset.graded.stage_index) == [0, 1, 1, 2]
    _, forced = _graded_run(scenes_dir, 2.5e-4, 3, 0.5, True)
    eff = forced.args[3]
    assert (eff.oseen.graded.every_stage, eff.oseen.graded.every) == (True, 1)
    assert eff.basset.graded.every_stage is True


@pytest.mark.parametrize("window", [3.0, 0.5])
def test_the_default_sums_match_every_stage(scenes_dir, window):
    """▲ U/v_s = 250, retarded, dt = 1e-3, 3 periods (fit 1-3), the whole history (window 3 T)
    and a 0.5 T window with its tail model: v_n with the default evaluation (the dynamic Oseen
    sum extrapolated, the Basset sum taken at stage 0 at every stage offset) against both
    sums at every stage. Measured 3.2e-6 v_s (the whole history) and 9.4e-6 v_s (0.5 T);
    tolerance 1e-4 v_s. Guarded mistakes: extrapolating the start of the window's oldest
    interval with the rest instead of adding it at each stage (graded_history._stage_tail)
    gave 4.9e-3 v_s; extrapolating the Basset sum too (the default for an hour on
    2026-12-24) gave 6.8e-5 and 2.4e-4 v_s, falling only as h^1.65 (its slip derivative is
    piecewise constant, so the sum is only piecewise smooth in t)."""
    got = []
    for every_stage in (True, None):
        scene, run = _graded_run(scenes_dir, 1e-3, 3, window, every_stage)
        run.advance()
        got.append(_fitted_v_n(scene, run, 3, 1))
    diff = abs(got[1] - got[0]) / V_S["tetrahedron_up"]
    print(f"window {window} T: default vs every stage: |diff| = {diff:.1e} v_s")
    assert diff <= 1e-4


def test_the_lab_frame_far_zone_starts_where_the_displacement_allows(scenes_dir):
    """declare.far_zone_periods: in the lab frame (`retarded`) the far zone starts where the
    liquid's displacement amplitude A = U T (1 + |eps|/2) / (2 pi) is at most
    graded_layout.FAR_EXPANSION sqrt(4 nu s), never before FAR_PERIODS; the co-moving frame
    and the current separation keep FAR_PERIODS. ▲: nu = 100/240, T = 0.4."""
    from swimhpc.beads import declare
    from swimhpc.beads import graded_layout as gl

    nu, T = 100.0 / 240.0, 0.4
    for u_over_v_s in (100, 500):
        U = u_over_v_s * V_S["tetrahedron_up"]
        A = U * T / (2 * math.pi)
        want = max(gl.FAR_PERIODS, (A / gl.FAR_EXPANSION) ** 2 / (4 * nu) / T)
        for sep, expect in (("retarded", want), ("retarded-comoving", gl.FAR_PERIODS),
                            ("current", gl.FAR_PERIODS)):
            scene = swimhpc.load_scene(scenes_dir / "tetrahedron_up.toml", {
                "shaking.amplitude": U, "numerics.history": "graded",
                "model.oseen_separation": sep})
            assert declare.far_zone_periods(scene) == pytest.approx(expect, rel=1e-12)
    assert want > 20  # U/v_s = 500: 21.9 T


def _v_n_far(scenes_dir, u_over_v_s, far_periods, expansion):
    from swimhpc.beads import graded_layout as gl

    saved = gl.FAR_PERIODS, gl.FAR_EXPANSION
    gl.FAR_PERIODS, gl.FAR_EXPANSION = far_periods, expansion
    try:
        scene = swimhpc.load_scene(scenes_dir / "tetrahedron_up.toml", {
            "shaking.amplitude": u_over_v_s * V_S["tetrahedron_up"],
            "model.spring_convention": "pair", "numerics.dt": 1e-3, "numerics.periods": 40,
            "numerics.transient_periods": 10, "numerics.history": "graded",
            "numerics.history_window": 40.0, "model.oseen_separation": "retarded"})
        run = Run(scene)
        run.advance()
    finally:
        gl.FAR_PERIODS, gl.FAR_EXPANSION = saved
    return _fitted_v_n(scene, run, 40, 10)


def test_the_lab_frame_far_zone_is_accurate_at_large_amplitude(scenes_dir):
    """▲ U/v_s = 500 (v_n ~ 14 v_s), retarded, the whole history, dt = 1e-3, 40 periods (fit
    10-40): v_n with the default far zone (from 21.9 T) against blocks over the whole history
    (no far zone). Measured 0.11 v_s (benchmarks/beads_graded.py far-zone); from 4 T, as
    before the displacement rule, it was 1.1 v_s. Tolerance 0.3 v_s (2 % of v_n)."""
    from swimhpc.beads import graded_layout as gl

    default = _v_n_far(scenes_dir, 500, gl.FAR_PERIODS, gl.FAR_EXPANSION)
    none = _v_n_far(scenes_dir, 500, 0.0, math.inf)
    diff = abs(default - none) / V_S["tetrahedron_up"]
    print(f"U/v_s = 500: v_n default far zone {default:.5e}, none {none:.5e}, |diff| = "
          f"{diff:.2e} v_s")
    assert diff <= 0.3
