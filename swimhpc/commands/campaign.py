"""``swimhpc plan | run | status | merge | plot``: campaigns.

* ``plan [--json] CAMPAIGN``: stages, task count, cube schema, predicted cost; writes nothing.
* ``run CAMPAIGN [--workers N] [--shard I/N] [--stage S] [--stop-after K] [--time-limit S]
  [--task-timeout S] [--poison-limit K] [--checkpoint-every S] [--walltime-left S]
  [--started-file PATH]``: local
  by default; under ``mpiexec -n N`` rank 0 is the master. SIGTERM/SIGUSR1 drain (tasks that
  can checkpoint save their state and stop) and exit 0.

``plan``, ``run``, ``status`` and ``merge`` take ``--max-tasks N``: a grid with more points is
refused at once (exit 2), before it is expanded (default
:data:`swimhpc.campaign.limits.MAX_TASKS`).
* ``status [--json] CAMPAIGN``: counts per stage and slice; exit 0.
* ``merge CAMPAIGN [--allow-mixed-code]``: writes ``<outdir>/cube.nc`` atomically and prints
  its path; refuses results computed by different code unless asked.
* ``migrate CAMPAIGN``: moves a results folder of the per-task layout into the store.
* ``plot CUBE [--out DIR]``: phase-diagram PNGs and the zero crossings as CSV.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path


def _spec(args: argparse.Namespace):
    from swimhpc.campaign.spec import load_campaign

    if args.max_tasks is not None and args.max_tasks < 1:
        from swimhpc.errors import InputError

        raise InputError("--max-tasks", f"must be >= 1, got {args.max_tasks}")
    return load_campaign(args.campaign, max_tasks=args.max_tasks)


def _plan(args: argparse.Namespace) -> int:
    from swimhpc.campaign.plan import build_plan, to_json
    from swimhpc.storage import legacy, store

    spec = _spec(args)
    measured = None
    if spec.outdir.is_dir() and not legacy.is_legacy(spec.outdir):
        res = store.read(spec.outdir, verify=False)
        final = res.final[1]
        measured = (res.cols["id"][final], res.cols["runtime"][final])
    plan = build_plan(spec, measured)
    if args.json:
        print(to_json(plan))
        return 0
    s = plan.summary()
    print(f"campaign {s['campaign']} -> {s['output_dir']}")
    for name, st in s["stages"].items():
        print(f"  stage {name}: {st['tasks']} tasks, predicted {st['predicted_s']:.3g} s "
              f"({len(st['kernels'])} kernel key{'s' * (len(st['kernels']) != 1)})")
    dims = "  ".join(f"{d}={n}" for d, n in s["cube"]["dims"].items())
    print(f"  cube dims: {dims}")
    for name, c in s["cube"]["coords"].items():
        vals = c["values"]
        shown = ", ".join(f"{v:.4g}" if isinstance(v, float) else str(v) for v in vals[:6])
        print(f"    {name} (dim {c['dim']}, sets {c['sets']}): [{shown}"
              f"{', ...' if len(vals) > 6 else ''}] ({len(vals)})")
    print(f"  tasks {s['tasks']}, predicted CPU time {s['predicted_cpu_s']:.3g} s "
          f"({s['cost_model']})")
    return 0


def _run(args: argparse.Namespace) -> int:
    from swimhpc.execution.control import StopFlag

    # First thing on every rank: a stop signal (Slurm's --signal may come early) drains the
    # run instead of killing the process. The handlers stay installed until the run is over;
    # then the stop signals are ignored, because at interpreter shutdown CPython puts SIG_DFL
    # back in place of Python handlers, and a late signal would kill the exiting process.
    stop = StopFlag(args.time_limit).install()
    try:
        from swimhpc.execution.faults import fault_for, inject_before
        from swimhpc.execution.mpi import comm_world
        from swimhpc.execution.session import parse_shard, parse_stage, run_campaign

        inject_before(fault_for({"stage": "startup"}))  # test-only: a death in start-up
        comm = comm_world()
        if args.started_file and (comm is None or comm.Get_rank() == 0):
            _started(Path(args.started_file), comm)
        spec = _spec(args)  # every rank checks the file: bad input exits 2 everywhere
        shard = parse_shard(args.shard)
        stage = parse_stage(args.stage)
        if args.workers is not None and args.workers < 0:
            from swimhpc.errors import InputError

            raise InputError("--workers", f"must be >= 0, got {args.workers}")
        from swimhpc.execution.control import TaskPolicy

        policy = TaskPolicy(args.task_timeout, args.poison_limit, args.checkpoint_every,
                            args.walltime_left)
        report = run_campaign(spec, args.workers, shard, args.stop_after, args.time_limit,
                              quiet=args.quiet, comm=comm, retry_failed=args.retry_failed,
                              stop=stop, stage=stage, policy=policy)
        if comm is None or comm.Get_rank() == 0:
            print(report.line())
        return 0
    finally:
        from swimhpc.execution.control import ignore_stop_signals

        ignore_stop_signals()


def _started(path: Path, comm) -> None:
    """``run --started-file``: every rank is up (MPI_Init and a barrier, or no MPI), before
    any task is handed out. The job templates launch a step again only when it failed
    without this file (``slurm/_prologue.bash``, ``run_step``). A file that cannot be written
    is reported and the run goes on (the step is then never launched again)."""
    ranks = 1 if comm is None else comm.Get_size()
    try:
        path.write_text(f"started on {ranks} rank(s), pid {os.getpid()}\n")
    except OSError as exc:
        print(f"swimhpc run: could not write the start-up file {path}: {exc}", file=sys.stderr)


def _status(args: argparse.Namespace) -> int:
    if args.shard or args.stage:  # one job's part: what `run` with this selection has left
        from swimhpc.execution.session import parse_shard, parse_stage, selection_status

        st = selection_status(_spec(args), parse_shard(args.shard),
                              parse_stage(args.stage))
        print(json.dumps(st, indent=2) if args.json else
              f"campaign {st['campaign']} shard {st['shard'] or 'all'} stage "
              f"{st['stage'] or 'all'}: pending {st['pending']} (waiting for a dependency "
              f"{st['waiting_for_dependencies']}); "
              + ("complete" if st["complete"] else "not complete"))
        return 0
    from swimhpc.storage.status import render, status

    st = status(_spec(args))
    print(json.dumps(st, indent=2, default=str) if args.json else render(st))
    return 0


def _merge(args: argparse.Namespace) -> int:
    from swimhpc.storage.cube import merge

    print(merge(_spec(args), allow_mixed_code=args.allow_mixed_code))
    return 0


def _migrate(args: argparse.Namespace) -> int:
    from swimhpc.storage import legacy

    spec = _spec(args)
    if not legacy.is_legacy(spec.outdir):
        print(f"{spec.outdir}: nothing to migrate (no tasks/ folder of the per-task layout)")
        return 0
    print(legacy.migrate(spec.outdir).line())
    return 0


def _plot(args: argparse.Namespace) -> int:
    from swimhpc.analysis.figures import plot_cube

    for path in plot_cube(args.cube, args.out):
        print(path)
    return 0


def _max_tasks(p: argparse.ArgumentParser) -> None:
    from swimhpc.campaign.limits import MAX_TASKS

    p.add_argument("--max-tasks", type=int, default=None, metavar="N",
                   help=f"refuse a grid of more than N points (default {MAX_TASKS:,})")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="print the stages, tasks, cube schema and predicted cost "
                       "of a campaign (writes nothing)")
    p.add_argument("campaign", help="campaign TOML file")
    p.add_argument("--json", action="store_true", help="print JSON")
    _max_tasks(p)
    p.set_defaults(handler=_plan)

    p = sub.add_parser("run", help="run the missing tasks of a campaign (local, or MPI under "
                       "mpiexec)")
    p.add_argument("campaign", help="campaign TOML file")
    p.add_argument("--workers", type=int, default=None,
                   help="local worker processes (default: the CPUs available; 0 = run in "
                   "this process, without isolation)")
    p.add_argument("--shard", metavar="I/N", help="run shard I of N of the pending shaking "
                   "tasks (by task id hash: stable across resubmissions); never the "
                   "sedimentation stage (run it first with --stage sedimentation)")
    p.add_argument("--stage", metavar="STAGE", help="run only the tasks of this stage "
                   "(sedimentation or shaking)")
    p.add_argument("--stop-after", type=int, default=None, metavar="K",
                   help="run at most K tasks, then stop (the pending sedimentation tasks "
                   "first)")
    p.add_argument("--time-limit", type=float, default=None, metavar="SECONDS",
                   help="stop handing out tasks after this many seconds")
    p.add_argument("--retry-failed", action="store_true", help="run the failed tasks again "
                   "(their results are moved to <dir>/retried/, not deleted; poisoned tasks "
                   "get a fresh count)")
    p.add_argument("--task-timeout", type=float, default=None, metavar="SECONDS",
                   help="kill a task's process when one attempt runs longer (a strike)")
    p.add_argument("--poison-limit", type=int, default=2, metavar="K",
                   help="a task that killed its worker or timed out K times, across runs, "
                   "is recorded failed and not retried (default: 2)")
    p.add_argument("--checkpoint-every", type=float, default=None, metavar="SECONDS",
                   help="tasks of a solver that checkpoints also save their state this often "
                   "(default: only when drained)")
    p.add_argument("--walltime-left", type=float, default=None, metavar="SECONDS",
                   help="the job ends in this many seconds: a task predicted to take longer "
                   "is started only if its solver can checkpoint (the Slurm templates set it)")
    p.add_argument("--started-file", metavar="PATH", default=None,
                   help="write PATH once every rank is up, before any task is handed out "
                   "(the Slurm templates launch a step that died without it again)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    _max_tasks(p)
    p.set_defaults(handler=_run)

    p = sub.add_parser("status", help="done/pending/failed/unstable per stage and slice")
    p.add_argument("campaign", help="campaign TOML file")
    p.add_argument("--shard", metavar="I/N", help="only whether `run --shard I/N` has tasks "
                   "left (pending count and complete)")
    p.add_argument("--stage", metavar="STAGE", help="only whether `run --stage STAGE` has "
                   "tasks left")
    p.add_argument("--json", action="store_true", help="print JSON")
    _max_tasks(p)
    p.set_defaults(handler=_status)

    p = sub.add_parser("merge", help="merge the results into <outdir>/cube.nc")
    p.add_argument("campaign", help="campaign TOML file")
    p.add_argument("--allow-mixed-code", action="store_true",
                   help="merge results computed by different versions of the code (the "
                   "cube's variable 'code' tells them apart); refused otherwise")
    _max_tasks(p)
    p.set_defaults(handler=_merge)

    p = sub.add_parser("migrate", help="move a results folder of the per-task layout "
                       "(tasks/*.nc) into the store")
    p.add_argument("campaign", help="campaign TOML file")
    _max_tasks(p)
    p.set_defaults(handler=_migrate)

    p = sub.add_parser("plot", help="phase-diagram PNGs (and crossing values) from a cube")
    p.add_argument("cube", help="cube.nc written by swimhpc merge")
    p.add_argument("--out", default=None, help="folder for the PNGs (default: next to the "
                   "cube, in plots/)")
    p.set_defaults(handler=_plot)

