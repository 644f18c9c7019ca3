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
write-allocate read; while a row collides, software prefetches of the next row's source lines,
one line of each of the 19 populations per group of GROUP nodes, so that memory works while
the core computes (without them the pull waits on memory after every row's collision:
1.6x slower on an AMD EPYC Zen 3, measured); ``prange`` over x, the outermost index.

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
from numba.core import cgutils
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


def _element_pointer(context, builder, arrtype, arr, index):
    """LLVM pointer to arr[index] of a 1-D array value (no wrap-around, no bounds check):
    the address every intrinsic below works on."""
    ary = context.make_array(arrtype)(context, builder, arr)
    return builder.gep(ary.data, [index])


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
        dty, _, sty, _ = signature.args
        vty = ir.VectorType(context.get_data_type(dty.dtype), lanes)
        sptr = builder.bitcast(_element_pointer(context, builder, sty, sval, sindex),
                               vty.as_pointer())
        dptr = builder.bitcast(_element_pointer(context, builder, dty, dval, dindex),
                               vty.as_pointer())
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
        return builder.load(_element_pointer(context, builder, signature.args[0], a, index))

    return sig, codegen


@intrinsic
def _store(typingctx, arr, i, value):
    """arr[i] = value (cast to the array's type), without wrap-around; i >= 0."""
    if not (isinstance(arr, types.Array) and isinstance(i, types.Integer)):
        return None
    sig = types.void(arr, i, value)

    def codegen(context, builder, signature, args):
        a, index, v = args
        v = context.cast(builder, v, signature.args[2], signature.args[0].dtype)
        builder.store(v, _element_pointer(context, builder, signature.args[0], a, index))
        return context.get_dummy_value()

    return sig, codegen


def _stack_array(context, builder, arrtype, n, name):
    """A 1-D array value of n elements of arrtype's dtype on the stack of the calling
    thread's function (uninitialised, as np.empty; allocated once where the function
    starts, as an LLVM alloca)."""
    ty = context.get_data_type(arrtype.dtype)
    ptr = cgutils.alloca_once(builder, ty, size=n, name=name)
    ary = context.make_array(arrtype)(context, builder)
    itemsize = context.get_abi_sizeof(ty)
    intp = context.get_value_type(types.intp)
    context.populate_array(ary, data=ptr, shape=[ir.Constant(intp, n)],
                           strides=[ir.Constant(intp, itemsize)],
                           itemsize=ir.Constant(intp, itemsize), meminfo=None)
    return ary._getvalue()


@intrinsic
def _row_buffer(typingctx, like):
    """A row buffer of 19 * RB elements of like's type on the stack (:func:`_stack_array`).
    On the stack, LLVM knows it aliases no argument array, so a collision that reads other
    arrays (MRT's coefficients, the force field) vectorises without run-time overlap checks:
    over a group's few nodes those checks do not pay and LLVM left the whole collision
    scalar (measured: forced MRT in groups 2x slower than in whole rows)."""
    if not isinstance(like, types.Array):
        return None
    arrty = types.Array(like.dtype, 1, "C")

    def codegen(context, builder, signature, args):
        return _stack_array(context, builder, signature.return_type, 19 * RB, "row_buffer")

    return arrty(like), codegen


@intrinsic(prefer_literal=True)
def _stack_buffer(typingctx, n):
    """n float64 on the stack (:func:`_stack_array`; n a compile-time constant, e.g. a
    module-level int): small per-thread buffers beside a row buffer, such as a group's
    macroscopic output (:data:`GROUP_OUT`)."""
    if not isinstance(n, types.IntegerLiteral):
        return None
    arrty = types.Array(types.float64, 1, "C")
    size = n.literal_value

    def codegen(context, builder, signature, args):
        return _stack_array(context, builder, signature.return_type, size, "stack_buffer")

    return arrty(n), codegen


@intrinsic
def _store_fence(typingctx):
    """A full memory fence: orders the weakly ordered streaming stores before the threads
    join (an x86 mfence)."""
    sig = types.void()

    def codegen(context, builder, signature, args):
        builder.fence("seq_cst")
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _prefetch(typingctx, arr, i):
    """Prefetch the cache line of arr[i] into L2 (LLVM's llvm.prefetch: a read, locality 2,
    data; an x86 prefetcht1). A hint: it never faults and changes no result."""
    if not (isinstance(arr, types.Array) and isinstance(i, types.Integer)):
        return None
    sig = types.void(arr, i)

    def codegen(context, builder, signature, args):
        a, index = args
        i8p = ir.IntType(8).as_pointer()
        ptr = builder.bitcast(_element_pointer(context, builder, signature.args[0], a, index),
                              i8p)
        i32 = ir.IntType(32)
        fn = builder.module.globals.get("llvm.prefetch.p0i8")
        if fn is None:
            fn = ir.Function(builder.module, ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32]),
                             name="llvm.prefetch.p0i8")
        builder.call(fn, [ptr, ir.Constant(i32, 0), ir.Constant(i32, 2), ir.Constant(i32, 1)])
        return context.get_dummy_value()

    return sig, codegen


