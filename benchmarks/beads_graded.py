"""The graded history (issue 12, ``numerics.history = "graded"``): accuracy against the exact
``window`` sum, cost per step against the current-separation exponential scheme, and the
window convergence of the retarded variants.

    python benchmarks/beads_graded.py cost          # cost ratios, one run (docs/beads.md)
    python benchmarks/beads_graded.py convergence   # v_n and seconds per window, U/v_s = 250
    python benchmarks/beads_graded.py accuracy      # graded vs window, same window, 40 periods
    python benchmarks/beads_graded.py accuracy --periods 3   # the reduced check of the tests
    python benchmarks/beads_graded.py extrapolation  # Oseen sum at every stage vs extrapolated

Scenes: the paper's tetrahedron (▲, rho/rho_f = 15, ``pair`` springs) at U = 4.8 and 7.5
(U/v_s = 160 and 250 with v_s = 0.0300, the 12-period v_s of docs/REPRODUCTION.md) and the
ring at eps = 1, U = 5.1. Costs are CPU seconds of the kernel's thread (on a shared machine
the thread time excludes the waits for a core; ``uptime`` is printed with the figures), per
step, measured after the window has filled, every scheme in the same run.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import beads_common as bc  # noqa: E402

from swimhpc.beads import graded_layout as gl  # noqa: E402
from swimhpc.beads import run as R  # noqa: E402
from swimhpc.observables import fit_window, mean_velocity  # noqa: E402

V_S = 0.0300          # v_s of ▲ at rho/rho_f = 15 over 12 periods (docs/REPRODUCTION.md)
V_S_RING = 0.0269     # v_s of the ring, dynamic Oseen (docs/REPRODUCTION.md, sed_ring_*)
CASES = {
    "tetra160": ("tetrahedron_up", {"shaking.amplitude": 160 * V_S,
                                     "model.spring_convention": "pair"}),
    "tetra250": ("tetrahedron_up", {"shaking.amplitude": 250 * V_S,
                                     "model.spring_convention": "pair"}),
    "tetra500": ("tetrahedron_up", {"shaking.amplitude": 500 * V_S,
                                     "model.spring_convention": "pair"}),
    "ring": ("ring", {"shaking.amplitude": 5.1, "shaking.asymmetry": 1.0}),
}
#: the v_s each case's v_n difference is measured in
UNIT = {"tetra160": V_S, "tetra250": V_S, "tetra500": V_S, "ring": V_S_RING}


def scene(case: str, **over):
    name, base = CASES[case]
    return bc.scene(name, **{k.replace(".", "__"): v for k, v in {**base, **over}.items()})


def v_n(run: R.Run) -> float:
    s = run.samples()
    num, T = run.scene.numerics, run.scene.shaking["period"]
    window = fit_window(T, num["periods"], num["transient_periods"])
    return float(mean_velocity(s["time"], s["y_c"], window, T)["v_n"])


def simulate(sc):
    """(v_n, kernel wall seconds) of a whole run."""
    run = R.Run(sc)
    run.advance()
    return v_n(run), run.kernel_wall_s


def step_cost(sc, start: int, steps: int, repeats: int = 1) -> float:
    """Kernel thread CPU seconds per step over [start, start + steps) (compiled beforehand),
    the least of ``repeats`` runs."""
    best = float("inf")
    for _ in range(repeats):
        run = R.Run(sc)
        run.advance(start)
        t0 = time.thread_time()
        run.advance(start + steps)
        best = min(best, (time.thread_time() - t0) / steps)
    return best


def load() -> str:
    return " ".join(f"{x:.1f}" for x in os.getloadavg())


def cost(args) -> None:
    """Per-step cost at the paper's dt = 2.5e-4 on ▲ U/v_s = 250 (dynamic Oseen + Basset):
    current separation with the exponential scheme (the baseline), the graded scheme with the
    retarded separations and windows 1, 2, 4, 8 T (a tail model: the dynamic Oseen sum at every
    stage) and the whole run (the default: evaluated every ``evaluation_every`` steps and
    extrapolated; and forced to every stage, what the extrapolation saves), the exact window
    scheme at 1 T. Measured over ``--measure`` periods after 9 T (every window filled; the
    window scheme after 2 T, over 1/20 of that)."""
    dt, T = args.dt, 0.4
    spp = int(round(T / dt))
    start, steps = 9 * spp, int(args.measure * spp)
    periods = int((start + steps) / spp) + 1
    base = {"numerics.dt": dt, "numerics.periods": periods, "numerics.transient_periods": 1}
    rows = [("exponential", "current", None, None), ("graded", "current", periods, None)]
    for sep in ("retarded", "retarded-comoving"):
        rows += [("graded", sep, w, None) for w in (1, 2, 4, 8, periods)]
        rows += [("graded", sep, periods, True)]
    rows += [("window", "retarded", 1, None)]
    print(f"# cost per step, ▲ U/v_s = 250, dt = {dt}, after {start} steps, {steps} steps "
          f"measured; load {load()} ({bc.machine()})")
    results = {}
    for scheme, sep, w, every_stage in rows:
        over = {**base, "numerics.history": scheme, "model.oseen_separation": sep}
        if w is not None:
            over["numerics.history_window"] = float(w)
        sc = scene("tetra250", **over)
        R.EVERY_STAGE = every_stage
        try:
            # compile (a one-period run of the same structure), then measure
            R.integrate(sc.replace({"numerics.periods": 1, "numerics.transient_periods": 0}))
            if scheme == "window":
                c = step_cost(sc, 2 * spp, max(spp // 20, steps // 20))
            else:
                c = step_cost(sc, start, steps, args.repeats)
            mode = "-" if scheme != "graded" else (
                "every stage" if R.oseen_every_stage(sc) else "extrapol.")
        finally:
            R.EVERY_STAGE = None
        results[(scheme, sep, w, every_stage)] = (c, mode)
    baseline = results[("exponential", "current", None, None)][0]
    print(f"{'scheme':12s} {'separation':18s} {'window/T':>9s} {'Oseen sum':>12s} "
          f"{'us/step':>9s} {'/ exponential':>14s}")
    for (scheme, sep, w, every_stage), (c, mode) in results.items():
        label = "-" if w is None else ("run" if w == periods else str(w))
        print(f"{scheme:12s} {sep:18s} {label:>9s} {mode:>12s} {c * 1e6:9.1f} "
              f"{c / baseline:14.2f}")
    for sep in ("retarded", "retarded-comoving"):
        ratio = results[("graded", sep, 8, None)][0] / results[("graded", sep, 1, None)][0]
        print(f"graded {sep}: cost per step 8 T / 1 T = {ratio:.2f} (both with a tail model)")
    print(f"load after: {load()}")


def extrapolation(args) -> None:
    """v_n with the graded dynamic Oseen sum at every stage against the extrapolated one
    (every ``graded_layout.evaluation_every`` steps), per case, separation, dt and window."""
    print(f"# every stage vs extrapolated, {args.periods} periods, fit "
          f"{args.transient}-{args.periods}; load {load()}")
    print(f"{'case':10s} {'separation':18s} {'dt':>8s} {'window':>7s} {'every':>5s} "
          f"{'v_n stages':>12s} {'v_n extrap.':>12s} {'diff/v_s':>9s} {'s':>11s}")
    for case in args.cases:
        for sep in args.separations:
            for dt in args.dts:
                for w in args.windows:
                    window = float(args.periods if w == 0 else w)
                    sc = scene(case, **{"numerics.dt": dt, "numerics.periods": args.periods,
                                        "numerics.transient_periods": args.transient,
                                        "numerics.history": "graded",
                                        "numerics.history_window": window,
                                        "model.oseen_separation": sep})
                    got = {}
                    for every_stage in (True, False):
                        R.EVERY_STAGE = every_stage
                        try:
                            got[every_stage] = simulate(sc)
                        finally:
                            R.EVERY_STAGE = None
                    every = gl.evaluation_every(dt, sc.shaking["period"])
                    diff = (got[False][0] - got[True][0]) / UNIT[case]
                    label = "run" if w == 0 else f"{w:g} T"
                    print(f"{case:10s} {sep:18s} {dt:8.2e} {label:>7s} {every:5d} "
                          f"{got[True][0]:12.5e} {got[False][0]:12.5e} {diff:+9.1e} "
                          f"{got[True][1]:5.1f}/{got[False][1]:5.1f}", flush=True)


def convergence(args) -> None:
    """v_n and kernel seconds per window (graded; exact window for the windows <= --exact),
    ▲ U/v_s = 250, dt, 40 periods, fit 10-40."""
    print(f"# window convergence, ▲ U/v_s = 250, pair springs, dt = {args.dt}, "
          f"{args.periods} periods, fit {args.transient}-{args.periods}; load {load()}")
    print(f"{'separation':18s} {'window/T':>9s} {'scheme':8s} {'v_n':>11s} {'v_n/v_s':>8s} "
          f"{'kernel s':>9s}")
    for sep in args.separations:
        for w in args.windows:
            schemes = ["graded"] + (["window"] if w <= args.exact else [])
            for scheme in schemes:
                sc = scene("tetra250", **{"numerics.dt": args.dt, "numerics.periods": args.periods,
                                          "numerics.transient_periods": args.transient,
                                          "numerics.history": scheme,
                                          "numerics.history_window": float(w),
                                          "model.oseen_separation": sep})
                vn, wall = simulate(sc)
                label = "run" if w >= args.periods else f"{w:g}"
                print(f"{sep:18s} {label:>9s} {scheme:8s} {vn:11.4e} {vn / V_S:8.3f} "
                      f"{wall:9.1f}", flush=True)


def accuracy(args) -> None:
    """|v_n(graded) - v_n(window)| / v_s with the same window, per case (v_s: UNIT)."""
    print(f"# graded vs exact window, window {args.window} T, dt = {args.dt}, {args.periods} "
          f"periods, fit {args.transient}-{args.periods}; load {load()}")
    print(f"{'case':10s} {'separation':18s} {'v_n window':>12s} {'v_n graded':>12s} "
          f"{'|diff|/v_s':>10s} {'s window':>9s} {'s graded':>9s}")
    out = []
    for case in args.cases:
        for sep in args.separations:
            got = {}
            for scheme in args.schemes:
                sc = scene(case, **{"numerics.dt": args.dt, "numerics.periods": args.periods,
                                    "numerics.transient_periods": args.transient,
                                    "numerics.history": scheme,
                                    "numerics.history_window": args.window,
                                    "model.oseen_separation": sep})
                got[scheme] = simulate(sc)
            if len(got) < 2:
                (scheme, (vn, wall)), = got.items()
                print(f"{case:10s} {sep:18s} {scheme} only: v_n {vn:12.5e} ({wall:.1f} s)",
                      flush=True)
                continue
            diff = abs(got["graded"][0] - got["window"][0]) / UNIT[case]
            out.append({"case": case, "separation": sep, "diff_over_v_s": diff})
            print(f"{case:10s} {sep:18s} {got['window'][0]:12.5e} {got['graded'][0]:12.5e} "
                  f"{diff:10.1e} {got['window'][1]:9.1f} {got['graded'][1]:9.1f}", flush=True)
    if args.json:
        print(json.dumps(out))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="what", required=True)
    c = sub.add_parser("cost")
    c.add_argument("--dt", type=float, default=2.5e-4)
    c.add_argument("--measure", type=float, default=2.0, help="periods measured")
    c.add_argument("--repeats", type=int, default=3, help="the least of this many runs")
    v = sub.add_parser("convergence")
    v.add_argument("--dt", type=float, default=1e-3)
    v.add_argument("--periods", type=int, default=40)
    v.add_argument("--transient", type=int, default=10)
    v.add_argument("--windows", type=float, nargs="+", default=[0.5, 1, 2, 4, 8, 16, 40])
    v.add_argument("--exact", type=float, default=1.0,
                   help="also run the exact window scheme up to this window")
    v.add_argument("--separations", nargs="+", default=["retarded", "retarded-comoving"])
    x = sub.add_parser("extrapolation")
    x.add_argument("--periods", type=int, default=40)
    x.add_argument("--transient", type=int, default=10)
    x.add_argument("--dts", type=float, nargs="+", default=[1e-3, 5e-4, 2.5e-4])
    x.add_argument("--windows", type=float, nargs="+", default=[0.0],
                   help="windows in periods; 0 = the whole run")
    x.add_argument("--cases", nargs="+", default=["tetra250", "tetra160"])
    x.add_argument("--separations", nargs="+", default=["retarded", "retarded-comoving"])
    a = sub.add_parser("accuracy")
    a.add_argument("--dt", type=float, default=1e-3)
    a.add_argument("--periods", type=int, default=40)
    a.add_argument("--transient", type=int, default=10)
    a.add_argument("--window", type=float, default=1.0)
    a.add_argument("--cases", nargs="+", default=list(CASES))
    a.add_argument("--separations", nargs="+", default=["retarded", "retarded-comoving"])
    a.add_argument("--schemes", nargs="+", default=["window", "graded"])
    a.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    {"cost": cost, "convergence": convergence, "accuracy": accuracy,
     "extrapolation": extrapolation}[args.what](args)


if __name__ == "__main__":
    main()
