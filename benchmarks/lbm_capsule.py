"""Cost of the capsule's work on the lattice relative to the fluid step (issue 11): the
immersed boundary (interpolation + spreading, per marker), each membrane energy, the interior
tracking (inside fractions, smoothing, flags) and gravity, and the variable-density collision
redone at the flagged nodes around the capsule, against the fluid's fused MRT step, all
measured in the same run on the same grid.

    .venv/bin/python benchmarks/lbm_capsule.py [--cells 151] [--subdivisions 3] [--repeat 5]
                                               [--interior]

``--interior`` also prints each kernel of the interior tracking (``Capsule._update_interior``)
on its own: the ray crossings, the inside fractions, the smoothing, the halo flags, the
flagged-node list, the sum and the clearing of phi.

The default is the paper's set-up: a 151^3 box with walls in x and z and a capsule of radius
13.2 cells with 642 nodes (the paper's units). Times are medians of ``--repeat`` runs; the
fluid step is the fused MRT step of :mod:`swimhpc.lbm.stream` with the drive, the force
field and the macroscopic output on (what a capsule run calls: the stepper's kernel,
``stream.step_kernel``), and, as a baseline in the same run, the plain kernel
``stream.fused_step`` (no prefetches) on the same arrays. The last line gives the first call of
the fluid step and of the redo: their compilation when NUMBA_CACHE_DIR is empty. Every figure in
benchmarks/RESULTS.md's capsule section is printed here.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path


sys.path.insert(0, str(Path(__file__).resolve().parent))
from beads_common import machine  # noqa: E402

import swimhpc  # noqa: E402
from swimhpc.effects import assemble  # noqa: E402
from swimhpc.lbm import boxes  # noqa: E402
from swimhpc.lbm import capsule as cap  # noqa: E402
from swimhpc.lbm import collision, ibm, membrane, stream  # noqa: E402
from swimhpc.lbm import variable_density as vd  # noqa: E402
from swimhpc.lbm.run import Simulation  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


#: seconds of the first call of each kernel timed with a name: its compilation on an empty
#: numba cache, its load from the cache otherwise
FIRST_CALL: dict[str, float] = {}


def median_time(fn, repeat: int, inner: int = 1, name: str | None = None) -> float:
    t0 = time.perf_counter()
    fn()                                              # compile / warm up
    if name is not None:
        FIRST_CALL[name] = time.perf_counter() - t0
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        times.append((time.perf_counter() - t0) / inner)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cells", type=int, default=151)
    ap.add_argument("--subdivisions", type=int, default=3)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--interior", action="store_true",
                    help="also time each kernel of the interior tracking")
    args = ap.parse_args()
    scene = swimhpc.load_scene(ROOT / "campaigns" / "scenes" / "capsule.toml", {
        "numerics.box_cells": args.cells, "particle.mesh_subdivisions": args.subdivisions})
    sim = Simulation(scene, assemble(scene))
    st, c = sim.state, sim.particle
    n_nodes = len(c.x)
    threads = os.environ.get("NUMBA_NUM_THREADS", "all")
    load = os.getloadavg()[0]
    print(f"# capsule costs ({machine()}), load {load:.1f}, numba threads {threads}")
    print(f"# grid {st.shape}, {st.layout.cells} cells; capsule R = "
          f"{scene.particle['radius']:.3g} cells, {n_nodes} nodes; repeat {args.repeat}")

    drive = sim.stepper.force(1)
    field = sim.stepper._field
    macro = sim.stepper._macro
    mrt = collision.parameters(scene.numerics)
    rep = args.repeat
    kernel = stream.step_kernel(st.grid)                   # the stepper's kernel
    t_mrt = median_time(lambda: kernel(st.current, st.following, st.grid, mrt,
                                drive, field, macro), rep, name="fluid step (grouped kernel)")
    t_plain = median_time(lambda: stream.fused_step(st.current, st.following, st.grid, mrt,
                                                    drive, field, macro), rep)
    t_vd = median_time(lambda: vd.collide_flagged(
        st.planes[0], st.planes[1], st.layout.pitch, st.shape, c._nodes, c._n_flagged,
        c.vd_par, drive, field, macro), rep, 5, name="variable-density redo")
    shear, bend, vol = c.terms
    parts = {}
    parts["neo-Hookean (membrane)"] = median_time(
        lambda: membrane.membrane_forces(c.x, c.triangles, shear, None, None, c.forces), rep,
        100)
    parts["bending"] = median_time(
        lambda: membrane.membrane_forces(c.x, c.triangles, None, bend, None, c.forces), rep,
        100)
    parts["volume penalty"] = median_time(
        lambda: membrane.membrane_forces(c.x, c.triangles, None, None, vol, c.forces), rep,
        100)
    t_interp = median_time(lambda: ibm.interpolate(st.u, c.x, c.velocity), rep, 100)
    t_spread = median_time(lambda: ibm.spread(c.forces, c.x, c.field), rep, 100)
    parts["IBM interpolation"] = t_interp
    parts["IBM spreading"] = t_spread
    box = cap.box_of(c.x, cap.STENCIL)
    parts["force-field clearing"] = median_time(lambda: boxes.clear_box(c.field, *box), rep, 20)
    parts["gravity on the inside"] = median_time(
        lambda: boxes.add_weighted(c.field, c.phi, *box, 1, 0.0), rep, 20)
    parts["interior (fractions, smoothing, flags)"] = median_time(c._update_interior, rep, 5)
    parts[f"variable density ({c._n_flagged} flagged nodes redone)"] = t_vd
    total = sum(parts.values())

    print()
    print(f"fluid step (MRT, drive + field + macro output; {kernel.__name__}): "
          f"{t_mrt * 1e3:.2f} ms ({st.layout.cells / t_mrt / 1e6:.1f} MLUPS)")
    print(f"the same with the plain kernel (fused_step, no prefetches): {t_plain * 1e3:.2f} ms "
          f"({st.layout.cells / t_plain / 1e6:.1f} MLUPS): {t_plain / t_mrt:.2f}x slower")
    print()
    print("| part | us per step | % of the fluid step |")
    print("|---|---|---|")
    for name, t in parts.items():
        print(f"| {name} | {t * 1e6:.1f} | {100 * t / t_mrt:.2f} |")
    print(f"| **all capsule work** | {total * 1e6:.1f} | **{100 * total / t_mrt:.2f}** |")
    print()
    per_marker = (t_interp + t_spread) / n_nodes
    print(f"IBM interpolation + spreading per marker: {per_marker * 1e6:.2f} us "
          f"(notes: 1.4-2.1 us)")
    print(f"target: all capsule work <= 15 % of a fluid step at {n_nodes} nodes: "
          f"{'met' if total <= 0.15 * t_mrt else 'NOT met'} ({100 * total / t_mrt:.1f} %)")
    print("first calls (compilation on an empty numba cache, else the load from it): "
          + ", ".join(f"{k} {v:.1f} s" for k, v in FIRST_CALL.items()))
    if args.interior:
        interior_parts(c, rep)


def interior_parts(c, rep: int) -> None:
    """Each kernel of ``Capsule._update_interior`` on the capsule's current state."""
    import numpy as np

    from swimhpc.lbm import interior as it

    sub = c.fraction_rays or 1
    box, inner = cap.box_of(c.x, 1 + c.smoothing), cap.box_of(c.x, c.smoothing)
    xs = c.x.copy()
    xs[:, 0] = sub * (c.x[:, 0] + 0.5) - 0.5
    xs[:, 2] = sub * (c.x[:, 2] + 0.5) - 0.5
    lo_x, ncx, lo_z, ncz = it.column_box(xs)
    cross, count = it.RayWork().get(ncx, ncz, it.MAX_CROSSINGS)
    it.crossings(xs, c.triangles, lo_x, lo_z, cross, count)
    phi = np.zeros_like(c.phi)

    def fractions():
        boxes.clear_box3(phi, *box)
        it.fill_fractions(cross, count, lo_x, lo_z, sub, phi, 1.0 / sub ** 2)

    c._update_interior()
    parts = {
        "whole interior update": c._update_interior,
        f"ray crossings ({sub} x {sub} rays per column)": lambda: it.crossings(
            xs, c.triangles, lo_x, lo_z, cross, count),
        "inside fractions (with clearing the box)": fractions,
        "clearing the box of phi": lambda: boxes.clear_box3(phi, *box),
        f"smoothing ({c.smoothing} passes)": lambda: vd.smooth(phi, *inner, c.smoothing,
                                                              c._work),
        "halo flags": lambda: vd.mark_halo(c.mask, c.phi, *box),
        "sum of phi": lambda: boxes.sum_box(c.phi, *box),
        "flagged-node list": lambda: vd.flagged_nodes(c.mask, *box, c._nodes),
    }
    print()
    print(f"interior tracking, box {box}:")
    print()
    print("| kernel | us per step |")
    print("|---|---|")
    for name, fn in parts.items():
        print(f"| {name} | {median_time(fn, rep, 5) * 1e6:.1f} |")


if __name__ == "__main__":
    main()
