"""The bead-model numbers README.md states, each at a reduced, stated protocol: a change that
moves one beyond its tolerance fails here.

These test *our* values (the ones the README and docs/REPRODUCTION.md print), not the paper's:
where ours differ from the paper the difference is documented (docs/REPRODUCTION.md) and the
tolerance is about our number. Every protocol starts at rest and fits v_n (slope of a line plus
4 harmonics of T through y_c) over whole periods [transient, periods] (docs/beads.md).

* Sedimentation (U = 0), the protocol of campaigns/paper/sedimentation_ci.toml and
  sedimentation_ring_ci.toml: dt = 1e-3, 30 periods (T = 0.4, t = 12), fit over periods 10-30,
  exponential history (24 terms). Measured (2-core VM): 1-3 s per run once compiled.
  The values move with the protocol (the Basset approach is algebraic: over 12 periods the
  tetrahedron gives 0.0299, not 0.0312), so the protocol is part of the number.
  Tolerance 3e-3 relative: a third of a unit in the last digit the README prints is 1.6e-3
  (3.12e-2); the run itself is deterministic to round-off, so 3e-3 catches any change of the
  model or the numerics and not the summation order of a kernel.
* The rise thresholds of the corner-up tetrahedron at rho/rho_f = 15 (Fig. 3b) that README.md
  quotes (results.json keys fig3b_graded_up15_written / _pair), the protocol of
  campaigns/paper/fig3b_graded_up15_{written,pair}_ci.toml (issue 12): the reference model
  (dynamic Oseen + Basset + added mass, retarded lab-frame separation) with the graded history
  over the whole run, dt = 2.5e-4, 40 periods, fit over periods 10-40; U in units of |v_s| of
  the same numerics at U = 0 (0.031390 at this protocol). A threshold is tested by
  bracketing: v_n < 0 at the lower edge of the tolerance and v_n > 0 at the upper edge.
  Where the numbers come from (the campaigns above, 2026-12-23): as written (force
  4k(r - b)) the sign changes between 196 and 201 (197.6 interpolated), with the pair
  convention (2k(r - b)) between 162 and 166 (165.3). Tested: each +- 3 % (the issue's
  accuracy: edges 191.7 / 203.5 and 160.3 / 170.3). About 15 s per run once compiled (the
  first run compiles the graded kernels, about a minute), 3 runs per threshold, hence
  `slow`. (The reduced window protocol of the earlier README, 0.5 T window, dt = 1e-3,
  12 periods, crossed at 194 and 166: docs/REPRODUCTION.md, "how each moved".)
"""

from __future__ import annotations

import pytest

import swimhpc

SEDIMENTATION = {"shaking.amplitude": 0.0, "shaking.asymmetry": 0.0, "numerics.dt": 1e-3,
                 "numerics.periods": 30, "numerics.transient_periods": 10,
                 "output.series": []}

# (scene, overrides, our v_s, what the README says; the paper's value and our difference)
SED_CASES = [
    ("tetrahedron_up", {}, -3.1193e-2, "3.12e-2; paper 3.1e-2 (+0.6 %)"),
    ("tetrahedron_up", {"particle.density": 1200.0}, -8.9216e-3,
     "8.92e-3; paper 8.9e-3 (+0.2 %)"),
    # the paper's 0.031 is the quasi-steady value: ours reaches it only without the dynamic
    # build-up (next case); with the dynamic Oseen interaction the ring's far pairs (r up to
    # 1.3) build up only as 1 - O(r/sqrt(nu t)), so ours is 13 % below the paper (REPRODUCTION)
    ("ring", {}, -2.6852e-2, "0.0269 (dynamic Oseen); paper 0.031 (-13 %)"),
    ("ring", {"effects.hydrodynamics": "oseen", "effects.basset": False}, -3.0807e-2,
     "0.0308 (steady-Oseen limit, no Basset); paper 0.031 (-0.6 %)"),
]
SED_RTOL = 3e-3


@pytest.mark.parametrize("name, over, ours, readme", SED_CASES,
                         ids=[f"{c[0]}-{c[2]:.3e}" for c in SED_CASES])
def test_sedimentation_speed(scenes_dir, name, over, ours, readme):
    scene = swimhpc.load_scene(scenes_dir / f"{name}.toml", {**SEDIMENTATION, **over})
    ds = swimhpc.simulate(scene)
    assert ds.attrs["status"] == "ok", ds.attrs["diagnostic"]
    assert float(ds.v_n) == pytest.approx(ours, rel=SED_RTOL), readme


RISE = {"numerics.dt": 2.5e-4, "numerics.periods": 40, "numerics.transient_periods": 10,
        "numerics.history": "graded", "numerics.history_window": 40.0,
        "model.oseen_separation": "retarded", "output.series": []}

# (spring convention, our crossing in U/|v_s|, tolerance): see the module docstring
THRESHOLDS = [("as-written", 197.6, 0.03), ("pair", 165.3, 0.03)]


@pytest.mark.slow
@pytest.mark.parametrize("convention, threshold, tol", THRESHOLDS,
                         ids=[t[0] for t in THRESHOLDS])
def test_rise_threshold_of_the_corner_up_tetrahedron(scenes_dir, convention, threshold, tol):
    scene = swimhpc.load_scene(scenes_dir / "tetrahedron_up.toml",
                               {**RISE, "model.spring_convention": convention})
    v_s = float(swimhpc.simulate(scene.replace({"shaking.amplitude": 0.0})).v_n)
    assert v_s == pytest.approx(-0.031390, rel=1e-3)  # the unit of U/v_s at this protocol
    ratio = {}
    for edge in (1 - tol, 1 + tol):
        ds = swimhpc.simulate(scene.replace({"shaking.amplitude": edge * threshold * -v_s}))
        assert ds.attrs["status"] == "ok", ds.attrs["diagnostic"]
        ratio[edge * threshold] = float(ds.v_n) / -v_s
    print(f"{convention}: v_n/|v_s| at U/|v_s| = " +
          ", ".join(f"{u:.1f}: {r:+.4f}" for u, r in ratio.items()))
    (lo, r_lo), (hi, r_hi) = ratio.items()
    assert r_lo < 0 < r_hi, (f"the rise threshold ({convention} springs) left "
                             f"{threshold} +- {tol:.0%}: v_n/|v_s| = {r_lo:+.4f} at {lo:.1f}, "
                             f"{r_hi:+.4f} at {hi:.1f}")
