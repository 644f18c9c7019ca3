"""Site profiles: what a cluster needs in the job scripts (TOML, read with :mod:`tomllib`).

A profile is data: nothing in it is evaluated by Python. Values that end up on ``#SBATCH``
lines (partition, account, qos, constraint, time, mem) are checked against the characters
Slurm accepts there, so that no quoting is ever needed on those lines; everything that goes
into the bash body is shell-quoted by :mod:`swimhpc.slurm.render`. The one exception, by
design, is ``environment.activate``: a single shell line written as it is (for example
``source "$SWIMHPC_PROJECT/.venv/bin/activate"``).

Every problem raises :class:`ProfileError` naming the key path (``job.cpus_per_task``) and the
reason; the CLI turns it into exit status 2 before anything is written.

Reference (all keys optional except where a default cannot exist; see ``docs/slurm.md``)::

    [site]        name, description
    [job]         partition, account, qos, constraint, nodes, ntasks_per_node, cpus_per_task,
                  time, mem, extra_sbatch = ["--exclusive", ...]
    [environment] modules = [...], activate = "<shell line>", swimhpc = "swimhpc",
                  numba_cache = "node-local" | "project" | "/absolute/path"
    [launch]      launcher = "srun" | "mpiexec", srun_mpi = "pmi2", mpiexec = "mpiexec",
                  start_retries = 1
    [array]       shards, max_array_size, throttle
    [chain]       max_resubmissions, signal_lead_s
    [merge]       time, cpus_per_task, mem, plot
    [run]         task_timeout, poison_limit, checkpoint_every (options of `swimhpc run`)
"""

from __future__ import annotations

import difflib
import re
import shlex
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from swimhpc.errors import InputError


class ProfileError(InputError):
    """A site profile is invalid."""

    kind = "profile"


# characters Slurm accepts in these values; none of them needs quoting on an #SBATCH line
NAME_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.+-]*$")
CONSTRAINT_RE = re.compile(r"^[A-Za-z0-9_.,&|\[\]*:()!+-]+$")
MEM_RE = re.compile(r"^[0-9]+[KMGT]?$")
TIME_RE = re.compile(r"^(?:(?P<d>[0-9]+)-)?(?P<rest>[0-9]+(?::[0-9]+){0,2})$")
SBATCH_OPT_RE = re.compile(r"^--?[A-Za-z][A-Za-z0-9-]*(?:[= ][^\n\r#'\"\\`$;&|<>]*)?$")
MODULE_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_./+:@-]*$")

TABLES: dict[str, tuple[str, ...]] = {
    "site": ("name", "description"),
    "job": ("partition", "account", "qos", "constraint", "nodes", "ntasks_per_node",
            "cpus_per_task", "time", "mem", "extra_sbatch"),
    "environment": ("modules", "activate", "swimhpc", "numba_cache"),
    "launch": ("launcher", "srun_mpi", "mpiexec", "start_retries"),
    "array": ("shards", "max_array_size", "throttle"),
    "chain": ("max_resubmissions", "signal_lead_s"),
    "merge": ("time", "cpus_per_task", "mem", "plot"),
    "run": ("task_timeout", "poison_limit", "checkpoint_every"),
}
LAUNCHERS = ("srun", "mpiexec")
SRUN_MPI = ("pmi2", "pmix", "pmi", "none", "cray_shasta")


def time_seconds(text: str) -> int:
    """Seconds of a Slurm time (``M``, ``M:S``, ``H:M:S``, ``D-H``, ``D-H:M``, ``D-H:M:S``)."""
    m = TIME_RE.match(text)
    if not m:
        raise ValueError(text)
    parts = [int(p) for p in m["rest"].split(":")]
    if m["d"] is not None:  # D-H, D-H:M, D-H:M:S
        h, mi, s = (parts + [0, 0])[:3]
        return ((int(m["d"]) * 24 + h) * 60 + mi) * 60 + s
    if len(parts) == 1:
        return parts[0] * 60
    if len(parts) == 2:
        return parts[0] * 60 + parts[1]
    return (parts[0] * 60 + parts[1]) * 60 + parts[2]


@dataclass(frozen=True)
class SiteProfile:
    """A checked site profile (see the module docstring for the keys)."""

    name: str = "site"
    description: str = ""
    source: str = "<profile>"
    # [job]
    partition: str | None = None
    account: str | None = None
    qos: str | None = None
    constraint: str | None = None
    nodes: int = 1
    ntasks_per_node: int = 2
    cpus_per_task: int = 1
    time: str = "01:00:00"
    mem: str | None = None
    extra_sbatch: tuple[str, ...] = ()
    # [environment]
    modules: tuple[str, ...] = ()
    activate: str | None = None
    swimhpc: tuple[str, ...] = ("swimhpc",)
    numba_cache: str = "node-local"
    # [launch]
    launcher: str = "srun"
    srun_mpi: str = "pmi2"
    mpiexec: tuple[str, ...] = ("mpiexec",)
    start_retries: int = 1
    # [array]
    shards: int = 8
    max_array_size: int = 1001
    throttle: int = 0
    # [chain]
    max_resubmissions: int = 10
    signal_lead_s: int = 120
    # [merge]
    merge_time: str = "00:30:00"
    merge_cpus_per_task: int = 1
    merge_mem: str | None = None
    plot: bool = True
    # [run]
    task_timeout: float | None = None
    poison_limit: int = 2
    checkpoint_every: float | None = None

    @property
    def time_s(self) -> int:
        return time_seconds(self.time)

    @property
    def ntasks(self) -> int:
        return self.nodes * self.ntasks_per_node


