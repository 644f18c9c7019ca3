"""Cost per step with the Markovian (exponential) history as the run grows from 10 to 1000
periods, for the tetrahedron with dynamic Oseen + Basset, against both switched off.

    .venv/bin/python benchmarks/beads_flat_cost.py [--periods 10 100 1000]
"""

from __future__ import annotations

import argparse

from beads_common import machine, scene, timed


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--periods", type=int, nargs="+", default=[10, 100, 1000])
    args = ap.parse_args()
    print(f"# cost per step vs run length ({machine()})")
    print("| periods | steps | full model us/step | HI none + Basset off us/step | ratio |")
    print("|---|---|---|---|---|")
    for P in args.periods:
        on = scene("tetrahedron_up", numerics__periods=P, numerics__transient_periods=1,
                   output__samples_per_period=4)
        off = on.replace({"effects.hydrodynamics": "none", "effects.basset": False})
        _, w_on, steps = timed(on)
        _, w_off, _ = timed(off)
        print(f"| {P} | {steps} | {1e6 * w_on / steps:.2f} | {1e6 * w_off / steps:.2f} | "
              f"{w_on / w_off:.2f} |", flush=True)


if __name__ == "__main__":
    main()
