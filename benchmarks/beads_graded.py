"""The graded history (issue 12, ``numerics.history = "graded"``): accuracy against the exact
``window`` sum, cost per step against the current-separation exponential scheme, and the
window convergence of the retarded variants.

    python benchmarks/beads_graded.py cost          # cost ratios, one run (docs/beads.md)
    python benchmarks/beads_graded.py convergence   # v_n and seconds per window, U/v_s = 250
    python benchmarks/beads_graded.py accuracy      # graded vs window, same window, 40 periods
    python benchmarks/beads_graded.py accuracy --periods 3   # the reduced check of the tests
    python benchmarks/beads_graded.py extrapolation  # both sums at every stage vs the default
    python benchmarks/beads_graded.py parts         # in-kernel microseconds of each part
    python benchmarks/beads_graded.py basset-cover  # the Basset cover vs the exact sums
    python benchmarks/beads_graded.py far-cost      # where a window's far zone pays
    python benchmarks/beads_graded.py cost-rows     # three cost rows, to pair two checkouts

Scenes: the paper's tetrahedron (▲, rho/rho_f = 15, ``pair`` springs) at U = 4.8 and 7.5
(U/v_s = 160 and 250 with v_s = 0.0300, the 12-period v_s of docs/REPRODUCTION.md) and the
ring at eps = 1, U = 5.1. Costs are CPU seconds of the kernel's thread (on a shared machine
the thread time excludes the waits for a core; ``uptime`` is printed with the figures), per
step, measured after the window has filled, every scheme in the same run.
"""

from __future__ import annotations

import argparse
import json
import math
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
    # T/tau_k = 10 (T = 0.3171), the springs as written: at T = 0.4, or with `pair` springs,
    # the beads overlap at U/v_s = 1000 (a cell of phase_tetra_U_T_graded_ci)
    "tetra1000": ("tetrahedron_up", {"shaking.amplitude": 1000 * V_S,
                                      "shaking.period": 0.3170661838}),
    "ring": ("ring", {"shaking.amplitude": 5.1, "shaking.asymmetry": 1.0}),
    "ring20": ("ring", {"shaking.amplitude": 20.0, "shaking.asymmetry": 0.8}),
}
#: the v_s each case's v_n difference is measured in
UNIT = {"tetra160": V_S, "tetra250": V_S, "tetra500": V_S, "tetra1000": V_S, "ring": V_S_RING,
        "ring20": V_S_RING}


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
    retarded separations, windows 1, 2, 4, 8 T (with a tail model) and the whole run (the
    dynamic Oseen sum evaluated every ``evaluation_every`` steps and extrapolated, the default;
    the whole run also forced to every stage, what the extrapolation saves), the exact window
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
                "every stage" if R.graded_every_stage(sc) else "extrapol.")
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
    """v_n with both graded sums at every stage against the default (the dynamic Oseen sum
    every ``graded_layout.evaluation_every`` steps and extrapolated, the Basset sum once per
    step at every stage offset), per case, separation, dt and window."""
    gl.EVAL_FRACTION = args.eval_fraction
    print(f"# every stage vs the default, {args.periods} periods, fit "
          f"{args.transient}-{args.periods}, evaluated about every {args.eval_fraction:g} T; "
          f"load {load()}")
    print(f"{'case':10s} {'separation':18s} {'dt':>8s} {'window':>7s} {'every':>5s} "
          f"{'v_n stages':>12s} {'v_n default':>12s} {'diff/v_s':>9s} {'s':>11s}")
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


