"""Threads of local workers: the same small lattice Boltzmann campaign (the capsule of
campaigns/scenes/capsule.toml at R = 4 cells, a few periods per task) run with
``swimhpc run --workers N`` twice in the same run: with the cores shared out among the
workers that run at once (the default, ``swimhpc.execution.local.batch_threads``) and with
every worker running numba's default, all the cores (``NUMBA_NUM_THREADS`` set to the core
count: what every local worker did before). Then the same for a campaign of one task (a lone
task gets every core when shared out). Prints the wall time of each and their ratio.

    .venv/bin/python benchmarks/worker_threads.py [--workers 2] [--tasks 4] [--periods 2]

The kernels are compiled (and cached) by a first, untimed run of one task.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from beads_common import machine  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CAMPAIGN = """
[campaign]
name = "threads"
scene = "{scene}"
sedimentation = "never"
[set]
"numerics.dx" = 2.5e-6
"numerics.tau" = 0.57197
"numerics.box_cells" = 46
"numerics.periods" = {periods}
"numerics.transient_periods" = 0
"shaking.amplitude" = 0.1
[axes.eps]
key = "shaking.asymmetry"
values = {values}
[output]
dir = "{out}"
"""


def run(folder: Path, name: str, tasks: int, periods: int, workers: int,
        threads: int | None) -> float:
    """Wall seconds of ``swimhpc run`` of a fresh campaign of ``tasks`` tasks."""
    path = folder / f"{name}.toml"
    values = [round(-1.0 + 2.0 * k / max(1, tasks - 1), 6) for k in range(tasks)]
    path.write_text(CAMPAIGN.format(scene=ROOT / "campaigns" / "scenes" / "capsule.toml",
                                    periods=periods, values=values, out=f"out_{name}"))
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_NUM_THREADS"}
    if threads is not None:
        env["NUMBA_NUM_THREADS"] = str(threads)
    t0 = time.perf_counter()
    exe = str(Path(sys.executable).with_name("swimhpc"))
    subprocess.run([exe, "run", str(path), "--workers", str(workers)], env=env, check=True,
                   capture_output=True)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--tasks", type=int, default=4)
    ap.add_argument("--periods", type=int, default=2)
    args = ap.parse_args()
    from swimhpc.execution.local import default_workers

    cores = default_workers()
    os.environ.pop("NUMBA_NUM_THREADS", None)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        run(folder, "warm", 1, 1, 1, None)
        t_shared = run(folder, "shared", args.tasks, args.periods, args.workers, None)
        t_all = run(folder, "all", args.tasks, args.periods, args.workers, cores)
        t_one = run(folder, "one", 1, args.periods, args.workers, None)
        t_one_1 = run(folder, "one1", 1, args.periods, args.workers, 1)
    print(f"# worker threads ({machine()}, {cores} cores)")
    print(f"{args.tasks} capsule tasks (R = 4 cells, 46^3, {args.periods} periods each), "
          f"--workers {args.workers}")
    print(f"cores shared out ({max(1, cores // args.workers)} thread(s) per worker while all "
          f"run): {t_shared:.1f} s")
    print(f"every worker on all {cores} cores ({args.workers * cores} threads): {t_all:.1f} s")
    print(f"ratio all / shared: {t_all / t_shared:.2f}")
    print(f"one task, --workers {args.workers}: shared out (all {cores} cores) {t_one:.1f} s, "
          f"one thread {t_one_1:.1f} s, ratio {t_one_1 / t_one:.2f}")


if __name__ == "__main__":
    main()
