"""Where a bead run's kernel time goes, per compiled function, with Linux ``perf``.

    python benchmarks/kernel_profile.py                      # ▲ U/v_s = 250, graded, lab frame
    python benchmarks/kernel_profile.py --history exponential --separation current
    python benchmarks/kernel_profile.py --top 30

numba's machine code has no symbols ``perf`` can read, so the child process compiles its
kernels in memory (a fresh cache folder: the code of a cache-loaded kernel carries no
function list), writes ``/tmp/perf-<pid>.map`` (the address of every function of the run
kernel's library, each up to the next one) and then runs the measured steps; the parent
records it with ``perf record -e cpu-clock`` and prints the share of each function among the
samples of the measured steps (inlined functions count in their caller). ``NRT_incref`` /
``NRT_decref`` are numba's reference counts (docs/beads.md, "How kernels are compiled and
cached", item 3). Needs ``perf`` (Debian: linux-perf) and a kernel that lets it sample.
"""

from __future__ import annotations

import argparse
import collections
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
MARK = "measured steps start"


def child(args) -> None:
    """Run to 9 T, write the perf map, sleep 1 s, run the measured steps, sleep 1 s (the
    parent finds the measured steps between the two gaps)."""
    import time

    sys.path.insert(0, str(HERE))
    import beads_graded as bg

    from swimhpc.beads import kernels
    from swimhpc.beads import run as R

    spp = int(round(0.4 / args.dt))
    over = {"numerics.dt": args.dt, "numerics.periods": args.periods + 10,
            "numerics.transient_periods": 1, "numerics.history": args.history,
            "model.oseen_separation": args.separation}
    if args.history == "graded":
        over["numerics.history_window"] = float(args.periods + 10)
    run = R.Run(bg.scene("tetra250", **over))
    run.advance(9 * spp)
    entries = []
    for cres in kernels.run.overloads.values():
        lib = cres.library
        for fn in lib._final_module.functions:
            if not fn.is_declaration:
                address = lib.get_pointer_to_function(fn.name)
                if address:
                    entries.append((address, fn.name))
    if not entries:
        raise SystemExit("no compiled functions found (loaded from a cache?)")
    entries.sort()
    with open(f"/tmp/perf-{os.getpid()}.map", "w") as f:
        for k, (address, name) in enumerate(entries):
            size = entries[k + 1][0] - address if k + 1 < len(entries) else 1 << 16
            f.write(f"{address:x} {min(size, 1 << 20):x} {name}\n")
    print(MARK, file=sys.stderr, flush=True)
    time.sleep(1.0)
    t0 = time.thread_time()
    steps = args.periods * spp
    run.advance(9 * spp + steps)
    print(f"{(time.thread_time() - t0) / steps * 1e6:.1f} us per step under perf",
          file=sys.stderr, flush=True)
    time.sleep(1.0)          # and the end (teardown is not counted)


def short(symbol: str) -> str:
    """A numba symbol's module.function (the length-prefixed names of the mangled symbol,
    without the signature); other symbols as they are."""
    if not symbol.startswith("_ZN"):
        return symbol[:80]
    rest, parts = symbol[3:], []
    while rest[:1].isdigit():
        digits = re.match(r"\d+", rest).group(0)
        k = int(digits)
        parts.append(rest[len(digits):len(digits) + k])
        rest = rest[len(digits) + k:]
    return ".".join(parts[-2:]) if parts else symbol[:80]


def parent(args) -> None:
    if shutil.which("perf") is None:
        raise SystemExit("perf not found (Debian: apt install linux-perf)")
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "perf.data"
        env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "numba"))
        cmd = [sys.executable, __file__, "--child", "--history", args.history,
               "--separation", args.separation, "--dt", str(args.dt),
               "--periods", str(args.periods)]
        proc = subprocess.run(["perf", "record", "-q", "-e", "cpu-clock", "-F", "4000", "-o",
                               str(data), *cmd], env=env, stderr=subprocess.PIPE, text=True)
        tail = [l for l in proc.stderr.splitlines() if "per step" in l]
        if proc.returncode != 0:
            raise SystemExit(proc.stderr[-2000:])
        script = subprocess.run(["perf", "script", "-i", str(data), "-F", "time,ip,sym"],
                                capture_output=True, text=True).stdout
    samples = []
    for line in script.splitlines():
        m = re.match(r"\s*([\d.]+):\s+[0-9a-f]+\s+(.*)", line)
        if m:
            samples.append((float(m.group(1)), m.group(2).strip()))
    # the measured steps lie between the child's two 1 s sleeps: the two largest gaps
    gaps = sorted(range(len(samples) - 1), key=lambda i: samples[i][0] - samples[i + 1][0])[:2]
    first, last = sorted(gaps)
    measured = [s for t, s in samples[first + 1:last + 1]]
    counts = collections.Counter(short(re.sub(r"\s*\(.*\)$", "", s)) for s in measured)
    total = len(measured)
    print(f"# {args.history} / {args.separation}, ▲ U/v_s = 250, dt = {args.dt}, "
          f"{args.periods} periods after 9 T: {total} samples; {' '.join(tail)}")
    for name, n in counts.most_common(args.top):
        print(f"{100 * n / total:6.2f} %  {name}")
    nrt = sum(n for name, n in counts.items() if name.startswith("NRT_"))
    print(f"reference counts (NRT_incref + NRT_decref): {100 * nrt / total:.1f} % of the samples")


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--history", default="graded")
    p.add_argument("--separation", default="retarded")
    p.add_argument("--dt", type=float, default=2.5e-4)
    p.add_argument("--periods", type=int, default=20, help="periods measured")
    p.add_argument("--top", type=int, default=20)
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    child(args) if args.child else parent(args)


if __name__ == "__main__":
    main()