#: nodes per prefetch group of the grouped kernel (a compile-time trip count, so that the
#: collision loop inside a group vectorises; one cache line of float64)
GROUP = 8
#: first row-buffer slot of the tail group (after the CHUNK slots of a row; RB - TAIL >= GROUP)
TAIL = CHUNK
assert RB - TAIL >= GROUP
#: float64 of a group's macroscopic output: the densities in [0, GROUP), then the velocities
#: (x, y, z interleaved). The collision writes them to a stack buffer and the group is copied
#: out after it: stored straight into the output arrays, which may overlap the arrays the
#: collision reads, they kept the collision scalar (2x slower)
GROUP_OUT = 4 * GROUP


@njit(inline="always")
def _source_row(grid, q, x, y):
    """Index of src[q, x - cx, y - cy, 0] (periodic in x and y): where population q of the
    row (x, y) streams from."""
    nx, ny = grid.nx, grid.ny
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
    return q * grid.pitch + (xs * ny + ys) * grid.nz


@njit(inline="always")
def _next_rows(bases, grid, x, y):
    """bases[q] = the source rows of the row after (x, y) in the kernel's order (y + 1, or
    the first row of the next plane), for the prefetches."""
    y += 1
    if y == grid.ny:
        y = 0
        x += 1
        if x == grid.nx:
            x = 0
    for q in range(19):
        bases[q] = _source_row(grid, q, x, y)


@njit(inline="always")
def _pull_row(src, rb, grid, x, y, za, zb):
    """rb[q, z - za] = src[q, x - cx, y - cy, z - cz] for z in [za, zb), periodic."""
    nz = grid.nz
    for q in range(19):
        base = _source_row(grid, q, x, y)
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
def _node(rb, k, idx, par, fx0, fy0, fz0, field):
    """Collide the node in rb's slot k (flat index idx) under the drive (fx0, fy0, fz0) plus
    the force field (where not None); (rho, ux, uy, uz) of the node."""
    fx = fx0
    fy = fy0
    fz = fz0
    if field is not None:
        fx += _load(field, 3 * idx)
        fy += _load(field, 3 * idx + 1)
        fz += _load(field, 3 * idx + 2)
    return collide(rb, k, idx, fx, fy, fz, par)


@njit(inline="always")
def _put(rho_out, u_out, i, rho, ux, uy, uz):
    """rho_out[i] = rho, u_out[3i:3i+3] = (ux, uy, uz)."""
    _store(rho_out, i, rho)
    _store(u_out, 3 * i, ux)
    _store(u_out, 3 * i + 1, uy)
    _store(u_out, 3 * i + 2, uz)


@njit(inline="always", fastmath=FLAGS, error_model="numpy")
def _chunk(src, dst, rb, grid, par, fx0, fy0, fz0, field, macro, x, y, za, zb):
    """Pull, collide and push the nodes za <= z < zb of the row (x, y)."""
    row = (x * grid.ny + y) * grid.nz
    _pull_row(src, rb, grid, x, y, za, zb)
    for k in range(zb - za):    # k from 0: the compiler sees rb's index >= 0
        idx = row + za + k
        rho, ux, uy, uz = _node(rb, k, idx, par, fx0, fy0, fz0, field)
        if macro is not None:
            _put(macro[0], macro[1], idx, rho, ux, uy, uz)
    _push_row(dst, rb, row + za, zb - za, grid.pitch)


