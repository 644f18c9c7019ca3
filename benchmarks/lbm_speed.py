"""Speed of the lattice Boltzmann fluid step against the machine's memory bandwidth and lbmpy.

    .venv/bin/python benchmarks/lbm_speed.py [--sizes 64 128] [--threads 1 2] [--repeats 5]
        [--precisions float64 float32] [--no-lbmpy] [--phases] [--scan-padding] [--costs]
        [--collision-forms] [--compile-times]

Prints, in one run (so that the ratios share the machine's state):

* the memory bandwidth from a STREAM-like triad a[i] = b[i] + s c[i] (numba, ``prange``),
  counted as 32 bytes per element: two reads, one write and the write-allocate read of the
  written line;
* the roofline of a D3Q19 cell update from it: 456 bytes per float64 update (19 reads +
  19 writes + 19 write-allocate reads), 228 per float32 update;
* MLUPS (million lattice-cell updates per second) of the fused stream-collide step the
  stepper uses (``swimhpc.lbm.stream.step_kernel``: for these grids ``fused_step_grouped``,
  with the next row prefetched; periodic box, BGK, no force) for every size, thread count and
  precision, its fraction of the roofline; in the same run the same step without the
  prefetches (``fused_step``), the *copy floor* (the 19 populations copied row by row with the
  same streaming stores and no arithmetic: what any kernel with this memory traffic can at
  most reach, no roofline assumption in it), and lbmpy's MLUPS on the same grid and collision
  (SRT, D3Q19, compressible second-order equilibrium, generated C with OpenMP and the widest
  vector instructions of the host, AVX-512 or AVX2; the faster of lbmpy with and without its
  streaming stores; lbmpy's kernel alone, its periodic ghost-layer exchange not timed, while
  our figure includes the periodic wrap);
* ``--costs``: the cost of the body force (Guo terms), of the walls (boundary pre-pass and
  the wall layers) and of MRT relative to the bare step, and of an off effect (the same
  scene with body force and walls off against the bare kernel);
* ``--phases``: at the largest size, float64, per thread count: the collision alone
  (BGK and MRT, both with Guo forcing, on a row buffer that stays in cache: no memory
  traffic), against the whole step and the copy floor; and the walls' boundary pre-pass of
  that box in the links' order (population, then node) against node order;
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
    def __init__(self, n: int, dtype: str, par=None, force=None, pad_lines=None, kernel=None):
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
        self.kernel = kernel or stream.step_kernel(self.state.grid)

    def batch(self) -> None:
        st = self.state
        for _ in range(BATCH):
            self.kernel(st.current, st.following, st.grid, self.par, self.force, None, None)
            st.step += 1


@njit(parallel=True)
def _copy_rows(src, dst, pitch, nx, ny, nz):
    """dst = src population by population, row by row, with whole-line streaming stores:
    the fused step's memory traffic (19 rows read, 19 streamed out per (x, y)) without its
    arithmetic. nz * itemsize must be a multiple of 64 (rows line-aligned)."""
    lanes = 64 // src.itemsize
    for x in numba.prange(nx):
        for y in range(ny):
            for q in range(19):
                b = q * pitch + (x * ny + y) * nz
                for z in range(0, nz, lanes):
                    stream._stream_line(dst, b + z, src, b + z)
        stream._store_fence()


class CopyFloor(Ours):
    """The copy floor on the same planes as :class:`Ours` (rows of whole cache lines only:
    :meth:`fits`)."""

    @staticmethod
    def fits(n: int, dtype: str) -> bool:
        """Whether rows of n nodes are whole cache lines (the streaming stores need it)."""
        return n * np.dtype(dtype).itemsize % 64 == 0

    def __init__(self, n: int, dtype: str):
        if not self.fits(n, dtype):
            raise ValueError(f"--sizes {n}: the copy floor needs rows of whole 64-byte lines "
                             f"({n} {dtype} nodes are {n * np.dtype(dtype).itemsize} bytes)")
        super().__init__(n, dtype)

    def batch(self) -> None:
        st, g = self.state, self.state.grid
        for _ in range(BATCH):
            _copy_rows(st.current, st.following, g.pitch, g.nx, g.ny, g.nz)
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
        config = ps.CreateKernelConfig(target=vector_target(), cpu=cpu,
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


def vector_target():
    """lbmpy's widest vector target the host has: AVX-512 where the CPU has it (e.g. the
    machine of the first figures), else AVX2 (e.g. this project's AMD EPYC Zen 3 VMs)."""
    import llvmlite.binding as llvm
    import pystencils as ps

    features = llvm.get_host_cpu_features()
    return ps.Target.X86_AVX512 if features.get("avx512f") else ps.Target.X86_AVX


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
    import llvmlite.binding as llvm

    target = "" if args.no_lbmpy else f", lbmpy target {vector_target().name}"
    print(f"# LBM fluid step ({platform.node()}, {os.cpu_count()} cores, "
          f"{llvm.get_host_cpu_name()}, numba {numba.__version__}{target}); "
          f"load before: {load()}")
    print("| threads | triad GB/s | roofline f64 / f32 MLUPS |")
    print("|---|---|---|")
    for th in args.threads:
        print(f"| {th} | {bw[th]:.1f} | {bw[th] * 1e3 / BYTES_PER_UPDATE['float64']:.1f} / "
              f"{bw[th] * 1e3 / BYTES_PER_UPDATE['float32']:.1f} |")
    print()
    print("| grid | precision | threads | ours MLUPS | % roofline | without prefetch | "
          "copy floor | lbmpy MLUPS | ours / lbmpy |")
    print("|---|---|---|---|---|---|---|---|---|")
    for n in args.sizes:
        for dtype in args.precisions:
            for th in args.threads:
                numba.set_num_threads(th)
                runners = {"ours": Ours(n, dtype),
                           "plain": Ours(n, dtype, kernel=stream.fused_step)}
                if CopyFloor.fits(n, dtype):
                    runners["floor"] = CopyFloor(n, dtype)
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
                floor = f"{m['floor']:.1f}" if "floor" in m else "—"
                print(f"| {n}^3 | {dtype} | {th} | {m['ours']:.1f} | "
                      f"{100 * m['ours'] / roof:.0f} % | {m['plain']:.1f} | {floor} | "
                      f"{peer} | {ratio} |", flush=True)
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

        def batch(self):      # the steps without the fluid checks (a run checks every
            for _ in range(BATCH):    # numerics.check_every = 100 steps)
                self.stepper.step()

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


@njit(parallel=True, fastmath=stream.FLAGS, error_model="numpy")
def _collide_in_cache(planes, grid, par, fx, fy, fz):
    """The collision of every node of the grid, each x plane's rows collided in one row
    buffer filled once from the planes (so the populations never leave the cache): the
    arithmetic of a step without its memory traffic. The forces are run-time values, so the
    Guo terms are computed."""
    for x in numba.prange(grid.nx):
        rb = np.empty(19 * RB, dtype=planes.dtype)
        for i in range(19 * RB):
            rb[i] = planes[i]
        for y in range(grid.ny):
            row = (x * grid.ny + y) * grid.nz
            for k in range(grid.nz):
                collision.collide(rb, k, row + k, fx, fy, fz, par)
        planes[x] = rb[x]        # keeps the work


class InCache(Ours):
    def batch(self) -> None:
        st = self.state
        for _ in range(BATCH):
            _collide_in_cache(st.current, st.grid, self.par, 0.0, 1e-6, 0.0)


def phases_table(args) -> None:
    from swimhpc.lbm.boundary import WallCoupling
    from swimhpc.lbm.forcing import Drive
    from swimhpc.lbm.walls import LinkList

    n = max(args.sizes)
    force = (0.0, 1e-6, 0.0)
    mrt = collision.mrt_parameters(0.8, RATES)
    print(f"\n# phases ({n}^3, float64, forced); load before: {load()}")
    print("| threads | step BGK | collision alone BGK | step MRT | collision alone MRT | "
          "copy floor |")
    print("|---|---|---|---|---|---|")
    for th in args.threads:
        numba.set_num_threads(th)
        runners = {"step": Ours(n, "float64", force=force),
                   "alone": InCache(n, "float64"),
                   "step_mrt": Ours(n, "float64", par=mrt, force=force),
                   "alone_mrt": InCache(n, "float64", par=mrt),
                   "floor": CopyFloor(n, "float64")}
        m = best_alternating(runners, args.repeats)
        print(f"| {th} | {m['step']:.1f} | {m['alone']:.1f} | {m['step_mrt']:.1f} | "
              f"{m['alone_mrt']:.1f} | {m['floor']:.1f} |", flush=True)
        del runners
    st = raw_state((n + 2, n, n + 2), "float64", wall_axes=(0, 2))
    set_equilibrium(st, 1.0, (0.0, 0.01, 0.0))
    walls = WallCoupling(st, Drive(0.01, 2 * np.pi / 2000, 0.8, body_force=True))
    links = walls.links
    by_node = np.lexsort((links.q, links.fluid))
    orders = {"population, then node (the code's)": links,
              "node, then population": LinkList(*(np.ascontiguousarray(a[by_node])
                                                  for a in links))}
    print(f"\n# walls' boundary pre-pass ({n}^3 box, {links.fluid.size} links, serial)")
    print("| link order | ms per step |")
    print("|---|---|")
    for name, ll in orders.items():
        def prepass(ll=ll):
            walls.links = ll
            walls.before_step(st, 1)
        prepass()
        best = min(_timed(prepass) for _ in range(args.repeats))
        print(f"| {name} | {1e3 * best:.2f} |")
    walls.links = links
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
    ap.add_argument("--precisions", nargs="+", default=["float64", "float32"],
                    choices=["float64", "float32"])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-lbmpy", action="store_true")
    ap.add_argument("--phases", action="store_true")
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
    if args.phases:
        phases_table(args)
    if args.scan_padding:
        padding_table(args)
    if args.collision_forms:
        forms_table(args)
    if args.compile_times:
        compile_table(args)


if __name__ == "__main__":
    main()
