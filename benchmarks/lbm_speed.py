"""Speed of the lattice Boltzmann fluid step against the machine's memory bandwidth and lbmpy.

    .venv/bin/python benchmarks/lbm_speed.py [--sizes 64 128] [--threads 1 2] [--repeats 5]
        [--no-lbmpy] [--scan-padding] [--costs] [--collision-forms] [--compile-times]

Prints, in one run (so that the ratios share the machine's state):

* the memory bandwidth from a STREAM-like triad a[i] = b[i] + s c[i] (numba, ``prange``),
  counted as 32 bytes per element: two reads, one write and the write-allocate read of the
  written line;
* the roofline of a D3Q19 cell update from it: 456 bytes per float64 update (19 reads +
  19 writes + 19 write-allocate reads), 228 per float32 update;
* MLUPS (million lattice-cell updates per second) of the fused stream-collide step
  (``swimhpc.lbm.stream.fused_step``: periodic box, BGK, no force) for every size, thread
  count and precision, its fraction of the roofline, and lbmpy's MLUPS on the same grid and
  collision (SRT, D3Q19, compressible second-order equilibrium, generated C with AVX-512 and
  OpenMP; the faster of lbmpy with and without its streaming stores; lbmpy's kernel alone,
  its periodic ghost-layer exchange not timed, while our figure includes the periodic wrap);
* ``--costs``: the cost of the body force (Guo terms), of the walls (boundary pre-pass and
  the wall layers) and of MRT relative to the bare step, and of an off effect (the same
  scene with body force and walls off against the bare kernel);
* ``--scan-padding``: MLUPS against the padding between the population planes;
* ``--collision-forms``: the BGK collision as written (the 9 pairs of opposite velocities
  unrolled, :mod:`swimhpc.lbm.collision`) against the same equations as one loop over the 19
  populations (:func:`rolled_bgk` below, registered as an operator of its own), and the two
  results' largest difference after the timed steps (round-off only);
* ``--compile-times``: seconds to compile one fused-step kernel per operator and precision,
  each in a fresh process with an empty numba cache (what a fresh machine pays once).

Every figure is the best of ``--repeats`` batches of steps (a batch: 4 steps); ours and
lbmpy's alternate, so a change in the machine's load hits both. The load average is printed
before and after. lbmpy is an optional dependency: ``pip install -e ".[bench]"``.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numba
import numpy as np

from typing import NamedTuple

from swimhpc.compiled import njit
from swimhpc.lbm import collision, layout, stream
from swimhpc.lbm.collision import RB, node_moments
from swimhpc.lbm.lattice import CX, CY, CZ, W
from swimhpc.lbm.stepper import raw_state, set_equilibrium

BYTES_PER_UPDATE = {"float64": 19 * 3 * 8, "float32": 19 * 3 * 4}
BATCH = 4


def load() -> str:
    return "/".join(f"{x:.2f}" for x in os.getloadavg())


# ---------------------------------------------------------------------------------------
# memory bandwidth


@njit(parallel=True)
def _triad(a, b, c, s):
    for i in numba.prange(a.size):
        a[i] = b[i] + s * c[i]


def triad_bandwidth(threads: int, repeats: int, n: int = 1 << 25) -> float:
    """GB/s of the triad (32 bytes per element, write-allocate counted)."""
    numba.set_num_threads(threads)
    a, b, c = np.zeros(n), np.ones(n), np.full(n, 2.0)
    _triad(a, b, c, 3.0)
    best = min(_timed(lambda: _triad(a, b, c, 3.0)) for _ in range(repeats))
    return 32.0 * n / best / 1e9


def _timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


# ---------------------------------------------------------------------------------------
# our kernel


class Ours:
    def __init__(self, n: int, dtype: str, par=None, force=None, pad_lines=None):
        self.state = raw_state((n, n, n), dtype)
        if pad_lines is not None:    # the same grid with another plane padding
            lay = layout.make_layout((n, n, n), dtype, pad_lines)
            length = layout.buffer_length(lay)
            buffers = {k: np.zeros(length, dtype) for k in ("populations_a", "populations_b")}
            from swimhpc.lbm.stepper import FluidState, _grid

            self.state = FluidState(lay, _grid(lay, ()), buffers)
        set_equilibrium(self.state, 1.0, (0.0, 0.01, 0.0))
        self.par = par or collision.BGK(1.0 / 0.8)
        self.force = force
        self.cells = n ** 3

    def batch(self) -> None:
        st = self.state
        for _ in range(BATCH):
            stream.fused_step(st.current, st.following, st.grid, self.par, self.force, None,
                              None)
            st.step += 1


# ---------------------------------------------------------------------------------------
# the reference form of the collision: one loop over the 19 populations


class RolledBGK(NamedTuple):
    omega: float


@njit(inline="always")
def rolled_bgk(rb, k, idx, fx, fy, fz, par):
    """BGK with Guo forcing, the equations of swimhpc.lbm.collision as loops over q."""
    drho, jx, jy, jz = node_moments(rb, RB, k)
    rho = 1.0 + drho
    ux = (jx + 0.5 * fx) / rho
    uy = (jy + 0.5 * fy) / rho
    uz = (jz + 0.5 * fz) / rho
    usq = 1.5 * (ux * ux + uy * uy + uz * uz)
    for q in range(19):
        h = np.float64(rb[q * RB + k])
        cu = CX[q] * ux + CY[q] * uy + CZ[q] * uz
        eq = W[q] * (drho + rho * (3.0 * cu + 4.5 * cu * cu - usq))
        s = W[q] * (3.0 * ((CX[q] - ux) * fx + (CY[q] - uy) * fy + (CZ[q] - uz) * fz)
                    + 9.0 * cu * (CX[q] * fx + CY[q] * fy + CZ[q] * fz))
        rb[q * RB + k] = h - par.omega * (h - eq + 0.5 * s) + s
    return rho, ux, uy, uz


collision.register(RolledBGK, rolled_bgk)


# ---------------------------------------------------------------------------------------
# lbmpy


class Lbmpy:
    """lbmpy's SRT stream-collide kernel on (n + 2)^3 fields with one ghost layer, layout
    fzyx (structure of arrays, x fastest), 64-byte aligned."""

    def __init__(self, n: int, dtype: str, threads: int, streaming: bool):
        import pystencils as ps
        from lbmpy import LBMConfig, LBMOptimisation, LBStencil, Method, Stencil, create_lb_function
        from pystencils.codegen.config import CpuOptions, OpenMpOptions, VectorizationOptions

        src, dst = ps.fields(f"src(19), dst(19): {dtype}[3D]", layout="fzyx")
        cfg = LBMConfig(stencil=LBStencil(Stencil.D3Q19), method=Method.SRT,
                        relaxation_rate=1.0 / 0.8, compressible=True)
        opt = LBMOptimisation(symbolic_field=src, symbolic_temporary_field=dst, cse_global=True)
        cpu = CpuOptions(openmp=OpenMpOptions(enable=True, num_threads=threads),
                         vectorize=VectorizationOptions(enable=True, assume_inner_stride_one=True,
                                                        use_nontemporal_stores=streaming))
        config = ps.CreateKernelConfig(target=ps.Target.X86_AVX512, cpu=cpu,
                                       default_dtype=dtype, ghost_layers=1)
        self.kernel = create_lb_function(lbm_config=cfg, lbm_optimisation=opt, config=config)
        self.a, self.b = self._field(n, dtype), self._field(n, dtype)
        self.cells = n ** 3

    @staticmethod
    def _field(n: int, dtype: str) -> np.ndarray:
        size = 19 * (n + 2) ** 3
        raw = np.empty(size + 64, dtype)
        skip = (-raw.ctypes.data % 64) // raw.itemsize
        arr = raw[skip: skip + size].reshape(19, n + 2, n + 2, n + 2).transpose(3, 2, 1, 0)
        arr[...] = 1.0 / 19.0
        return arr

    def batch(self) -> None:
        for _ in range(BATCH):
            self.kernel(src=self.a, dst=self.b)
            self.a, self.b = self.b, self.a


def mlups(runner, repeats: int) -> float:
    runner.batch()                       # compile / warm up
    best = min(_timed(runner.batch) for _ in range(repeats))
    return runner.cells * BATCH / best / 1e6


def best_alternating(runners: dict, repeats: int) -> dict:
    """MLUPS of each runner, measured in turns (one batch each per round)."""
    for r in runners.values():
        r.batch()
    best = dict.fromkeys(runners, float("inf"))
    for _ in range(repeats):
        for name, r in runners.items():
            best[name] = min(best[name], _timed(r.batch))
    return {name: runners[name].cells * BATCH / t / 1e6 for name, t in best.items()}


# ---------------------------------------------------------------------------------------


def speed_table(args) -> None:
    bw = {}
    for th in args.threads:
        bw[th] = triad_bandwidth(th, args.repeats)
    print(f"# LBM fluid step ({platform.node()}, {os.cpu_count()} cores, numba "
          f"{numba.__version__}); load before: {load()}")
    print("| threads | triad GB/s | roofline f64 / f32 MLUPS |")
    print("|---|---|---|")
    for th in args.threads:
        print(f"| {th} | {bw[th]:.1f} | {bw[th] * 1e3 / BYTES_PER_UPDATE['float64']:.1f} / "
              f"{bw[th] * 1e3 / BYTES_PER_UPDATE['float32']:.1f} |")
    print()
    print("| grid | precision | threads | ours MLUPS | % roofline | lbmpy MLUPS | ours / lbmpy |")
    print("|---|---|---|---|---|---|---|")
    for n in args.sizes:
        for dtype in ("float64", "float32"):
            for th in args.threads:
                numba.set_num_threads(th)
                runners = {"ours": Ours(n, dtype)}
                if not args.no_lbmpy:
                    runners["lbmpy"] = Lbmpy(n, dtype, th, streaming=False)
                    runners["lbmpy_nt"] = Lbmpy(n, dtype, th, streaming=True)
                m = best_alternating(runners, args.repeats)
                roof = bw[th] * 1e3 / BYTES_PER_UPDATE[dtype]
                if args.no_lbmpy:
                    peer = ratio = "—"
                else:
                    best_peer = max(m["lbmpy"], m["lbmpy_nt"])
                    peer = f"{best_peer:.1f} ({m['lbmpy']:.1f} / {m['lbmpy_nt']:.1f} NT)"
                    ratio = f"{m['ours'] / best_peer:.2f}"
                print(f"| {n}^3 | {dtype} | {th} | {m['ours']:.1f} | "
                      f"{100 * m['ours'] / roof:.0f} % | {peer} | {ratio} |", flush=True)
                del runners
    print(f"\nload after: {load()}")


def cost_table(args) -> None:
    from swimhpc.lbm.boundary import WallCoupling
    from swimhpc.lbm.forcing import Drive
    from swimhpc.lbm.stepper import Limits, Stepper

    n = max(args.sizes)
    rates = {"e": 1.19, "eps": 1.4, "q": 1.2, "pi": 1.4, "m": 1.98}

    class Walled:
        def __init__(self, n, dtype):
            st = raw_state((n + 2, n, n + 2), dtype, wall_axes=(0, 2))
            set_equilibrium(st, 1.0, (0.0, 0.01, 0.0))
            drive = Drive(0.01, 2 * np.pi / 2000, 0.8, body_force=True)
            self.stepper = Stepper(st, collision.BGK(1.0 / 0.8), drive,
                                   [WallCoupling(st, drive)], Limits(check_every=10 ** 9))
            self.cells = n ** 3        # fluid cells, as the bare step's

        def batch(self):
            self.stepper.advance(self.stepper.state.step + BATCH)

    print(f"\n# cost of the drive, the walls and MRT ({n}^3 fluid cells, float64); "
          f"load before: {load()}")
    print("| threads | bare BGK | + body force | + body force + walls (stepper) | MRT | "
          "body force | walls | MRT |")
    print("|---|---|---|---|---|---|---|---|")
    for th in args.threads:
        numba.set_num_threads(th)
        runners = {"bare": Ours(n, "float64"),
                   "force": Ours(n, "float64", force=(0.0, 1e-6, 0.0)),
                   "walls": Walled(n, "float64"),
                   "mrt": Ours(n, "float64", par=collision.mrt_parameters(0.8, rates))}
        m = best_alternating(runners, args.repeats)
        print(f"| {th} | {m['bare']:.1f} | {m['force']:.1f} | {m['walls']:.1f} | "
              f"{m['mrt']:.1f} | +{100 * (m['bare'] / m['force'] - 1):.1f} % | "
              f"+{100 * (m['force'] / m['walls'] - 1):.1f} % | "
              f"+{100 * (m['bare'] / m['mrt'] - 1):.1f} % |", flush=True)
        del runners
    print(f"\nload after: {load()}")


def padding_table(args) -> None:
    n = max(args.sizes)
    numba.set_num_threads(args.threads[0])
    print(f"\n# padding between the planes ({n}^3, float64, {args.threads[0]} thread(s)); "
          f"load before: {load()}; default {layout.PAD_LINES} lines")
    pads = (0, 1, 8, 16, 33, 65, 129)
    runners = {p: Ours(n, "float64", pad_lines=p) for p in pads}
    m = best_alternating(runners, args.repeats)
    print("| padding (cache lines) | MLUPS |")
    print("|---|---|")
    for p in pads:
        print(f"| {p} | {m[p]:.1f} |")
    print(f"\nload after: {load()}")


def forms_table(args) -> None:
    print(f"\n# collision forms (BGK + body force, float64); load before: {load()}")
    print("| grid | threads | pairs unrolled MLUPS | rolled loop MLUPS | unrolled / rolled | "
          "max difference |")
    print("|---|---|---|---|---|---|")
    force = (0.0, 1e-6, 0.0)
    for n in args.sizes:
        for th in args.threads:
            numba.set_num_threads(th)
            runners = {"pairs": Ours(n, "float64", force=force),
                       "rolled": Ours(n, "float64", par=RolledBGK(1.0 / 0.8), force=force)}
            m = best_alternating(runners, args.repeats)
            a, b = (r.state.populations() for r in runners.values())
            print(f"| {n}^3 | {th} | {m['pairs']:.1f} | {m['rolled']:.1f} | "
                  f"{m['pairs'] / m['rolled']:.2f} | {np.abs(a - b).max():.1e} |", flush=True)
            del runners
    print(f"\nload after: {load()}")


_COMPILE_ONE = """
import sys, time
sys.path.insert(0, {bench!r})
from lbm_speed import Ours, RATES
from swimhpc.lbm import collision
par = collision.BGK(1 / 0.8) if {op!r} == "bgk" else collision.mrt_parameters(0.8, RATES)
runner = Ours(8, {dtype!r}, par=par, force=(0.0, 1e-6, 0.0))
t = time.perf_counter()
runner.batch()
print(time.perf_counter() - t)
"""

#: the free MRT rates of the compile-time figures (those of the test suite)
RATES = {"e": 1.19, "eps": 1.4, "q": 1.2, "pi": 1.4, "m": 1.98}


def compile_table(args) -> None:
    """Seconds to compile one fused-step kernel (one operator and precision, body force on),
    each in a fresh process with an empty numba cache folder: what a fresh machine pays
    once per kernel (the test suite compiles about ten)."""
    import subprocess
    import sys
    import tempfile

    print(f"\n# compile time of one fused-step kernel (empty cache); load before: {load()}")
    print("| operator | precision | compile s |")
    print("|---|---|---|")
    bench = os.path.dirname(os.path.abspath(__file__))
    for op in ("bgk", "mrt"):
        for dtype in ("float64", "float32"):
            with tempfile.TemporaryDirectory() as cache:
                env = dict(os.environ, NUMBA_CACHE_DIR=cache)
                out = subprocess.run([sys.executable, "-c", _COMPILE_ONE.format(
                    bench=bench, op=op, dtype=dtype)], env=env, check=True,
                    capture_output=True, text=True).stdout
            print(f"| {op} | {dtype} | {float(out.split()[-1]):.1f} |", flush=True)
    print(f"\nload after: {load()}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[64, 128])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-lbmpy", action="store_true")
    ap.add_argument("--scan-padding", action="store_true")
    ap.add_argument("--costs", action="store_true")
    ap.add_argument("--collision-forms", action="store_true")
    ap.add_argument("--compile-times", action="store_true")
    ap.add_argument("--no-speed", action="store_true", help="skip the main table")
    args = ap.parse_args()
    if not args.no_speed:
        speed_table(args)
    if args.costs:
        cost_table(args)
    if args.scan_padding:
        padding_table(args)
    if args.collision_forms:
        forms_table(args)
    if args.compile_times:
        compile_table(args)


if __name__ == "__main__":
    main()
