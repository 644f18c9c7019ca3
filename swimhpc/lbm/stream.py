"""The fused stream-collide kernel of the fluid step, and the fluid diagnostics.

``fused_step(src, dst, grid, par, drive, field, macro)`` does one lattice Boltzmann step in
the pull scheme: for every node of the computed box it gathers the post-collision
populations of its upstream neighbours, ``f_q(x, t+1) <- f*_q(x - c_q, t)`` (periodic wrap),
collides them (:func:`swimhpc.lbm.collision.collide`, chosen by the type of ``par``) and
writes the new post-collision populations to ``dst``. Boundaries are not its business: the
boundary pre-pass (:mod:`swimhpc.lbm.boundary`) has already written the bounced-back values
into the solid slots that fluid nodes pull from.

How it is fast (docs/lbm.md, "Layout"; measured by benchmarks/lbm_speed.py): the planes
layout of :mod:`swimhpc.lbm.layout`; per (x, y) row a small row buffer in L1 (a constant
pitch, so LLVM can prove the 19 rows disjoint and vectorise the collision over z); the row
written out with non-temporal (streaming) stores of whole cache lines, which skip the
write-allocate read; ``prange`` over x, the outermost index.

Arguments (lattice units):

* ``src``, ``dst``: the aligned planes (:func:`swimhpc.lbm.layout.planes`) of the current
  and the next population buffer;
* ``grid``: :class:`Grid` -- shape, plane pitch and the computed box [x0, x1) x [0, ny) x
  [z0, z1) (the wall layers outside it are never computed; solid nodes inside it are, and
  their values are never read by fluid nodes);
* ``par``: the collision parameters (:class:`swimhpc.lbm.collision.BGK`, ``MRT``, or a
  registered operator's);
* ``drive``: (Fx, Fy, Fz), the uniform body-force density of this step, or ``None`` (no
  body force: the forcing terms are removed at compile time);
* ``field``: ``None`` or the flat force-density field (the (nx, ny, nz, 3) buffer raveled),
  added to the drive;
* ``macro``: ``None`` or (rho, u), flat views of the (nx, ny, nz) and (nx, ny, nz, 3) buffers
  that receive the density and the velocity u = (sum c f + F/2)/rho of the step.

``None`` arguments are pruned at compile time: an effect that is off costs nothing.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from llvmlite import ir
from numba import prange, types
from numba.extending import intrinsic

from swimhpc.compiled import njit
from swimhpc.lbm.collision import CHUNK, RB, collide, node_force, node_moments
from swimhpc.lbm.lattice import CX, CY, CZ

#: fast-math flags of the kernels: no NaN/inf/signed-zero assumptions let LLVM drop the
#: products with the lattice's zero components; no reassociation, no contraction, so results
#: do not depend on vector width or thread count. The kernels use numpy's error model (a
#: division by zero gives inf, no test in the loop); a NaN is found by the checks.
FLAGS = {"nnan", "ninf", "nsz"}


class Grid(NamedTuple):
    nx: int
    ny: int
    nz: int
    pitch: int
    x0: int
    x1: int
    z0: int
    z1: int


@intrinsic
def _stream_line(typingctx, dst, di, src, si):
    """Store the 64 bytes src[si:] to dst[di:] with one non-temporal vector store (dst[di]
    must be 64-byte aligned). numba has no flag for streaming stores: the store is emitted
    as an aligned LLVM vector store tagged !nontemporal."""
    if not (isinstance(dst, types.Array) and isinstance(src, types.Array)
            and dst.dtype == src.dtype):
        return None
    lanes = 64 // (dst.dtype.bitwidth // 8)
    sig = types.void(dst, di, src, si)

    def codegen(context, builder, signature, args):
        dval, dindex, sval, sindex = args
        darr = context.make_array(signature.args[0])(context, builder, dval)
        sarr = context.make_array(signature.args[2])(context, builder, sval)
        vty = ir.VectorType(context.get_data_type(signature.args[0].dtype), lanes)
        sptr = builder.bitcast(builder.gep(sarr.data, [sindex]), vty.as_pointer())
        dptr = builder.bitcast(builder.gep(darr.data, [dindex]), vty.as_pointer())
        value = builder.load(sptr, align=signature.args[2].dtype.bitwidth // 8)
        store = builder.store(value, dptr, align=64)
        store.set_metadata("nontemporal",
                           builder.module.add_metadata([ir.Constant(ir.IntType(32), 1)]))
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _load(typingctx, arr, i):
    """arr[i] of a 1-D array without numba's negative-index wrap-around (which blocks the
    vectorisation of loops whose index the compiler cannot prove non-negative); i >= 0."""
    if not (isinstance(arr, types.Array) and isinstance(i, types.Integer)):
        return None
    sig = arr.dtype(arr, i)

    def codegen(context, builder, signature, args):
        a, index = args
        ary = context.make_array(signature.args[0])(context, builder, a)
        return builder.load(builder.gep(ary.data, [index]))

    return sig, codegen


@intrinsic
def _store(typingctx, arr, i, value):
    """arr[i] = value (cast to the array's type), without wrap-around; i >= 0."""
    if not (isinstance(arr, types.Array) and isinstance(i, types.Integer)):
        return None
    sig = types.void(arr, i, value)

    def codegen(context, builder, signature, args):
        a, index, v = args
        ary = context.make_array(signature.args[0])(context, builder, a)
        v = context.cast(builder, v, signature.args[2], signature.args[0].dtype)
        builder.store(v, builder.gep(ary.data, [index]))
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _store_fence(typingctx):
    """A full memory fence: orders the weakly ordered streaming stores before the threads
    join (an x86 mfence)."""
    sig = types.void()

    def codegen(context, builder, signature, args):
        builder.fence("seq_cst")
        return context.get_dummy_value()

    return sig, codegen


@njit(inline="always")
def _pull_row(src, rb, grid, x, y, za, zb):
    """rb[q, z - za] = src[q, x - cx, y - cy, z - cz] for z in [za, zb), periodic."""
    nx, ny, nz = grid.nx, grid.ny, grid.nz
    for q in range(19):
        xs = x - CX[q]
        if xs < 0:
            xs += nx
        elif xs >= nx:
            xs -= nx
        ys = y - CY[q]
        if ys < 0:
            ys += ny
        elif ys >= ny:
            ys -= ny
        base = q * grid.pitch + (xs * ny + ys) * nz
        cz = CZ[q]
        out = q * RB - za
        lo = za
        hi = zb
        if cz == 1 and lo == 0:
            _store(rb, out, _load(src, base + nz - 1))
            lo = 1
        if cz == -1 and hi == nz:
            _store(rb, out + nz - 1, _load(src, base))
            hi = nz - 1
        shift = base - cz
        for z in range(lo, hi):
            _store(rb, out + z, _load(src, shift + z))


@njit(inline="always")
def _push_row(dst, rb, start, n, pitch):
    """dst[q * pitch + start + k] = rb[q * RB + k], k < n; whole aligned lines streamed."""
    lanes = 64 // dst.itemsize
    for q in range(19):
        d = q * pitch + start
        r = q * RB
        k = 0
        head = (-d) % lanes
        if head > n:
            head = n
        while k < head:
            _store(dst, d + k, _load(rb, r + k))
            k += 1
        while k + lanes <= n:
            _stream_line(dst, d + k, rb, r + k)
            k += lanes
        while k < n:
            _store(dst, d + k, _load(rb, r + k))
            k += 1


@njit(inline="always", fastmath=FLAGS, error_model="numpy")
def _chunk(src, dst, rb, grid, par, fx0, fy0, fz0, field, macro, x, y, za, zb):
    """Pull, collide and push the nodes za <= z < zb of the row (x, y)."""
    row = (x * grid.ny + y) * grid.nz
    _pull_row(src, rb, grid, x, y, za, zb)
    for k in range(zb - za):    # k from 0: the compiler sees rb's index >= 0
        idx = row + za + k
        fx = fx0
        fy = fy0
        fz = fz0
        if field is not None:
            fx += _load(field, 3 * idx)
            fy += _load(field, 3 * idx + 1)
            fz += _load(field, 3 * idx + 2)
        rho, ux, uy, uz = collide(rb, k, idx, fx, fy, fz, par)
        if macro is not None:
            _store(macro[0], idx, rho)
            _store(macro[1], 3 * idx, ux)
            _store(macro[1], 3 * idx + 1, uy)
            _store(macro[1], 3 * idx + 2, uz)
    _push_row(dst, rb, row + za, zb - za, grid.pitch)


@njit(inline="always")
def _drive_force(drive):
    """The body force (fx, fy, fz) of the drive; None (no body force): zero, and the Guo
    terms fold away at compile time."""
    if drive is None:
        return 0.0, 0.0, 0.0
    return drive[0], drive[1], drive[2]


@njit(inline="always", fastmath=FLAGS, error_model="numpy")
def _plane(src, dst, grid, par, drive, field, macro, x):
    """The fused step of the nodes x = const of the computed box, row by row, for rows of
    at most CHUNK nodes (the row buffer's capacity): no chunk loop, inside one the
    collision loop does not vectorise (measured: 2x slower)."""
    fx0, fy0, fz0 = _drive_force(drive)
    rb = np.empty(19 * RB, dtype=src.dtype)
    for y in range(grid.ny):
        _chunk(src, dst, rb, grid, par, fx0, fy0, fz0, field, macro, x, y, grid.z0, grid.z1)
    _store_fence()


@njit(inline="always", fastmath=FLAGS, error_model="numpy")
def _plane_long(src, dst, grid, par, drive, field, macro, x):
    """The same for rows longer than CHUNK nodes: each row in chunks of CHUNK."""
    fx0, fy0, fz0 = _drive_force(drive)
    rb = np.empty(19 * RB, dtype=src.dtype)
    for y in range(grid.ny):
        za = grid.z0
        while za < grid.z1:
            zb = min(za + CHUNK, grid.z1)
            _chunk(src, dst, rb, grid, par, fx0, fy0, fz0, field, macro, x, y, za, zb)
            za = zb
    _store_fence()


# Two kernels, each with one inlined copy of the collision (the copy is most of a kernel's
# compile time: docs/lbm.md, "Compilation"): rows that fit the row buffer and longer rows.
# :func:`step_kernel` picks one.


@njit(parallel=True, fastmath=FLAGS, error_model="numpy")
def fused_step(src, dst, grid, par, drive, field, macro):
    """One step, the x planes shared among the threads (``prange``); rows of at most CHUNK
    nodes (a longer row would overrun the row buffer: refused)."""
    if grid.z1 - grid.z0 > CHUNK:
        raise ValueError("fused_step: rows longer than CHUNK nodes need fused_step_long")
    for x in prange(grid.x0, grid.x1):
        _plane(src, dst, grid, par, drive, field, macro, x)


@njit(parallel=True, fastmath=FLAGS, error_model="numpy")
def fused_step_long(src, dst, grid, par, drive, field, macro):
    """One step of a grid whose rows are longer than CHUNK nodes (in chunks)."""
    for x in prange(grid.x0, grid.x1):
        _plane_long(src, dst, grid, par, drive, field, macro, x)


def step_kernel(grid):
    """The fused-step kernel for the grid's row length."""
    return fused_step if grid.z1 - grid.z0 <= CHUNK else fused_step_long


# ---------------------------------------------------------------------------------------
# diagnostics (read only; per-plane partial results, reduced in a fixed order)

#: columns of :func:`plane_stats`
STAT_MASS, STAT_JX, STAT_JY, STAT_JZ, STAT_RHO_MIN, STAT_RHO_MAX, STAT_U2_MAX, \
    STAT_DEV2_MAX, STAT_NONFINITE, STAT_NODES, NSTAT = range(11)


@njit(parallel=True)
def plane_stats(planes, grid, solid, drive, field, u_ref, out):
    """Per x plane over the fluid nodes (``solid`` None: all nodes) of the *post-collision*
    populations after a step whose force was drive (+ field): mass sum rho, momentum
    sum rho u with u = (sum c f - F/2)/rho (the velocity at the time of the step), min and
    max rho, max |u|^2, max |u - u_ref e_y|^2, the number of nodes with a non-finite
    population, and the number of fluid nodes. ``out`` has shape (nx, NSTAT)."""
    nx, ny, nz, pitch = grid.nx, grid.ny, grid.nz, grid.pitch
    fx0, fy0, fz0 = drive
    for x in prange(nx):
        mass = 0.0
        jxs = 0.0
        jys = 0.0
        jzs = 0.0
        rmin = np.inf
        rmax = -np.inf
        u2max = 0.0
        d2max = 0.0
        bad = 0
        nodes = 0
        for y in range(ny):
            for z in range(nz):
                idx = (x * ny + y) * nz + z
                if solid is not None and solid[idx] != 0:
                    continue
                nodes += 1
                drho, jx, jy, jz = node_moments(planes, pitch, idx)
                if not np.isfinite(drho):
                    bad += 1
                    continue
                fx, fy, fz = node_force(fx0, fy0, fz0, field, idx)
                rho = 1.0 + drho
                mx = jx - 0.5 * fx
                my = jy - 0.5 * fy
                mz = jz - 0.5 * fz
                mass += rho
                jxs += mx
                jys += my
                jzs += mz
                rmin = min(rmin, rho)
                rmax = max(rmax, rho)
                u2 = (mx * mx + my * my + mz * mz) / (rho * rho)
                u2max = max(u2max, u2)
                dy = my / rho - u_ref
                d2max = max(d2max, (mx * mx + mz * mz) / (rho * rho) + dy * dy)
        out[x, STAT_MASS] = mass
        out[x, STAT_JX] = jxs
        out[x, STAT_JY] = jys
        out[x, STAT_JZ] = jzs
        out[x, STAT_RHO_MIN] = rmin
        out[x, STAT_RHO_MAX] = rmax
        out[x, STAT_U2_MAX] = u2max
        out[x, STAT_DEV2_MAX] = d2max
        out[x, STAT_NONFINITE] = bad
        out[x, STAT_NODES] = nodes


@njit(parallel=True)
def velocity_field(planes, grid, drive, field, rho_out, u_out):
    """rho and u = (sum c f - F/2)/rho of every node from post-collision populations (for
    samples and tests; the fused step writes them itself when ``macro`` is given)."""
    nx, ny, nz, pitch = grid.nx, grid.ny, grid.nz, grid.pitch
    fx0, fy0, fz0 = drive
    for x in prange(nx):
        for y in range(ny):
            for z in range(nz):
                idx = (x * ny + y) * nz + z
                drho, jx, jy, jz = node_moments(planes, pitch, idx)
                fx, fy, fz = node_force(fx0, fy0, fz0, field, idx)
                rho = 1.0 + drho
                rho_out[idx] = rho
                u_out[3 * idx] = (jx - 0.5 * fx) / rho
                u_out[3 * idx + 1] = (jy - 0.5 * fy) / rho
                u_out[3 * idx + 2] = (jz - 0.5 * fz) / rho