def far_zone(args) -> None:
    """v_n of the reference (the whole history; ``--separations``, default the lab frame) with
    the dynamic Oseen far zone from 4 T, from where declare.far_zone_periods puts it (the
    default) and without a far zone (blocks over the whole history), per case and dt;
    differences to the last in v_s."""
    from swimhpc.beads import declare

    print(f"# far zone, {args.periods} periods, fit {args.transient}-"
          f"{args.periods}; load {load()}")
    print(f"{'case':10s} {'separation':18s} {'dt':>8s} {'far zone':>16s} {'v_n':>12s} "
          f"{'diff/v_s':>9s} {'s':>6s}")
    saved = gl.FAR_PERIODS, gl.FAR_EXPANSION
    for case, sep, dt in ((c, p, d) for c in args.cases for p in args.separations
                          for d in args.dts):
        sc = scene(case, **{"numerics.dt": dt, "numerics.periods": args.periods,
                            "numerics.transient_periods": args.transient,
                            "numerics.history": "graded",
                            "numerics.history_window": float(args.periods),
                            "model.oseen_separation": sep})
        got = []
        for label, periods, expansion in (("from 4 T", 4.0, math.inf),
                                          ("default", *saved), ("none", 0.0, math.inf)):
            gl.FAR_PERIODS, gl.FAR_EXPANSION = periods, expansion
            try:
                start = declare.graded_cover(sc).far * dt / sc.shaking["period"]
                v, sec = simulate(sc)
            except R.UnstableRun as exc:
                v, sec = math.nan, math.nan
                print(f"{case} {label}: unstable ({exc})")
            finally:
                gl.FAR_PERIODS, gl.FAR_EXPANSION = saved
            got.append((f"{label} ({start:.1f} T)" if start else label, v, sec))
        for label, v, sec in got:
            print(f"{case:10s} {sep:18s} {dt:8.2e} {label:>16s} {v:12.5e} "
                  f"{(v - got[-1][1]) / UNIT[case]:+9.1e} {sec:6.1f}", flush=True)


def cost_rows(args) -> None:
    """Three rows of ``cost`` (the exponential step, the graded whole history lab frame and
    current separation), for paired comparisons of two checkouts: run it alternately in
    each (``cd other && python benchmarks/beads_graded.py cost-rows``)."""
    dt, spp = 2.5e-4, 1600
    start, steps, periods = 9 * spp, 2 * spp, 12
    base = {"numerics.dt": dt, "numerics.periods": periods, "numerics.transient_periods": 1}
    got = []
    for scheme, sep, w in (("exponential", "current", None), ("graded", "retarded", periods),
                           ("graded", "current", periods)):
        over = {**base, "numerics.history": scheme, "model.oseen_separation": sep}
        if w:
            over["numerics.history_window"] = float(w)
        sc = scene("tetra250", **over)
        R.integrate(sc.replace({"numerics.periods": 1, "numerics.transient_periods": 0}))
        got.append(step_cost(sc, start, steps, args.repeats) * 1e6)
    print(f"{Path(__file__).resolve().parent.parent}: us per step exponential {got[0]:.1f}, "
          f"graded retarded {got[1]:.1f}, graded current {got[2]:.1f}; ratios "
          f"{got[1] / got[0]:.2f} {got[2] / got[0]:.2f}; load {load()}", flush=True)