def _fail(path: str, reason: str, src: str) -> ProfileError:
    return ProfileError(path, reason, src)


def _unknown(prefix: str, table: Mapping[str, Any], allowed, src: str) -> None:
    for key in table:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), list(allowed), n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise _fail(f"{prefix}{key}", f"unknown key{hint}; allowed: {', '.join(allowed)}",
                        src)


class _Reader:
    def __init__(self, raw: Mapping[str, Any], src: str):
        self.raw, self.src = raw, src

    def table(self, name: str) -> dict[str, Any]:
        value = self.raw.get(name, {})
        if not isinstance(value, Mapping):
            raise _fail(name, f"must be a table, got {type(value).__name__}", self.src)
        _unknown(f"{name}.", value, TABLES[name], self.src)
        return dict(value)

    def integer(self, t: dict, table: str, key: str, default: int, minimum: int = 1,
            maximum: int | None = None) -> int:
        value = t.get(key, default)
        path = f"{table}.{key}"
        if isinstance(value, bool) or not isinstance(value, int):
            raise _fail(path, f"must be an integer, got {value!r}", self.src)
        if value < minimum:
            raise _fail(path, f"must be >= {minimum}, got {value}", self.src)
        if maximum is not None and value > maximum:
            raise _fail(path, f"must be <= {maximum}, got {value}", self.src)
        return value

    def string(self, t: dict, table: str, key: str, default: str | None,
            pattern: re.Pattern | None = None, what: str = "") -> str | None:
        value = t.get(key, default)
        path = f"{table}.{key}"
        if value is None:
            return None
        if not isinstance(value, str):
            raise _fail(path, f"must be a string, got {value!r}", self.src)
        if pattern is not None and not pattern.match(value):
            raise _fail(path, f"{value!r} is not {what}", self.src)
        if "\n" in value or "\r" in value or "\0" in value:
            raise _fail(path, "must be a single line", self.src)
        return value

    def time(self, t: dict, table: str, key: str, default: str) -> str:
        value = t.get(key, default)
        if isinstance(value, int) and not isinstance(value, bool):
            value = str(value)  # minutes, as Slurm reads a bare number
        text = self.string({key: value}, table, key, default)
        try:
            seconds = time_seconds(text)
        except ValueError:
            raise _fail(f"{table}.{key}", f"{text!r} is not a Slurm time (minutes, MM:SS, "
                        "HH:MM:SS, D-HH, D-HH:MM or D-HH:MM:SS)", self.src) from None
        if seconds <= 0:
            raise _fail(f"{table}.{key}", "must be longer than zero", self.src)
        return text

    def seconds(self, t: dict, table: str, key: str) -> float | None:
        value = t.get(key)
        path = f"{table}.{key}"
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _fail(path, f"must be a number of seconds, got {value!r}", self.src)
        if not (value > 0 and value < float("inf")):
            raise _fail(path, f"must be > 0 (seconds), got {value!r}", self.src)
        return float(value)

    def words(self, t: dict, table: str, key: str, default: tuple[str, ...]) -> tuple[str, ...]:
        value = t.get(key)
        if value is None:
            return default
        text = self.string(t, table, key, None)
        try:
            words = tuple(shlex.split(text))
        except ValueError as exc:
            raise _fail(f"{table}.{key}", f"cannot split into words ({exc})", self.src) from None
        if not words:
            raise _fail(f"{table}.{key}", "must name a command", self.src)
        return words

    def str_list(self, t: dict, table: str, key: str, pattern: re.Pattern,
                 what: str) -> tuple[str, ...]:
        value = t.get(key, [])
        path = f"{table}.{key}"
        if not isinstance(value, list):
            raise _fail(path, f"must be a list of strings, got {value!r}", self.src)
        for i, item in enumerate(value):
            if not isinstance(item, str) or not pattern.match(item):
                raise _fail(f"{path}[{i}]", f"{item!r} is not {what}", self.src)
        return tuple(value)


