"""The ledger is what is on disk.

Layout of a campaign's results folder::

    tasks/<task_id>.nc       one NetCDF per finished task (ok, failed or unstable), atomic
    index/<writer>.tsv       append-only sidecar lines, one file per writing process:
                             S <id> <time> <attempt>            a task started
                             D <id> <status> <size> <json> <t>  a result file was written
    plan.json                the planned tasks (a cache for `status`), written atomically
    corrupt/                 unreadable result files, moved aside (never deleted)

The result files are the truth; the index is a cache that makes `status` and `merge` fast
without opening every file: an index entry counts only when its file exists with the recorded
size. A file without a matching entry (killed between rename and append, or truncated) is
opened and checked; an unreadable one is corrupt and is recomputed.
"""

from __future__ import annotations

import json
import math
import os
import socket
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

TASKS, INDEX, CORRUPT, PLAN = "tasks", "index", "corrupt", "plan.json"
STATUSES = ("ok", "failed", "unstable")
SCALARS = ("v_n", "v_s", "Re", "St")


def result_path(outdir: Path, tid: str) -> Path:
    return Path(outdir) / TASKS / f"{tid}.nc"


@dataclass
class Record:
    status: str
    size: int
    scalars: dict[str, float]
    runtime: float
    attempt: int = 1


@dataclass
class Scan:
    """What is on disk: verified records, corrupt files, start counts."""

    records: dict[str, Record] = field(default_factory=dict)
    unindexed: dict[str, Record] = field(default_factory=dict)  # verified by opening
    corrupt: list[str] = field(default_factory=list)
    starts: dict[str, list[float]] = field(default_factory=dict)
    writes: dict[str, list[float]] = field(default_factory=dict)


def _num(x: Any) -> float:
    return float("nan") if x is None else float(x)


class IndexWriter:
    """Appends sidecar lines for one process (its own file: no interleaving)."""

    def __init__(self, outdir: Path):
        self.dir = Path(outdir) / INDEX
        self.dir.mkdir(parents=True, exist_ok=True)
        name = f"{socket.gethostname()}-{os.getpid()}-{uuid.uuid4().hex[:8]}.tsv"
        self.path = self.dir / name
        self._fh = None

    def _write(self, line: str) -> None:
        if self._fh is None:
            self._fh = open(self.path, "a", buffering=1)
        self._fh.write(line)
        self._fh.flush()

    def started(self, tid: str, attempt: int) -> None:
        self._write(f"S\t{tid}\t{time.time():.6f}\t{attempt}\n")

    def done(self, tid: str, rec: Record) -> None:
        data = {k: (None if math.isnan(v) else v) for k, v in rec.scalars.items()}
        data["runtime"] = rec.runtime
        data["attempt"] = rec.attempt
        self._write(f"D\t{tid}\t{rec.status}\t{rec.size}\t"
                    f"{json.dumps(data, separators=(',', ':'))}\t{time.time():.6f}\n")

    def close(self) -> None:
        if self._fh is not None:
            os.fsync(self._fh.fileno())
            self._fh.close()
            self._fh = None


def read_record(path: Path) -> Record:
    """Open a result file and read its record; raises if it is unreadable."""
    import netCDF4

    with netCDF4.Dataset(path) as nc:
        status = nc.getncattr("status")
        if status not in STATUSES:
            raise ValueError(f"bad status {status!r}")
        scalars = {k: float(nc.variables[k][...]) if k in nc.variables else math.nan
                   for k in SCALARS}
        runtime = float(nc.getncattr("runtime_s"))
        attempt = int(nc.getncattr("attempt")) if "attempt" in nc.ncattrs() else 1
    return Record(status, path.stat().st_size, scalars, runtime, attempt)


def scan(outdir: Path, verify: bool = True) -> Scan:
    """Read the ledger: result files (names), index lines; check files the index lacks."""
    outdir = Path(outdir)
    out = Scan()
    sizes: dict[str, int] = {}
    try:
        with os.scandir(outdir / TASKS) as it:
            for entry in it:
                name = entry.name
                if name.endswith(".nc") and not name.startswith("."):
                    sizes[name[:-3]] = entry.stat().st_size
    except FileNotFoundError:
        return out
    indexed: dict[str, tuple[str, int, str]] = {}
    try:
        files = sorted(os.listdir(outdir / INDEX))
    except FileNotFoundError:
        files = []
    for fname in files:
        with open(outdir / INDEX / fname) as fh:
            for line in fh:
                if not line.endswith("\n"):
                    break  # a line cut by a kill
                parts = line[:-1].split("\t")
                if parts[0] == "D" and len(parts) == 6:
                    indexed[parts[1]] = (parts[2], int(parts[3]), parts[4])
                    out.writes.setdefault(parts[1], []).append(float(parts[5]))
                elif parts[0] == "S" and len(parts) == 4:
                    out.starts.setdefault(parts[1], []).append(float(parts[2]))
    for tid, size in sizes.items():
        entry = indexed.get(tid)
        if entry is not None and entry[1] == size:
            data = json.loads(entry[2])
            out.records[tid] = Record(entry[0], size, {k: _num(data.get(k)) for k in SCALARS},
                                      _num(data.get("runtime")), int(data.get("attempt", 1)))
        elif verify:
            try:
                rec = read_record(result_path(outdir, tid))
            except Exception:  # any unreadable file is corrupt, whatever the library raises
                out.corrupt.append(tid)
                continue
            out.records[tid] = out.unindexed[tid] = rec
        else:
            out.corrupt.append(tid)
    return out


def quarantine(outdir: Path, tid: str) -> Path:
    """Move a corrupt result aside (kept for inspection; the task runs again)."""
    src = result_path(outdir, tid)
    dst_dir = Path(outdir) / CORRUPT
    dst_dir.mkdir(parents=True, exist_ok=True)
    dst = dst_dir / f"{tid}.{int(time.time() * 1e6)}.nc"
    os.replace(src, dst)
    return dst


def write_plan_cache(outdir: Path, key: str, rows: list[list[Any]]) -> None:
    from swimhpc.storage.netcdf import write_text_atomic

    write_text_atomic(Path(outdir) / PLAN, json.dumps({"key": key, "tasks": rows},
                                                      separators=(",", ":")))


def read_plan_cache(outdir: Path, key: str) -> list[list[Any]] | None:
    try:
        with open(Path(outdir) / PLAN) as fh:
            data = json.load(fh)
    except (OSError, ValueError):
        return None
    return data["tasks"] if data.get("key") == key else None