def far_cost(args) -> None:
    """Cost per step with and without the dynamic Oseen far zone (▲ U/v_s = 250, the paper's
    dt = 2.5e-4; the far zone from declare.far_zone_periods: 5.5 T lab, 4 T co-moving) for
    windows of 8, 12 and 16 T and the whole history of a 12-period run, measured over two
    periods after the window has filled: where a window's far zone starts to pay
    (graded_layout.FAR_WINDOW_BLOCKS, which the default layout applies; here both layouts are
    forced)."""
    from swimhpc.beads import declare

    dt, T = 2.5e-4, 0.4
    spp = int(round(T / dt))
    rows = [("retarded", 8, 12), ("retarded-comoving", 8, 12), ("retarded", 12, 16),
            ("retarded", 16, 20), ("retarded", 12, 12)]
    print(f"# cost per step with / without the far zone, ▲ U/v_s = 250, dt = {dt}; load "
          f"{load()} ({bc.machine()})")
    print(f"{'separation':18s} {'window':>7s} {'run':>4s} {'far from':>9s} {'with':>7s} "
          f"{'without':>8s}  (us per step)")
    saved = gl.FAR_PERIODS, gl.FAR_EXPANSION, gl.FAR_WINDOW_BLOCKS
    for sep, w, periods in rows:
        sc = scene("tetra250", **{"numerics.dt": dt, "numerics.periods": periods,
                                  "numerics.transient_periods": 1, "numerics.history": "graded",
                                  "model.oseen_separation": sep,
                                  "numerics.history_window": float(w)})
        got = []
        for far in (True, False):
            gl.FAR_WINDOW_BLOCKS = 2
            if not far:
                gl.FAR_PERIODS, gl.FAR_EXPANSION = 0.0, math.inf
            try:
                start = declare.graded_cover(sc).far * dt / T
                R.integrate(sc.replace({"numerics.periods": 1,
                                        "numerics.transient_periods": 0}))
                got.append((start, step_cost(sc, (periods - 3) * spp, 2 * spp,
                                             args.repeats)))
            finally:
                gl.FAR_PERIODS, gl.FAR_EXPANSION, gl.FAR_WINDOW_BLOCKS = saved
        label = "run" if w >= periods else f"{w} T"
        print(f"{sep:18s} {label:>7s} {periods:4d} {got[0][0]:7.1f} T {got[0][1] * 1e6:7.1f} "
              f"{got[1][1] * 1e6:8.1f}", flush=True)