def parse_profile(raw: Mapping[str, Any], source: str = "<profile>") -> SiteProfile:
    """Check a profile mapping (as :func:`tomllib.load` returns it)."""
    src = source
    _unknown("", raw, tuple(TABLES), src)
    r = _Reader(raw, src)
    site, job, env = r.table("site"), r.table("job"), r.table("environment")
    launch, array, chain, merge, run = (r.table(k) for k in ("launch", "array", "chain",
                                                             "merge", "run"))

    name = r.string(site, "site", "name", Path(source).stem if source != "<profile>" else "site",
                 NAME_RE, "a plain name (letters, digits, _ . + -)")
    values: dict[str, Any] = dict(name=name, source=src,
                                  description=r.string(site, "site", "description", "") or "")
    for key in ("partition", "account", "qos"):
        values[key] = r.string(job, "job", key, None, NAME_RE,
                            f"a Slurm {key} name (letters, digits, _ . + -)")
    values["constraint"] = r.string(job, "job", "constraint", None, CONSTRAINT_RE,
                                 "a Slurm constraint expression (no spaces or quotes)")
    values["nodes"] = r.integer(job, "job", "nodes", 1)
    values["ntasks_per_node"] = r.integer(job, "job", "ntasks_per_node", 2)
    values["cpus_per_task"] = r.integer(job, "job", "cpus_per_task", 1)
    values["time"] = r.time(job, "job", "time", "01:00:00")
    values["mem"] = r.string(job, "job", "mem", None, MEM_RE,
                          "a Slurm memory size (e.g. 4000, 16G, 0 for all)")
    values["extra_sbatch"] = r.str_list(
        job, "job", "extra_sbatch", SBATCH_OPT_RE,
        "an sbatch option such as '--exclusive' or '--mail-type=END' (no quotes, $, ;, #, "
        "\\ or backquotes)")

    values["modules"] = r.str_list(env, "environment", "modules", MODULE_RE,
                                   "a module name such as 'python/3.11'")
    values["activate"] = r.string(env, "environment", "activate", None)
    values["swimhpc"] = r.words(env, "environment", "swimhpc", ("swimhpc",))
    cache = r.string(env, "environment", "numba_cache", "node-local")
    if cache not in ("node-local", "project") and not cache.startswith("/"):
        raise _fail("environment.numba_cache", f"must be 'node-local', 'project' or an "
                    f"absolute path, got {cache!r}", src)
    values["numba_cache"] = cache

    launcher = r.string(launch, "launch", "launcher", "srun")
    if launcher not in LAUNCHERS:
        raise _fail("launch.launcher", f"must be one of {', '.join(LAUNCHERS)}, got "
                    f"{launcher!r}", src)
    values["launcher"] = launcher
    mpi = r.string(launch, "launch", "srun_mpi", "pmi2")
    if mpi not in SRUN_MPI:
        raise _fail("launch.srun_mpi", f"must be one of {', '.join(SRUN_MPI)}, got {mpi!r}",
                    src)
    values["srun_mpi"] = mpi
    values["mpiexec"] = r.words(launch, "launch", "mpiexec", ("mpiexec",))
    values["start_retries"] = r.integer(launch, "launch", "start_retries", 1, minimum=0,
                                        maximum=10)

    values["max_array_size"] = r.integer(array, "array", "max_array_size", 1001)
    values["shards"] = r.integer(array, "array", "shards", 8, maximum=100_000)
    values["throttle"] = r.integer(array, "array", "throttle", 0, minimum=0)

    values["max_resubmissions"] = r.integer(chain, "chain", "max_resubmissions", 10, minimum=0,
                                        maximum=10_000)
    values["signal_lead_s"] = r.integer(chain, "chain", "signal_lead_s", 120, minimum=1,
                                    maximum=65535)
    if values["signal_lead_s"] >= time_seconds(values["time"]):
        raise _fail("chain.signal_lead_s", f"{values['signal_lead_s']} s must be shorter than "
                    f"job.time ({values['time']} = {time_seconds(values['time'])} s)", src)

    values["merge_time"] = r.time(merge, "merge", "time", "00:30:00")
    values["merge_cpus_per_task"] = r.integer(merge, "merge", "cpus_per_task", 1)
    values["merge_mem"] = r.string(merge, "merge", "mem", None, MEM_RE,
                                "a Slurm memory size (e.g. 4000, 16G)")
    plot = merge.get("plot", True)
    if not isinstance(plot, bool):
        raise _fail("merge.plot", f"must be true or false, got {plot!r}", src)
    values["plot"] = plot

    values["task_timeout"] = r.seconds(run, "run", "task_timeout")
    values["poison_limit"] = r.integer(run, "run", "poison_limit", 2, maximum=1000)
    values["checkpoint_every"] = r.seconds(run, "run", "checkpoint_every")
    return SiteProfile(**values)


def load_profile(path: str | Path) -> SiteProfile:
    """Read and check a site profile file."""
    src = str(path)
    try:
        with Path(path).open("rb") as fh:
            raw = tomllib.load(fh)
    except FileNotFoundError:
        raise _fail("<file>", f"no such profile: {path}", src) from None
    except IsADirectoryError:
        raise _fail("<file>", f"is a directory: {path}", src) from None
    except tomllib.TOMLDecodeError as exc:
        raise _fail("<toml>", f"not valid TOML ({exc})", src) from None
    return parse_profile(raw, src)
