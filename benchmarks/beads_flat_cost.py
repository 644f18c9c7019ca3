"""Cost per step with the Markovian (exponential) history as the run grows from 10 to 1000
periods, for the tetrahedron with dynamic Oseen + Basset, against both switched off.

    .venv/bin/python benchmarks/beads_flat_cost.py [--periods 10 100 1000]
"""

from __future__ import annotations

import argparse

from beads_common import machine, scene, timed_cpu


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--periods", type=int, nargs="+", default=[10, 100, 1000])
    ap.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    args = ap.parse_args()
    print(f"# cost per step vs run length ({machine()})")
    print("kernel time per step: wall clock and CPU time of the kernel thread (best of "
          f"{args.repeats}); the ratio is on/off")
    print("| periods | steps | full model us/step (wall / CPU) | HI none + Basset off us/step "
          "(wall / CPU) | ratio wall | ratio CPU |")
    print("|---|---|---|---|---|---|")
    for P in args.periods:
        on = scene("tetrahedron_up", numerics__periods=P, numerics__transient_periods=1,
                   output__samples_per_period=4)
        off = on.replace({"effects.hydrodynamics": "none", "effects.basset": False})
        _, w_on, c_on, steps = timed_cpu(on, args.repeats)
        _, w_off, c_off, _ = timed_cpu(off, args.repeats)
        print(f"| {P} | {steps} | {1e6 * w_on / steps:.2f} / {1e6 * c_on / steps:.2f} | "
              f"{1e6 * w_off / steps:.2f} / {1e6 * c_off / steps:.2f} | {w_on / w_off:.2f} | "
              f"{c_on / c_off:.2f} |", flush=True)


if __name__ == "__main__":
    main()
