"""TEST-ONLY fault injection (never set in production).

When the environment variable ``SWIMHPC_TEST_FAULTS`` holds a JSON list of
``{"where": {axis: value, ...}, "fault": F}`` (or ``"stage": "sedimentation"`` instead of
``where``; ``"stage": "warmup"`` matches ``swimhpc slurm warmup``, ``"stage": "startup"`` the
start of ``swimhpc run`` on each rank, before MPI_Init), a task matching it
misbehaves before it runs: ``raise`` (an exception),
``exit`` (the process exits with status 3), ``segv`` (the process gets SIGSEGV), ``nan``
(the result's scalars become NaN with status ok, as a broken solver would return),
``sleep:SECONDS``, ``exit-once:PATH`` (``exit`` the first time, which creates PATH; a no-op
once PATH exists), or ``exit-after-store`` (the task runs and its result is stored, then the
process exits with status 3 before it reports the task: :func:`inject_after`). The tests of failure isolation, kill/resume and the benchmarks use it.
"""

from __future__ import annotations

import json
import os
import signal
import time
from typing import Any

ENV = "SWIMHPC_TEST_FAULTS"


def fault_for(payload: dict[str, Any]) -> str | None:
    text = os.environ.get(ENV)
    if not text:
        return None
    for rule in json.loads(text):
        stage = rule.get("stage")
        if stage is None and payload["stage"] in ("warmup", "startup"):
            continue  # a rule without a stage matches tasks, never the warmup or start-up
        if stage is not None and stage != payload["stage"]:
            continue
        where = rule.get("where", {})
        coords = payload.get("coords", {})
        if all(coords.get(k) == v for k, v in where.items()):
            return rule["fault"]
    return None


def inject_before(fault: str | None) -> None:
    if fault is None or fault in ("nan", "exit-after-store"):
        return
    if fault == "raise":
        raise RuntimeError("injected test fault: raise")
    if fault == "exit":
        os._exit(3)
    if fault == "segv":
        import faulthandler

        faulthandler.disable()  # a crash, not a traceback report
        os.kill(os.getpid(), signal.SIGSEGV)
        time.sleep(5)
    if fault.startswith("exit-once:"):
        try:  # exactly one process (of all ranks, of all launches) creates it and exits
            os.close(os.open(fault.split(":", 1)[1], os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        except FileExistsError:
            return
        os._exit(3)
    if fault.startswith("sleep:"):
        time.sleep(float(fault.split(":", 1)[1]))
        return
    raise ValueError(f"unknown test fault {fault!r}")


def inject_after(fault: str | None) -> None:
    """After the result is stored, before the task is reported."""
    if fault == "exit-after-store":
        os._exit(3)
