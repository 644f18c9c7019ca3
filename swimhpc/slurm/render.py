"""Fill the bash job templates of ``slurm/`` from a site profile and a campaign.

Templates are data: the only syntax is ``{{name}}`` (a value computed here) and, on a line of
its own, ``{{include FILE}}`` (another file of the template folder). Every path and value
that reaches the bash body is quoted with :func:`shlex.quote`; values on ``#SBATCH`` lines
were checked by :mod:`swimhpc.slurm.profile` to need no quoting; paths never go on
``#SBATCH`` lines (``--output`` is passed on the ``sbatch`` command line instead). A
placeholder line that renders empty is dropped. An unknown placeholder is an error.

:func:`write_scripts` renders everything in memory first, then writes each file atomically
(temporary file + rename), so a bad profile or campaign leaves nothing half-written.
"""

from __future__ import annotations

import os
import re
import shlex
import tempfile
from dataclasses import dataclass
from pathlib import Path

from swimhpc.errors import InputError
from swimhpc.slurm.profile import SiteProfile

KINDS = ("single", "array", "chain", "merge", "deps")
TEMPLATE_ENV = "SWIMHPC_SLURM_TEMPLATES"
PLACEHOLDER = re.compile(r"\{\{\s*([A-Za-z_][A-Za-z0-9_]*)\s*\}\}")
INCLUDE = re.compile(r"^\{\{\s*include\s+([A-Za-z0-9_.-]+)\s*\}\}$")


def template_dir() -> Path:
    """The templates: ``$SWIMHPC_SLURM_TEMPLATES``, else the package's ``templates`` folder.

    In a source checkout ``swimhpc/slurm/templates`` is a link to the repository's ``slurm/``
    (the one place the templates are edited); a wheel carries a copy of it (package data,
    ``pyproject.toml``), so a non-editable install renders the same scripts."""
    env = os.environ.get(TEMPLATE_ENV)
    if env:
        return Path(env)
    return Path(__file__).resolve().parent / "templates"


@dataclass(frozen=True)
class Target:
    """Where a campaign lives and where its scripts and logs go (absolute paths)."""

    name: str  # campaign name (job names)
    project: Path  # working folder of the jobs ($SWIMHPC_PROJECT)
    campaign: Path  # the campaign file
    outdir: Path  # the campaign's results folder (the cube ends up here)
    scripts: Path  # where the rendered scripts are written
    shards: int  # array: number of shards of the tasks

    @property
    def logs(self) -> Path:
        return self.scripts / "logs"


def job_name(target: Target, kind: str) -> str:
    safe = re.sub(r"[^A-Za-z0-9_.-]", "_", target.name)
    return f"swimhpc-{safe}-{kind}"


def log_pattern(target: Target, kind: str) -> str:
    """The ``--output`` pattern (``%`` of the path escaped as ``%%``)."""
    stem = "%x-%A_%a.out" if kind == "array" else "%x-%j.out"
    return str(target.logs).replace("%", "%%") + "/" + stem


def array_geometry(profile: SiteProfile, shards: int) -> tuple[int, int]:
    """(number of array jobs, number of shards): array indices stay below MaxArraySize;
    array job ``i`` runs shards ``i, i + size, i + 2 size, ...`` (folding)."""
    shards = max(1, shards)
    return min(shards, profile.max_array_size), shards


def _numba_cache(profile: SiteProfile) -> str:
    if profile.numba_cache == "node-local":  # /tmp (or $TMPDIR) is node-local on clusters
        return '"${TMPDIR:-/tmp}/swimhpc-numba-${USER:-$(id -u)}"'
    if profile.numba_cache == "project":
        return '"$SWIMHPC_PROJECT/.numba_cache"'
    return shlex.quote(profile.numba_cache)


def _words(words) -> str:
    return " ".join(shlex.quote(str(w)) for w in words)


def _site_sbatch(profile: SiteProfile, merge: bool = False) -> str:
    lines = []
    for key in ("partition", "account", "qos", "constraint"):
        value = getattr(profile, key)
        if value:
            lines.append(f"#SBATCH --{key}={value}")
    mem = profile.merge_mem if merge else profile.mem
    if mem:
        lines.append(f"#SBATCH --mem={mem}")
    lines.extend(f"#SBATCH {opt}" for opt in profile.extra_sbatch)
    return "\n".join(lines)


def run_options(profile: SiteProfile) -> str:
    """The ``[run]`` options of ``swimhpc run`` (``--task-timeout`` ...), as bash words."""
    words = []
    if profile.task_timeout is not None:
        words += ["--task-timeout", f"{profile.task_timeout:g}"]
    if profile.poison_limit != 2:
        words += ["--poison-limit", str(profile.poison_limit)]
    if profile.checkpoint_every is not None:
        words += ["--checkpoint-every", f"{profile.checkpoint_every:g}"]
    return _words(words)


