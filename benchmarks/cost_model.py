"""Cost model check: the plan's a-priori prediction of a bead task against its measured wall
time, per history scheme and Oseen separation (tetrahedron, dynamic Oseen + Basset,
dt = 1e-3). Prints scheme, separation, periods, steps, work per step, predicted s, measured s
and measured / predicted. The second of two runs is timed (the first compiles).

    python benchmarks/cost_model.py              # every case
    python benchmarks/cost_model.py graded       # only the cases of one history scheme
"""
import sys
import time

from swimhpc.scene.load import load_scene
from swimhpc.api import simulate
from swimhpc.effects import assemble
from swimhpc.campaign import cost as cm
base = "campaigns/scenes/tetrahedron_up.toml"
rows = []
cases = [
    ("full", "current", 4), ("window", "current", 4), ("exponential", "current", 4),
    ("full", "retarded", 4), ("window", "retarded", 4),
    ("window", "current", 12), ("full", "current", 12),
    # graded: a 1 T window (a tail model: the Oseen sum at every stage) and the whole history
    # (the Oseen sum extrapolated, graded_layout.evaluation_every)
    ("graded", "retarded", 12, 1.0), ("graded", "retarded", 12, 12.0),
]
only = sys.argv[1:]
for hist, sep, periods, *window in cases:
    if only and hist not in only:
        continue
    over = {"numerics.history": hist, "model.oseen_separation": sep, "numerics.periods": periods,
            "numerics.transient_periods": 1, "numerics.dt": 1e-3}
    if window:
        over["numerics.history_window"] = window[0]
    for rep in range(2):
        sc = load_scene(base, over)
        m = assemble(sc)
        t = time.perf_counter(); ds = simulate(sc); dt = time.perf_counter() - t
    pred = cm.a_priori(m.steps, m.cost_per_step)
    rows.append((hist if not window else f"{hist} (window {window[0]:g} T)", sep, periods,
                 m.steps, m.cost_per_step, pred, dt, dt / pred))
    print(*[f"{x:.4g}" if isinstance(x, float) else x for x in rows[-1]], flush=True)
