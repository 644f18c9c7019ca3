"""Parallel efficiency with task durations varying 100x: longest-first against random order.

    .venv/bin/python benchmarks/campaign_balance.py [--workers 2] [--tasks 40]

Tasks sleep 0.01-1 s (log-uniform, fixed seed), so the figure measures scheduling, not CPU
speed (sleeping tasks are fair on a noisy shared machine). Efficiency = sum of durations /
(workers x makespan). "longest first" gives the scheduler the true durations as predictions;
"random" gives it none (all predictions equal: the order is then by task id, a hash).
"""

from __future__ import annotations

import argparse
import random
import tempfile
import time
from pathlib import Path

from swimhpc.campaign.task import Task
from swimhpc.execution.control import Progress, StopFlag
from swimhpc.execution.local import run_pool
from swimhpc.execution.schedule import Scheduler

FN = "swimhpc.execution.worker:sleep_task"


def makespan(durations, workers: int, predict: bool, outdir: Path) -> float:
    tasks = [Task(f"{random.Random(i).getrandbits(64):016x}", "shaking",
                  (("seconds", d),), "{}", predicted_s=d if predict else 1.0)
             for i, d in enumerate(durations)]
    sched = Scheduler(tasks, {})
    t0 = time.perf_counter()
    run_pool(sched, outdir, workers, StopFlag(), Progress(len(tasks), quiet=True), fn=FN)
    assert len(sched.done) == len(tasks)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--tasks", type=int, default=40)
    args = ap.parse_args()
    rng = random.Random(1)
    durations = [10 ** rng.uniform(-2, 0) for _ in range(args.tasks)]
    total = sum(durations)
    outdir = Path(tempfile.mkdtemp(prefix="swimhpc_balance_"))
    print(f"{args.tasks} tasks, {min(durations):.3f}-{max(durations):.3f} s "
          f"(x{max(durations) / min(durations):.0f}), sum {total:.2f} s, "
          f"{args.workers} workers; ideal makespan {total / args.workers:.2f} s")
    res = {}
    for name, predict in (("longest first", True), ("random order", False)):
        t = makespan(durations, args.workers, predict, outdir)
        res[name] = t
        print(f"  {name:14s} makespan {t:.2f} s  efficiency {total / (args.workers * t):.1%}")
    print(f"  ratio random / longest-first makespan: {res['random order'] / res['longest first']:.2f}")


if __name__ == "__main__":
    main()
