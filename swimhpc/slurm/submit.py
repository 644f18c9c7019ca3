"""Submit rendered scripts with ``sbatch --parsable`` (argument lists, never a shell).

``single`` and ``array``: the job, then the merge job with ``--dependency=afterok:<job>``.
``chain``: the merge job and the first link are submitted held; the merge job gets
``afterok:<first link>``, both are released, and each link then moves the merge job's
dependency to its own successor. Holding both avoids a race in which the first link starts
(and retargets the merge job) before the merge job's dependency was set.
"""

from __future__ import annotations

import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

from swimhpc.errors import SwimhpcError
from swimhpc.slurm.render import Target, log_pattern

TIMEOUT_S = 60


class SubmitError(SwimhpcError):
    """sbatch or scontrol failed (or is missing)."""

    exit_code = 1


def _command(cmd: list[str]) -> str:
    if shutil.which(cmd[0]) is None:
        raise SubmitError(f"{cmd[0]} not found on PATH: is this a Slurm login node?")
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        raise SubmitError(f"{cmd[0]} did not answer within {TIMEOUT_S} s") from None
    if proc.returncode != 0:
        raise SubmitError(f"{' '.join(cmd[:2])} ... failed ({proc.returncode}): "
                          f"{proc.stderr.strip() or proc.stdout.strip()}")
    return proc.stdout.strip()


def sbatch(script: Path, *options: str, args: tuple[str, ...] = ()) -> str:
    """Submit ``script``; returns the job id (``--parsable`` prints ``id[;cluster]``)."""
    out = _command(["sbatch", "--parsable", *options, str(script), *args])
    job = out.splitlines()[-1].split(";")[0].strip() if out else ""
    if not job.isdigit():
        raise SubmitError(f"sbatch printed no job id: {out!r}")
    return job


def scontrol(*args: str) -> str:
    return _command(["scontrol", *args])


@dataclass(frozen=True)
class Submitted:
    kind: str
    job: str
    merge: str | None

    def lines(self) -> list[str]:
        out = [f"{self.kind}\t{self.job}"]
        if self.merge:
            out.append(f"merge\t{self.merge}")
        return out


def submit(target: Target, kind: str, merge: bool = True) -> Submitted:
    """Submit the rendered ``kind`` script of ``target`` (and the merge job)."""
    scripts = target.scripts
    script = scripts / f"{kind}.sbatch"
    out = f"--output={log_pattern(target, kind)}"
    merge_script = scripts / "merge.sbatch"
    for path in (script,) + ((merge_script,) if merge else ()):
        if not path.is_file():
            raise SubmitError(f"{path} is missing: run `swimhpc slurm render` first")
    merge_out = f"--output={log_pattern(target, 'merge')}"
    if kind in ("single", "array"):
        job = sbatch(script, out)
        merge_job = sbatch(merge_script, merge_out, f"--dependency=afterok:{job}") \
            if merge else None
        return Submitted(kind, job, merge_job)
    if kind != "chain":
        raise SubmitError(f"cannot submit kind {kind!r} (single, array or chain)")
    if not merge:
        return Submitted(kind, sbatch(script, out, args=("0", "")), None)
    merge_job = sbatch(merge_script, merge_out, "--hold")
    try:
        job = sbatch(script, out, "--hold", args=("0", merge_job))
    except SubmitError:
        _command(["scancel", merge_job])  # do not leave a held merge job behind
        raise
    scontrol("update", f"JobId={merge_job}", f"Dependency=afterok:{job}")
    scontrol("release", merge_job)
    scontrol("release", job)
    return Submitted(kind, job, merge_job)
