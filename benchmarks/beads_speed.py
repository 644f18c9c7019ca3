"""Steps per second of the bead solver for the tetrahedron and the ring, per hydrodynamics and
Basset option (paper's dt, exponential history with 24 terms), the cost of one v_n point of
the full model (50 periods) and the "off costs nothing" ratio.

    .venv/bin/python benchmarks/beads_speed.py [--periods 5]
"""

from __future__ import annotations

import argparse

import numba
import numpy as np

from beads_common import machine, scene, timed


@numba.njit
def bare_drag_rk4(pos, vel, mass, zeta, h, n_steps):
    """The same RK4 loop with only a Stokes drag in still liquid, written by hand: the floor
    for a kernel with every effect but the drag switched off."""
    acc = np.empty_like(vel)
    for _ in range(n_steps):
        k1v = vel.copy()
        for i in range(vel.shape[0]):
            acc[i] = -zeta * vel[i] / mass[i]
        k1a = acc.copy()
        v2 = vel + 0.5 * h * k1a
        for i in range(vel.shape[0]):
            acc[i] = -zeta * v2[i] / mass[i]
        k2a = acc.copy()
        v3 = vel + 0.5 * h * k2a
        for i in range(vel.shape[0]):
            acc[i] = -zeta * v3[i] / mass[i]
        k3a = acc.copy()
        v4 = vel + h * k3a
        for i in range(vel.shape[0]):
            acc[i] = -zeta * v4[i] / mass[i]
        pos += h / 6 * (k1v + 2 * v2 + 2 * v3 + v4)
        vel += h / 6 * (k1a + 2 * k2a + 2 * k3a + acc)
    return pos


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--periods", type=int, default=5)
    args = ap.parse_args()
    P = args.periods
    print(f"# bead solver speed ({machine()}), {P} periods per run")
    print("| shape | hydrodynamics | Basset | steps/s | us/step |")
    print("|---|---|---|---|---|")
    rates = {}
    for shape in ("tetrahedron_up", "ring"):
        for hydro in ("none", "oseen", "rpy", "dynamic-oseen"):
            for basset in (False, True):
                sc = scene(shape, effects__hydrodynamics=hydro, effects__basset=basset,
                           numerics__periods=P, numerics__transient_periods=1)
                _, wall, steps = timed(sc)
                rates[shape, hydro, basset] = steps / wall
                print(f"| {shape} | {hydro} | {'on' if basset else 'off'} | "
                      f"{steps / wall:,.0f} | {1e6 * wall / steps:.1f} |", flush=True)
    sc = scene("tetrahedron_up", numerics__periods=50, numerics__transient_periods=10)
    _, wall, steps = timed(sc)
    print(f"\none v_n point, full tetrahedron model (dynamic Oseen + Basset, exponential, "
          f"dt = 2.5e-4, 50 periods = {steps} steps): {wall:.2f} s")
    # off costs nothing: all effects off but the drag, against a hand-written RK4 drag loop
    sc = scene("tetrahedron_up", effects__hydrodynamics="none", effects__basset=False,
               effects__springs=False, effects__gravity=False, effects__added_mass=False,
               effects__fluid_acceleration=False, shaking__amplitude=0.0, numerics__periods=P,
               numerics__transient_periods=1)
    _, wall_off, steps = timed(sc, repeats=3)
    mass = np.full(4, 15.08)
    pos = np.zeros((4, 3))
    vel = np.ones((4, 3))
    bare_drag_rk4(pos, vel, mass, 188.5, 2.5e-4, 10)
    import time
    best = float("inf")
    for _ in range(3):
        t = time.perf_counter()
        bare_drag_rk4(pos, vel, mass, 188.5, 2.5e-4, steps)
        best = min(best, time.perf_counter() - t)
    print(f"off costs nothing: every effect off but the drag {1e6 * wall_off / steps:.2f} us/step"
          f" vs hand-written RK4 drag loop {1e6 * best / steps:.2f} us/step "
          f"(ratio {wall_off / best:.2f}; the kernel also runs its checks every step)")
    full = rates["tetrahedron_up", "dynamic-oseen", True]
    none = rates["tetrahedron_up", "none", False]
    print(f"tetrahedron: dynamic Oseen + Basset cost {none / full:.2f}x hydrodynamics none + "
          "Basset off per step")


if __name__ == "__main__":
    main()
