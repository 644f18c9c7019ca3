"""Time of `status` and `merge` on synthetic ledgers of 10^4 and 10^5 finished tasks.

    .venv/bin/python benchmarks/campaign_ledger.py [--sizes 10000 100000]

The ledger is synthetic (the real layout: one small file per task plus index lines with
matching sizes; files are stand-ins, not NetCDF, which the index makes unnecessary to open).
The plan itself is real (a two-drag campaign of U/v_s x zeta2) and cached by the first call,
as `swimhpc run` does.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from swimhpc.campaign.spec import load_campaign
from swimhpc.storage import ledger
from swimhpc.storage.cube import merge
from swimhpc.storage.status import planned_rows, status

ROOT = Path(__file__).resolve().parents[1]

CAMPAIGN = """
[campaign]
name = "ledger_bench"
scene = "{scene}"
[set]
"effects.gravity" = true
"gravity.g" = 1.0
[axes.U]
derived = "U/v_s"
logspace = {{ start = 0.1, stop = 100.0, num = {nu} }}
[axes.zeta2]
key = "two_drag.zeta2"
linspace = {{ start = 1.0, stop = 11.0, num = 100 }}
[output]
dir = "out"
"""


def synthetic(folder: Path, n: int):
    path = folder / "c.toml"
    path.write_text(CAMPAIGN.format(scene=ROOT / "campaigns/scenes/two_drag.toml", nu=n // 100))
    spec = load_campaign(path)
    (spec.outdir / ledger.TASKS).mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    rows = planned_rows(spec)
    plan_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    rows = planned_rows(spec)  # the cache written by the first call (as run does)
    cached_s = time.perf_counter() - t0
    writer = ledger.IndexWriter(spec.outdir)
    blob = b"\x89HDF stand-in" * 8
    for tid, stage, _cell, _dep in rows:
        (spec.outdir / ledger.TASKS / f"{tid}.nc").write_bytes(blob)
        writer.done(tid, ledger.Record("ok", len(blob), {"v_n": -0.1, "v_s": -0.125,
                                                         "Re": 1.0, "St": 1.0}, 0.002))
    writer.close()
    return spec, len(rows), plan_s, cached_s


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000])
    args = ap.parse_args()
    for n in args.sizes:
        with tempfile.TemporaryDirectory() as tmp:
            spec, tasks, plan_s, cached_s = synthetic(Path(tmp), n)
            t0 = time.perf_counter()
            st = status(spec)
            status_s = time.perf_counter() - t0
            assert st["complete"], json.dumps(st)[:300]
            t0 = time.perf_counter()
            merge(spec)
            merge_s = time.perf_counter() - t0
            print(f"{tasks:>7} tasks: status {status_s:.3f} s (target < 1 s: "
                  f"{'ok' if status_s < 1 else 'MISSED'})  merge {merge_s:.3f} s  "
                  f"[plan {plan_s:.2f} s, cached plan read {cached_s:.3f} s]", flush=True)


if __name__ == "__main__":
    main()
