"""dt checks of the graded reference model (issue 12): the numbers of docs/REPRODUCTION.md at
the paper's dt = 2.5e-4 against half that step, with the protocol of their campaigns.

* Fig. 3b, ▲ at rho/rho_f = 15 (campaigns/paper/fig3b_graded_up15_{written,pair}_ci.toml):
  v_n/v_s at the two bracket points of each spring convention, each dt normalised by its own
  sedimentation speed (U = 0, same numerics), and the log-linear threshold between them;
* Fig. 10b, the ring at k = 2000, U = 20, eps = 0.8 (fig10b_k2000_graded_ci.toml): v_n at
  T/tau_k = 4.3 and 4.6066, next to the large-T/tau_k edge where v_n changes sign.

    python docs/reproduce_dt_check.py            # about 1 minute once compiled
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import swimhpc
from swimhpc.beads.run import Run
from swimhpc.observables import fit_window, mean_velocity
from swimhpc.scene.derived import derived

SCENES = Path(__file__).resolve().parents[1] / "campaigns" / "scenes"
GRADED = {"numerics.history": "graded", "model.oseen_separation": "retarded"}


def v_n(scene_file: str, over: dict) -> tuple[float, float]:
    """(v_n fitted over periods [transient, periods], kernel seconds) of one run."""
    sc = swimhpc.load_scene(SCENES / scene_file, {**GRADED, **over})
    num, T = sc.numerics, sc.shaking["period"]
    run = Run(sc)
    t0 = time.perf_counter()
    run.advance()
    s = run.samples()
    window = fit_window(T, num["periods"], num["transient_periods"])
    return float(mean_velocity(s["time"], s["y_c"], window, T)["v_n"]), time.perf_counter() - t0


def fig3b() -> None:
    for conv, points in (("as-written", (196.0, 201.0)), ("pair", (162.0, 166.0))):
        for dt in (2.5e-4, 1.25e-4):
            over = {"numerics.dt": dt, "numerics.periods": 40, "numerics.transient_periods": 10,
                    "numerics.history_window": 40.0, "model.spring_convention": conv}
            v_s = abs(v_n("tetrahedron_up.toml", {**over, "shaking.amplitude": 0.0})[0])
            ys = [v_n("tetrahedron_up.toml", {**over, "shaking.amplitude": x * v_s})[0] / v_s
                  for x in points]
            (x1, x2), (y1, y2) = points, ys
            thr = (math.exp(math.log(x1) - math.log(x2 / x1) * y1 / (y2 - y1))
                   if y1 * y2 < 0 else float("nan"))
            print(f"Fig. 3b {conv:10s} dt {dt:.3e}: v_s {v_s:.6f}; v_n/v_s at U/v_s = "
                  f"{x1:g}, {x2:g}: {y1:+.4f}, {y2:+.4f}; threshold {thr:.1f}", flush=True)


def fig10b() -> None:
    base = {"particle.spring_stiffness": 2000.0, "shaking.amplitude": 20.0,
            "shaking.asymmetry": 0.8}
    tau_k = float(derived(swimhpc.load_scene(SCENES / "ring.toml", base))["tau_k"])
    for x, periods, transient in ((4.3, 47, 17), (4.6066, 49, 19)):
        T = x * tau_k
        for n in (round(T / 2.5e-4), 2 * round(T / 2.5e-4)):
            v, wall = v_n("ring.toml", {**base, "shaking.period": T, "numerics.dt": T / n,
                                        "numerics.periods": periods,
                                        "numerics.transient_periods": transient,
                                        "numerics.history_window": float(periods)})
            print(f"Fig. 10b T/tau_k = {x}: dt = T/{n} = {T / n:.4e}: v_n {v:+.5e} "
                  f"({wall:.0f} s)", flush=True)


if __name__ == "__main__":
    fig3b()
    fig10b()
