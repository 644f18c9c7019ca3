"""Run one task and record it: the code every executor's workers share.

A task's own failure is a result: an exception, NaN scalars or an unstable run are stored
with ``status`` and ``diagnostic`` and the campaign goes on. Only the death of the process is
left to the executor (retry once, then a ``failed`` record).

A result goes into the worker's own shard (:mod:`swimhpc.storage.shard`) with one append;
the summary the worker then returns to its master (``id``, ``row``, ``status``, ``v_n``,
``runtime``, ``shard_end``) is the acknowledgement: the result is on disk before it.
"""

from __future__ import annotations

import json
import math
import time
import traceback
from collections import OrderedDict
from pathlib import Path
from typing import Any

from swimhpc.execution import faults
from swimhpc.solvers import checkpoint
from swimhpc.storage import shard as sh
from swimhpc.storage import store

#: scalars that become NaN when a run is found unstable
RESULT_VARS = ("v_n", "v_s", "v_n_shaking", "Re", "St")
#: distinct planned scenes a worker keeps parsed
SCENE_CACHE = 256


def record(writer: sh.ShardWriter, payload: dict[str, Any], status: str,
           scalars: dict[str, float], runtime: float, diagnostic: str = "",
           protocol: dict[str, Any] | None = None,
           series: dict[str, Any] | None = None) -> dict[str, Any]:
    """Append the result of ``payload``'s task to the shard; return its summary.

    The fixed columns keep :data:`~swimhpc.storage.shard.SCALARS`; the other scalars, the
    diagnostic and the protocol go to the record's meta (JSON, shared between records with
    the same text); series only for ``ok`` results."""
    from swimhpc.campaign.task import STAGES

    meta: dict[str, Any] = {}
    if diagnostic:
        meta["diagnostic"] = diagnostic
    if protocol:
        meta["protocol"] = protocol
    extra = {k: float(v) for k, v in scalars.items() if k not in sh.SCALARS}
    if extra:
        meta["scalars"] = extra
    end = writer.append(sh.Result(int(payload["id"], 16), status,
                                  STAGES.index(payload["stage"]),
                                  int(payload.get("attempt", 1)), float(runtime), scalars,
                                  meta, series if status == "ok" and series else None))
    return {"id": payload["id"], "row": payload.get("row"), "status": status,
            "v_n": float(scalars.get("v_n", math.nan)), "runtime": float(runtime),
            "shard_end": end}


def record_attempt(writer: sh.ShardWriter, payload: dict[str, Any], status: str,
                   diagnostic: str) -> int:
    """Record an attempt that ended without a result (``crashed``: the process running it
    died; ``timeout``: it ran past its limit). Not a result: the task stays pending; the
    store counts these per task (:meth:`swimhpc.storage.store.Results.attempts`)."""
    from swimhpc.campaign.task import STAGES

    if status not in ("crashed", "timeout"):
        raise ValueError(f"an attempt is 'crashed' or 'timeout', not {status!r}")
    return writer.append(sh.Result(int(payload["id"], 16), status,
                                   STAGES.index(payload["stage"]),
                                   int(payload.get("attempt", 1)), 0.0, {},
                                   {"diagnostic": diagnostic}))


_scenes: OrderedDict[str, Any] = OrderedDict()


def scene_of(payload: dict[str, Any]):
    """The scene a task runs (:func:`swimhpc.campaign.plan.resolve_scene`), its planned scene
    parsed once per worker."""
    from swimhpc.campaign.plan import resolve_scene
    from swimhpc.scene.load import load_scene

    text = payload["scene_json"]
    scene = _scenes.get(text)
    if scene is None:
        scene = _scenes[text] = load_scene(json.loads(text))
        if len(_scenes) > SCENE_CACHE:
            _scenes.popitem(last=False)
    return resolve_scene(payload, scene)


def run_task(payload: dict[str, Any], outdir: Path, writer: sh.ShardWriter
             ) -> dict[str, Any]:
    from swimhpc.api import run_scene

    start = time.perf_counter()
    fault = faults.fault_for(payload)
    protocol: dict[str, Any] = {}
    series = None
    ckpt = None
    try:
        faults.inject_before(fault)
        scene = scene_of(payload)
        # a solver that checkpoints finds its checkpointer here (checkpoint.current()); a
        # drain makes it save and raise Suspended, which passes to run_one (not a result)
        with checkpoint.task(lambda: store.checkpoint_path(outdir, payload["id"]),
                             payload["id"], lambda: scene.hash) as ckpt:
            outcome, runtime, derived = run_scene(scene)
        status, diagnostic = outcome.status, outcome.diagnostic
        protocol, series = outcome.protocol, outcome.series or None
        scalars = {k: float(v) if status == "ok" else math.nan
                   for k, v in outcome.scalars.items()}
        for name in ("Re", "St"):
            if derived.get(name) is not None:
                scalars[name] = float(derived[name])
    except Exception as exc:  # a task's failure is its result, never the campaign's end
        status = "failed"
        diagnostic = traceback.format_exception_only(type(exc), exc)[-1].strip()
        scalars, runtime = {"v_n": math.nan}, time.perf_counter() - start
    if fault == "nan":
        scalars.update(v_n=math.nan, v_s=math.nan)
    if status == "ok" and not math.isfinite(scalars.get("v_n", math.nan)):
        status, diagnostic = "unstable", "the solver returned v_n = NaN with status ok"
        scalars.update({k: math.nan for k in RESULT_VARS if k in scalars})
        series = None
    if ckpt is not None and ckpt.resumed_from is not None:
        protocol = dict(protocol, resumed_from_step=int(ckpt.resumed_from))
    summary = record(writer, payload, status, scalars, runtime, diagnostic, protocol, series)
    if ckpt is not None:
        ckpt.discard()  # after the result is stored: a kill in between resumes, then discards
    faults.inject_after(fault)
    return summary


def record_failure(outdir: Path, writer: sh.ShardWriter, payload: dict[str, Any],
                   diagnostic: str) -> dict[str, Any]:
    """Written by a master for a task it will not run (worker died twice, dependency failed)."""
    return record(writer, payload, "failed", {"v_n": math.nan}, 0.0, diagnostic)


def empty_task(payload: dict[str, Any], outdir: Path, writer) -> dict[str, Any]:
    """A task that does nothing (dispatch benchmarks): no scene, nothing stored."""
    return {"id": payload["id"], "row": payload.get("row"), "status": "ok", "v_n": 0.0,
            "runtime": 0.0}


def sleep_task(payload: dict[str, Any], outdir: Path, writer) -> dict[str, Any]:
    """A task that sleeps ``coords["seconds"]`` (load-balance benchmarks): nothing stored."""
    time.sleep(payload["coords"]["seconds"])
    return {"id": payload["id"], "row": payload.get("row"), "status": "ok", "v_n": 0.0,
            "runtime": payload["coords"]["seconds"]}