def context(profile: SiteProfile, target: Target, kind: str) -> dict[str, str]:
    """The values of the placeholders of template ``kind`` (already quoted for bash)."""
    array_size, shards = array_geometry(profile, target.shards)
    if profile.launcher == "srun":
        # --kill-on-bad-exit: a rank that dies (OOM, a node problem) ends the step, as
        # Hydra's mpiexec does; without it the master waits for that rank's batch until the
        # walltime
        launch = (f'srun --mpi={profile.srun_mpi} --kill-on-bad-exit=1 '
                  '--cpus-per-task="$threads" --ntasks="$SLURM_NTASKS"')
    else:
        launch = f'{_words(profile.mpiexec)} -n "$SLURM_NTASKS"'
    if profile.numba_cache == "node-local":  # compile on every node, one process each
        warm = ('srun --nodes="$SLURM_JOB_NUM_NODES" --ntasks="$SLURM_JOB_NUM_NODES" '
                '--ntasks-per-node=1 --cpus-per-task="$threads"')
    else:  # one shared cache: compile once, on one node, so no two nodes race
        warm = 'srun --nodes=1 --ntasks=1 --cpus-per-task="$threads"'
    modules = "\n".join(f"module load {shlex.quote(m)}" for m in profile.modules)
    merge = kind == "merge"
    return {
        "kind": kind,
        "profile": profile.name,
        "job_name": job_name(target, kind),
        "nodes": "1" if merge else str(profile.nodes),
        "ntasks_per_node": "1" if merge else str(profile.ntasks_per_node),
        "cpus_per_task": str(profile.merge_cpus_per_task if merge else profile.cpus_per_task),
        "time": profile.merge_time if merge else profile.time,
        "time_s": str(profile.time_s),
        "signal_lead_s": str(profile.signal_lead_s),
        "start_retries": str(profile.start_retries),
        "sbatch_site": _site_sbatch(profile, merge),
        "project": shlex.quote(str(target.project)),
        "campaign": shlex.quote(str(target.campaign)),
        "outdir": shlex.quote(str(target.outdir)),
        "scripts": shlex.quote(str(target.scripts)),
        "logs": shlex.quote(str(target.logs)),
        "log_pattern": shlex.quote(log_pattern(target, "chain")),
        "modules": modules,
        "activate": profile.activate or "",
        "swimhpc": _words(profile.swimhpc),
        "numba_cache": _numba_cache(profile),
        "launch": launch,
        "warmup_launch": warm,
        "array_last": str(array_size - 1),
        "array_throttle": f"%{profile.throttle}" if profile.throttle else "",
        "array_size": str(array_size),
        "shards": str(shards),
        "max_resubmissions": str(profile.max_resubmissions),
        "dependency_stage": "sedimentation",
        "run_options": run_options(profile),
        "plot": "1" if profile.plot else "0",
    }


def _expand(text: str, values: dict[str, str], folder: Path, name: str, depth: int = 0
            ) -> str:
    out = []
    for line in text.splitlines():
        inc = INCLUDE.match(line.strip())
        if inc:
            if depth > 4:
                raise InputError(f"template {name}", "includes nest too deep")
            part = folder / inc[1]
            out.append(_expand(part.read_text(), values, folder, inc[1], depth + 1))
            continue

        def sub(m: re.Match) -> str:
            try:
                return values[m[1]]
            except KeyError:
                raise InputError(f"template {name}", f"unknown placeholder {{{{{m[1]}}}}}"
                                 ) from None

        new = PLACEHOLDER.sub(sub, line)
        if new == "" and line.strip():  # a placeholder line with nothing to say
            continue
        out.append(new)
    return "\n".join(out)


def render(profile: SiteProfile, target: Target, kinds=KINDS,
           folder: Path | None = None) -> dict[str, str]:
    """``{file name: script text}`` of the templates ``kinds``."""
    folder = folder or template_dir()
    scripts = {}
    for kind in kinds:
        if kind not in KINDS:
            raise InputError("--kind", f"must be one of {', '.join(KINDS)} or all, got {kind!r}")
        path = folder / f"{kind}.sbatch"
        if not path.is_file():
            raise InputError("--kind", f"no template {path}")
        text = _expand(path.read_text(), context(profile, target, kind), folder, path.name)
        scripts[f"{kind}.sbatch"] = text.rstrip("\n") + "\n"
    return scripts


def write_atomic_text(path: Path, text: str, mode: int = 0o755) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_scripts(scripts: dict[str, str], out: Path) -> list[Path]:
    """Write rendered scripts into ``out`` (each file atomically); returns their paths."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "logs").mkdir(exist_ok=True)
    paths = []
    for name, text in scripts.items():
        path = out / name
        write_atomic_text(path, text)
        paths.append(path)
    return paths