def parts(args) -> None:
    """In-kernel microseconds of each part of a graded step (▲ U/v_s = 250, retarded, the
    paper's dt = 2.5e-4, the whole history), each called in a compiled loop on the state after
    10 T: the dynamic Oseen sum (one evaluation) and its node assembly (all beads), far zone
    and pair sums (ns per node and pair), the Basset sum (stage 0: at every stage offset; a
    later stage: its part of the newest interval), the pushes of one step
    (the far zone's also at a step where a cap block enters it)."""
    import numba
    import numpy as np

    from swimhpc.beads import graded_blocks as gb
    from swimhpc.beads import graded_history as gh

    dt, T = 2.5e-4, 0.4
    spp = int(round(T / dt))
    sc = scene("tetra250", **{"numerics.dt": dt, "numerics.periods": 11,
                              "numerics.transient_periods": 1, "numerics.history": "graded",
                              "model.oseen_separation": args.separation,
                              "numerics.history_window": args.window or 11.0})
    run = R.Run(sc)
    run.advance(10 * spp)
    n = run.step
    state, _, _, eff, _ = run.args
    b, o = eff.basset, eff.oseen
    gbas, gos = b.graded, o.graded
    out, tail = np.zeros((4, 3)), np.zeros((4, 3))
    lay = gos.layout
    fb = max(gb.far_boundary(n, lay), n - 1 - lay.window)
    count = gb.cover(n, fb, lay, gos.pieces)
    nq = gh._nodes_of(0, n, 0.0, dt, o.nu, fb, count, gos.pieces, o.samples, gos.frame,
                      gos.blocks, lay, gos.current, gos.here, gos.nodes, gos.scratch)
    def enters(m):  # a cap block enters the far zone at the push of step m
        return gb.far_boundary(m + 1, lay) > gb.far_boundary(m, lay)

    span = range(n, n + 2 * (1 << lay.cap_level))
    crossing = next((m for m in span if enters(m)), None)  # None: no far zone
    plain = next(m for m in span if not enters(m))

    @numba.njit
    def oseen(reps, n, o, g, pos, tail, out):
        for _ in range(reps):
            gh.oseen_sum(n, 0.0, False, dt, 0.0, o.nu, o.rho_f, pos, o.samples, g, 0.0, tail,
                         out)

    @numba.njit
    def nodes(reps, n, o, g, fb, count):
        for _ in range(reps):
            for j in range(4):
                gh._nodes_of(j, n, 0.0, dt, o.nu, fb, count, g.pieces, o.samples, g.frame,
                             g.blocks, g.layout, g.current, g.here, g.nodes, g.scratch)

    @numba.njit
    def pairs(reps, g, nq):
        for _ in range(reps):
            gh._pair_nodes(0.1, 0.2, 0.3, g.nodes, nq, g.table[0], g.table[1])

    @numba.njit
    def far(reps, n, g, out):
        for _ in range(reps):
            gh._far_sum(g.far, g.far.decay, min(n, g.layout.period), g.here, g.current, out,
                        1.0)

    @numba.njit
    def basset(reps, n, b, g, tau, stage, tail, out):
        for _ in range(reps):
            gh.basset_disturbance(n, tau, stage, dt, b.samples, b.initial_slip, g, 0.0, tail,
                                  out)

    @numba.njit
    def push_far(reps, m, o, g):
        for _ in range(reps):
            gh._push_far(m, dt, o.samples, g.frame, g.layout, g.far)

    @numba.njit
    def stage_tail(reps, n, o, g, pos, tail_count, tail, out):
        for _ in range(reps):
            gh._stage_tail(n, 0.5 * dt, dt, 0.0, o.nu, o.rho_f, pos, o.samples, g, tail_count,
                           tail, out)

    @numba.njit
    def push_basset(reps, m, b, g):
        for _ in range(reps):
            gh.push_basset(m, dt, b.samples, g)

    def us(f, *a):
        f(1, *a)
        t0 = time.perf_counter()
        f(args.reps, *a)
        return (time.perf_counter() - t0) / args.reps * 1e6

    # the pushes (last: they change the accumulators) repeat one step
    what = f"a {args.window:g} T window" if args.window else "whole history"
    print(f"# in-kernel µs, ▲ U/v_s = 250, {args.separation}, dt = {dt}, {what}, after 10 T "
          f"(step {n}); {args.reps} calls each; load {load()} ({bc.machine()})")
    print(f"dynamic Oseen sum, one evaluation   {us(oseen, n, o, gos, state.positions, tail, out):8.2f}")
    print(f"  node assembly, all 4 beads        {us(nodes, n, o, gos, fb, count):8.2f}  ({nq} nodes per bead)")
    if gos.far is not None:
        print(f"  far zone                          {us(far, n, gos, out):8.2f}")
    pair = us(pairs, gos, nq)
    print(f"  one pair                          {pair:8.2f}  ({pair / nq * 1e3:.1f} ns per node)")
    print(f"Basset sum, stage 0 / later stage   {us(basset, n, b, gbas, 0.0, 0, tail, out):8.2f} / "
          f"{us(basset, n, b, gbas, 0.5 * dt, 1, tail, out):.2f}  (stage 0: the sums at "
          f"{gbas.offsets.shape[0]} stage offsets)")
    if gos.far is not None:
        print(f"far-zone push, a step / a crossing  {us(push_far, plain, o, gos):8.2f} / "
              f"{us(push_far, crossing, o, gos):.2f}  (a cap block of {1 << lay.cap_level} "
              "intervals enters every that many steps)")
    blay = gbas.layout
    b_cross = next((m for m in range(n, n + 2 * (1 << blay.cap_level))
                    if gb.far_boundary(m + 1, blay) > gb.far_boundary(m, blay)), None)
    b_plain = next(m for m in range(n, n + 2 * (1 << blay.cap_level))
                   if gb.far_boundary(m + 1, blay) == gb.far_boundary(m, blay))
    cross = (f" / {us(push_basset, b_cross, b, gbas):.2f}  (a block of {1 << blay.cap_level} "
             "intervals enters its far zone every that many steps)") if b_cross else ""
    print(f"Basset push, a step / a crossing    {us(push_basset, b_plain, b, gbas):8.2f}{cross}")
    if args.window:
        w = eff.window
        print(f"window edge and tail, one stage     "
              f"{us(stage_tail, n, o, gos, state.positions, w.tail[0, 0, 0], w.tail[2], out):8.2f}")