@njit(inline="always", fastmath=FLAGS, error_model="numpy")
def _chunk_grouped(src, dst, rb, mb, bases, grid, par, fx0, fy0, fz0, field, macro, x, y,
                   za, zb):
    """The same as :func:`_chunk` for 1 <= zb - za <= CHUNK, the collision in groups of
    GROUP nodes; after each group the prefetch of one line of each of the next row's 19
    source rows (a cache line holds 64 bytes: a group's worth of float64 nodes, two of
    float32). A row that is not a multiple of GROUP ends with a tail group: slot TAIL + j of
    the row buffer gets a copy of node max(n - GROUP + j, 0), i.e. the row's last GROUP
    nodes, or, for a row shorter than GROUP, node 0 repeated and then the whole row. So the
    kernel holds one copy of the collision with a compile-time trip count: a node in two
    slots is collided twice from the same inputs, to the same bits, and the tail's own nodes
    are copied back before the push. A group's macroscopic output goes to the stack buffer
    ``mb`` (:data:`GROUP_OUT`), then to ``macro``."""
    n = zb - za
    row = (x * grid.ny + y) * grid.nz
    _pull_row(src, rb, grid, x, y, za, zb)
    _next_rows(bases, grid, x, y)
    whole = n // GROUP
    tail = n - GROUP                    # node of the tail group's slot 0 (clamped at 0)
    if whole * GROUP < n:
        for q in range(19):
            for j in range(GROUP):
                _store(rb, q * RB + TAIL + j, _load(rb, q * RB + max(tail + j, 0)))
    lanes = 64 // src.itemsize
    for g in range(whole + (whole * GROUP < n)):
        if g < whole:
            k0 = g * GROUP               # slots k0 + j hold the nodes k0 + j
            off = k0
            ahead = k0 % lanes == 0
        else:
            k0 = TAIL                    # slots TAIL + j hold the nodes max(tail + j, 0)
            off = tail
            ahead = True
        for j in range(GROUP):
            rho, ux, uy, uz = _node(rb, k0 + j, row + za + max(off + j, 0), par, fx0, fy0,
                                    fz0, field)
            if macro is not None:
                _put(mb, mb[GROUP:], j, rho, ux, uy, uz)
        if macro is not None:
            for j in range(GROUP):
                _put(macro[0], macro[1], row + za + max(off + j, 0), _load(mb, j),
                     _load(mb, GROUP + 3 * j), _load(mb, GROUP + 3 * j + 1),
                     _load(mb, GROUP + 3 * j + 2))
        if ahead:
            for q in range(19):
                _prefetch(src, bases[q] + za + max(off, 0))
    for j in range(max(whole * GROUP - tail, 0), GROUP):
        for q in range(19):
            _store(rb, q * RB + tail + j, _load(rb, q * RB + TAIL + j))
    _push_row(dst, rb, row + za, n, grid.pitch)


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
    rb = _row_buffer(src)
    for y in range(grid.ny):
        _chunk(src, dst, rb, grid, par, fx0, fy0, fz0, field, macro, x, y, grid.z0, grid.z1)
    _store_fence()


@njit(inline="always", fastmath=FLAGS, error_model="numpy")
def _plane_grouped(src, dst, grid, par, drive, field, macro, x):
    """The fused step of the plane x for rows of at most CHUNK nodes, with the prefetches
    of :func:`_chunk_grouped`."""
    fx0, fy0, fz0 = _drive_force(drive)
    rb = _row_buffer(src)
    mb = _stack_buffer(GROUP_OUT)
    bases = np.empty(19, dtype=np.int64)
    for y in range(grid.ny):
        _chunk_grouped(src, dst, rb, mb, bases, grid, par, fx0, fy0, fz0, field, macro, x, y,
                       grid.z0, grid.z1)
    _store_fence()


@njit(inline="always", fastmath=FLAGS, error_model="numpy")
def _plane_long(src, dst, grid, par, drive, field, macro, x):
    """The same for rows longer than CHUNK nodes: each row in chunks of CHUNK."""
    fx0, fy0, fz0 = _drive_force(drive)
    rb = _row_buffer(src)
    for y in range(grid.ny):
        za = grid.z0
        while za < grid.z1:
            zb = min(za + CHUNK, grid.z1)
            _chunk(src, dst, rb, grid, par, fx0, fy0, fz0, field, macro, x, y, za, zb)
            za = zb
    _store_fence()


# Three kernels, each with one inlined copy of the collision (the copy is most of a kernel's
# compile time: docs/lbm.md, "Compilation"): rows of at most CHUNK nodes (prefetched groups),
# longer rows (in chunks), and the plain kernel, the grouped one's reference (the same rows
# without groups or prefetches; tests and benchmarks). :func:`step_kernel` picks one of the
# first two; a run compiles only the one it uses.


@njit(parallel=True, fastmath=FLAGS, error_model="numpy")
def fused_step_grouped(src, dst, grid, par, drive, field, macro):
    """One step, the x planes shared among the threads, the collision in groups of GROUP
    nodes with the next row prefetched; rows of at most CHUNK nodes (longer ones refused).
    The same arithmetic as :func:`fused_step`: bit-identical results."""
    n = grid.z1 - grid.z0
    if n > CHUNK:
        raise ValueError("fused_step_grouped: rows longer than CHUNK nodes need "
                         "fused_step_long")
    for x in prange(grid.x0, grid.x1):
        _plane_grouped(src, dst, grid, par, drive, field, macro, x)


@njit(parallel=True, fastmath=FLAGS, error_model="numpy")
def fused_step(src, dst, grid, par, drive, field, macro):
    """One step, the x planes shared among the threads (``prange``); rows of at most CHUNK
    nodes (a longer row would overrun the row buffer: refused). Each row collided in one
    loop, without prefetches: the reference of :func:`fused_step_grouped` (the same bits)
    and the benchmarks' baseline; runs use :func:`step_kernel`."""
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
    """The fused-step kernel for the grid's row length n = z1 - z0: grouped with prefetches
    for n <= CHUNK, the long-row kernel for longer rows. (The plain kernel
    :func:`fused_step` is the grouped one's reference: the same results, bit for bit.)"""
    return fused_step_long if grid.z1 - grid.z0 > CHUNK else fused_step_grouped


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