def basset_cover(args) -> None:
    """The Basset memory's own cover (far zone from graded_layout.BASSET_FAR intervals)
    against the dynamic Oseen cover and against the same cover without a far zone, ▲
    U/v_s = 250, retarded, dt = 1e-3, 3 periods (fit 1-3): v_n minus the exact scheme's
    (``window`` for a 0.5 T window, ``full`` for the whole history), in v_s."""
    from swimhpc.beads import declare

    own = declare.graded_cover
    print(f"# Basset covers, ▲ U/v_s = 250, retarded, dt = 1e-3, 3 periods, fit 1-3; "
          f"load {load()}")
    print(f"{'window':>7s} {'exact':>6s} {'v_n exact':>12s} {'cover':>28s} {'v_n':>12s} "
          f"{'diff/v_s':>9s}")
    for window, exact in ((0.5, "window"), (3.0, "full")):
        over = {"numerics.dt": 1e-3, "numerics.periods": 3, "numerics.transient_periods": 1,
                "model.oseen_separation": "retarded", "numerics.history_window": window}
        ref = simulate(scene("tetra250", **over, **{"numerics.history": exact}))[0]
        far = gl.BASSET_FAR
        for label in ("its own (the solver's)", "own, no far zone", "the dynamic Oseen one"):
            if label == "the dynamic Oseen one":
                declare.graded_cover = lambda sc, which="oseen": own(sc, "oseen")
            gl.BASSET_FAR = 0 if label == "own, no far zone" else far
            try:
                got = simulate(scene("tetra250", **over, **{"numerics.history": "graded"}))[0]
            finally:
                declare.graded_cover, gl.BASSET_FAR = own, far
            print(f"{window:7g} {exact:>6s} {ref:12.5e} {label:>28s} {got:12.5e} "
                  f"{(got - ref) / V_S:+9.1e}", flush=True)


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
    x.add_argument("--eval-fraction", type=float, default=gl.EVAL_FRACTION,
                   help="evaluate the Oseen sum about every this many periods")
    p = sub.add_parser("parts")
    p.add_argument("--reps", type=int, default=2000)
    p.add_argument("--separation", default="retarded")
    p.add_argument("--window", type=float, default=0.0,
                   help="history_window in periods (0: the whole history)")
    sub.add_parser("basset-cover")
    cr = sub.add_parser("cost-rows")
    cr.add_argument("--repeats", type=int, default=3)
    fc = sub.add_parser("far-cost")
    fc.add_argument("--repeats", type=int, default=3)
    z = sub.add_parser("far-zone")
    z.add_argument("--periods", type=int, default=40)
    z.add_argument("--transient", type=int, default=10)
    z.add_argument("--dts", type=float, nargs="+", default=[1e-3])
    z.add_argument("--cases", nargs="+", default=["tetra250", "tetra500", "tetra1000"])
    z.add_argument("--separations", nargs="+", default=["retarded"])
    a = sub.add_parser("accuracy")
    a.add_argument("--dt", type=float, default=1e-3)
    a.add_argument("--periods", type=int, default=40)
    a.add_argument("--transient", type=int, default=10)
    a.add_argument("--window", type=float, default=1.0)
    a.add_argument("--cases", nargs="+", default=["tetra160", "tetra250", "tetra500", "ring"])
    a.add_argument("--separations", nargs="+", default=["retarded", "retarded-comoving"])
    a.add_argument("--schemes", nargs="+", default=["window", "graded"])
    a.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    {"cost": cost, "convergence": convergence, "accuracy": accuracy,
     "extrapolation": extrapolation, "parts": parts,
     "basset-cover": basset_cover, "far-zone": far_zone, "far-cost": far_cost,
     "cost-rows": cost_rows}[args.what](args)


if __name__ == "__main__":
    main()
