"""The fluid kernels against NumPy transcriptions of their equations (swimhpc.lbm.stream,
collision, boundary, walls).

The references compute the same formulas in a different order (np.roll streaming, dense
19 x 19 moment matrices), so float64 results agree to round-off (1e-14 of populations of
order 1) and float32 ones to single-precision round-off of the stored populations (2e-7
relative to the weights; the kernel computes in float64 and rounds once on store)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pytest

from swimhpc.compiled import njit
from swimhpc.lbm import collision, stream
from swimhpc.lbm import layout as lay
from swimhpc.lbm.boundary import bounce_back
from swimhpc.lbm.lattice import CS2, OPP, Q, C, W, equilibrium
from swimhpc.lbm.walls import (LinkList, grid_shape, links_from_mask, wall_link_count,
                               wall_links, wall_mask)

TOL = {"float64": 1e-14, "float32": 3e-8}
RATES = {"e": 1.19, "eps": 1.4, "q": 1.2, "pi": 1.4, "m": 1.98}


def _guo(u, F):
    c = C.astype(float)
    cu = np.einsum("qa,...a->q...", c, u)
    cF = c @ F
    uF = u @ F
    return W.reshape((Q,) + (1,) * (u.ndim - 1)) * (
        3.0 * (cF.reshape((Q,) + (1,) * (u.ndim - 1)) - uF)
        + 9.0 * cu * cF.reshape((Q,) + (1,) * (u.ndim - 1)))


def reference_step(f, F, tau, rates=None):
    """Pull streaming (np.roll) then BGK or MRT with Guo forcing; F of shape (..., 3)."""
    fs = np.stack([np.roll(f[q], tuple(int(v) for v in C[q]), axis=(0, 1, 2))
                   for q in range(Q)])
    rho = fs.sum(0)
    j = np.einsum("qa,q...->...a", C.astype(float), fs)
    u = (j + 0.5 * F) / rho[..., None]
    feq = equilibrium(rho, u)
    S = np.stack([_guo(u[i, j_, k], F[i, j_, k]) for i in range(f.shape[1])
                  for j_ in range(f.shape[2]) for k in range(f.shape[3])], axis=-1)
    S = S.reshape(f.shape)
    omega = 1.0 / tau
    if rates is None:
        return fs - omega * (fs - feq) + (1.0 - 0.5 * omega) * S, rho, u
    M = collision.M
    s = np.zeros(Q)
    for name in collision.SHEAR:
        s[collision.MOMENTS.index(name)] = omega
    for name, r in zip(collision.FREE, collision.FREE_RATE):
        s[collision.MOMENTS.index(name)] = rates[r]
    Mi = np.linalg.inv(M)
    neq = np.einsum("kq,q...->k...", M, fs - feq)
    MS = np.einsum("kq,q...->k...", M, S)
    post = fs - np.einsum("qk,k...->q...", Mi, s.reshape((Q, 1, 1, 1)) * neq) + np.einsum(
        "qk,k...->q...", Mi, (1.0 - 0.5 * s).reshape((Q, 1, 1, 1)) * MS)
    return post, rho, u


def _planes(layout, dtype):
    return lay.planes(np.zeros(lay.buffer_length(layout), dtype), layout)


def _random_state(shape, seed=0):
    rng = np.random.default_rng(seed)
    u = 0.05 * rng.standard_normal(shape + (3,))
    rho = 1.0 + 0.02 * rng.standard_normal(shape)
    return equilibrium(rho, u) * (1.0 + 0.05 * rng.standard_normal((Q,) + shape))


#: every (operator, precision) is a kernel of its own to compile; MRT in float32 (about a
#: minute of compilation) runs with the slow tests
KERNELS = [("bgk", "float64"), ("bgk", "float32"), ("mrt", "float64"),
           pytest.param("mrt", "float32", marks=pytest.mark.slow)]


@pytest.mark.parametrize("operator, dtype", KERNELS)
@pytest.mark.parametrize("shape", [(5, 4, 7), (4, 3, 19)])
def test_fused_step_is_pull_streaming_then_collision(dtype, operator, shape):
    """The stepper's kernel (stream.step_kernel: the grouped one) with a force field and
    the macroscopic output against the reference: rows of 7 nodes (one tail group) and of
    19 (two whole groups and a tail group)."""
    layout = lay.make_layout(shape, dtype)
    grid = stream.Grid(*shape, layout.pitch, 0, shape[0], 0, shape[2])
    f0 = _random_state(shape)
    src, dst = _planes(layout, dtype), _planes(layout, dtype)
    lay.view(src, layout)[...] = f0 - W.reshape(Q, 1, 1, 1)
    f0 = lay.view(src, layout).astype(float) + W.reshape(Q, 1, 1, 1)   # as stored
    tau = 0.8
    rng = np.random.default_rng(1)
    field = 1e-3 * rng.standard_normal(shape + (3,))
    drive = (1e-3, -2e-3, 5e-4)
    par = collision.BGK(1 / tau) if operator == "bgk" else collision.mrt_parameters(tau, RATES)
    rho_out, u_out = np.zeros(layout.cells), np.zeros(3 * layout.cells)
    kernel = stream.step_kernel(grid)
    assert kernel is stream.fused_step_grouped
    kernel(src, dst, grid, par, drive, field.reshape(-1), (rho_out, u_out))
    want, rho, u = reference_step(f0, field + np.array(drive), tau,
                                  None if operator == "bgk" else RATES)
    got = lay.view(dst, layout).astype(float) + W.reshape(Q, 1, 1, 1)
    np.testing.assert_allclose(got, want, rtol=0, atol=TOL[dtype])
    np.testing.assert_allclose(rho_out.reshape(shape), rho, rtol=0, atol=1e-14)
    np.testing.assert_allclose(u_out.reshape(shape + (3,)), u, rtol=0, atol=1e-14)


def test_rows_longer_than_the_row_buffer_go_in_chunks():
    """nz = CHUNK + 45: the long-row kernel (rows in chunks of CHUNK nodes) against the
    reference; the short-row kernel refuses such a grid (it would overrun its row buffer)."""
    shape = (2, 3, stream.CHUNK + 45)
    layout = lay.make_layout(shape, "float64")
    grid = stream.Grid(*shape, layout.pitch, 0, shape[0], 0, shape[2])
    assert stream.step_kernel(grid) is stream.fused_step_long
    f0 = _random_state(shape, 5)
    src, dst = _planes(layout, "float64"), _planes(layout, "float64")
    lay.view(src, layout)[...] = f0 - W.reshape(Q, 1, 1, 1)
    field = 1e-3 * np.random.default_rng(6).standard_normal(shape + (3,))
    drive = (1e-3, -2e-3, 5e-4)
    rho_out, u_out = np.zeros(layout.cells), np.zeros(3 * layout.cells)
    stream.fused_step_long(src, dst, grid, collision.BGK(1 / 0.8), drive, field.reshape(-1),
                           (rho_out, u_out))
    want, rho, _ = reference_step(f0, field + np.array(drive), 0.8)
    got = lay.view(dst, layout) + W.reshape(Q, 1, 1, 1)
    np.testing.assert_allclose(got, want, rtol=0, atol=TOL["float64"])
    np.testing.assert_allclose(rho_out.reshape(shape), rho, rtol=0, atol=1e-14)
    for kernel in (stream.fused_step, stream.fused_step_grouped):
        with pytest.raises(ValueError, match="CHUNK"):
            kernel(src, dst, grid, collision.BGK(1 / 0.8), drive, field.reshape(-1),
                   (rho_out, u_out))


@pytest.mark.parametrize("walls", [False, True])
@pytest.mark.parametrize("nz", [16, 19, 8, 3, 1])
def test_the_grouped_kernel_is_the_plain_one_bit_for_bit(walls, nz):
    """The grouped kernel (collision in groups of GROUP nodes, prefetches between them, a
    row that is not a multiple of GROUP ending in a tail group, the macroscopic output
    through a stack buffer) does the plain kernel's arithmetic node for node: identical
    bits in the populations, the density and the velocity, with a force field, periodic and
    in a box with wall layers in x and z (rows z in [1, nz + 1), the wall layers untouched),
    also for rows shorter than a group (one tail group, node 0 in several slots)."""
    shape = (6, 5, nz + 2) if walls else (5, 4, nz)
    layout = lay.make_layout(shape, "float64")
    lo = 1 if walls else 0
    grid = stream.Grid(*shape, layout.pitch, lo, shape[0] - lo, lo, shape[2] - lo)
    assert stream.step_kernel(grid) is stream.fused_step_grouped
    src = _planes(layout, "float64")
    lay.view(src, layout)[...] = _random_state(shape, 8) - W.reshape(Q, 1, 1, 1)
    field = 1e-3 * np.random.default_rng(9).standard_normal(3 * layout.cells)
    out = []
    for kernel in (stream.fused_step, stream.fused_step_grouped):
        dst = _planes(layout, "float64")
        dst[...] = np.nan
        macro = (np.full(layout.cells, np.nan), np.full(3 * layout.cells, np.nan))
        kernel(src, dst, grid, collision.BGK(1 / 0.8), (1e-3, -2e-3, 5e-4), field, macro)
        out.append((dst,) + macro)
    for plain, grouped in zip(*out):
        np.testing.assert_array_equal(plain, grouped)


class ArrayBGK(NamedTuple):
    """BGK with omega in an array: an operator whose parameters are an array beside the row
    buffer (as MRT's coefficients), for the vectorisation test; cheap to compile."""

    omega: np.ndarray


@njit(inline="always")
def _array_bgk(rb, k, idx, fx, fy, fz, par):
    return collision.bgk(rb, k, idx, fx, fy, fz, collision.BGK(par.omega[0]))


collision.register(ArrayBGK, _array_bgk)


def test_the_grouped_kernel_prefetches_and_vectorises_its_collision():
    """The compiled grouped kernel holds the prefetches and a vectorised collision (at least
    one vector multiply of doubles per population) for a forced operator whose parameters
    are an array (as MRT's), with a force field and the macroscopic output (the capsules'
    step). These are the two things its speed rests on (benchmarks/lbm_speed.py), and
    harmless-looking edits undo either silently: with the row buffer on the heap instead of
    the stack, the group's macroscopic output stored straight into the output arrays, or the
    group's trip count not a compile-time constant, the collision stays scalar (no vector
    multiply). Compiled here without the disk cache: the LLVM IR of a cache-loaded kernel
    is not kept."""
    import re

    import numba

    kernel = numba.njit(parallel=True, fastmath=stream.FLAGS,
                        error_model="numpy")(stream.fused_step_grouped.py_func)
    shape = (2, 2, stream.GROUP)
    layout = lay.make_layout(shape, "float64")
    src, dst = _planes(layout, "float64"), _planes(layout, "float64")
    grid = stream.Grid(*shape, layout.pitch, 0, 2, 0, stream.GROUP)
    macro = (np.zeros(layout.cells), np.zeros(3 * layout.cells))
    kernel(src, dst, grid, ArrayBGK(np.array([1.25])), (0.0, 1e-6, 0.0),
           np.zeros(3 * layout.cells), macro)
    ir = "\n".join(kernel.inspect_llvm().values())
    assert "llvm.prefetch" in ir
    assert len(re.findall(r"fmul [a-z ]*<\d+ x double>", ir)) >= Q


@pytest.mark.parametrize("dtype", ["float64", pytest.param("float32", marks=pytest.mark.slow)])
def test_mrt_with_all_rates_one_over_tau_is_bgk_bit_for_bit(dtype):
    shape = (6, 5, 9)
    layout = lay.make_layout(shape, dtype)
    grid = stream.Grid(*shape, layout.pitch, 0, shape[0], 0, shape[2])
    src = _planes(layout, dtype)
    lay.view(src, layout)[...] = _random_state(shape, 2) - W.reshape(Q, 1, 1, 1)
    tau = 0.9
    a, b = _planes(layout, dtype), _planes(layout, dtype)
    step = stream.step_kernel(grid)             # the stepper's kernel (rows of 9: grouped)
    step(src, a, grid, collision.BGK(1 / tau), (0.0, 1e-3, 0.0), None, None)
    step(src, b, grid, collision.mrt_parameters(tau, dict.fromkeys(RATES, 1 / tau)),
         (0.0, 1e-3, 0.0), None, None)
    np.testing.assert_array_equal(a, b)
    c = _planes(layout, dtype)                  # and the free rates do change the result
    step(src, c, grid, collision.mrt_parameters(tau, RATES), (0.0, 1e-3, 0.0), None, None)
    assert not np.array_equal(a, c)


def test_guo_forcing_adds_exactly_F_to_the_momentum_and_no_mass():
    shape = (4, 4, 8)
    layout = lay.make_layout(shape, "float64")
    grid = stream.Grid(*shape, layout.pitch, 0, 4, 0, 8)
    f0 = _random_state(shape, 4)
    src, dst = _planes(layout, "float64"), _planes(layout, "float64")
    lay.view(src, layout)[...] = f0 - W.reshape(Q, 1, 1, 1)
    F = np.array([1e-3, 3e-3, -2e-3])
    for par in (collision.BGK(1 / 0.7), collision.mrt_parameters(0.7, RATES)):
        stream.step_kernel(grid)(src, dst, grid, par, tuple(F), None, None)
        f1 = lay.view(dst, layout) + W.reshape(Q, 1, 1, 1)
        j0 = np.einsum("qa,qxyz->a", C.astype(float), f0)
        j1 = np.einsum("qa,qxyz->a", C.astype(float), f1)
        np.testing.assert_allclose(j1 - j0, F * f0[0].size, rtol=1e-11)
        assert f1.sum() == pytest.approx(f0.sum(), rel=1e-15)


def test_box_leaves_the_wall_layers_untouched():
    shape = grid_shape(6, True)
    layout = lay.make_layout(shape, "float64")
    grid = stream.Grid(*shape, layout.pitch, 1, shape[0] - 1, 1, shape[2] - 1)
    src, dst = _planes(layout, "float64"), _planes(layout, "float64")
    lay.view(src, layout)[...] = 0.01
    dst[...] = np.nan
    stream.step_kernel(grid)(src, dst, grid, collision.BGK(1.0), (0.0, 0.0, 0.0), None, None)
    f = lay.view(dst, layout)
    solid = wall_mask(shape).astype(bool)
    assert np.all(np.isnan(f[:, solid])) and np.all(np.isfinite(f[:, ~solid]))


def test_wall_links_are_those_of_the_mask():
    shape = grid_shape(5, True)
    links = wall_links(shape)
    ref = links_from_mask(wall_mask(shape))
    assert len(links) == len(ref) == wall_link_count(shape)
    np.testing.assert_array_equal(links.fluid, ref.fluid)
    np.testing.assert_array_equal(links.q, ref.q)
    np.testing.assert_array_equal(links.solid, ref.solid)
    nx, ny, nz = shape
    sx = links.solid // (ny * nz)
    sz = links.solid % nz
    assert np.all((links.body == 0) == (sx == 0))
    assert np.all((links.body == 1) == (sx == nx - 1))
    assert np.all(sz[links.body == 2] == 0) and np.all(sz[links.body == 3] == nz - 1)
    # every fluid node next to a wall pulls across it: 5 links from each face, 9 at an edge
    counts = np.bincount(links.fluid, minlength=nx * ny * nz).reshape(shape)
    assert counts[1, 0, 2] == 5 and counts[1, 0, 1] == 9 and counts[2, 0, 2] == 0


def test_bounce_back_writes_the_moving_wall_value_and_exchanges_momentum():
    shape = (5, 3, 4)
    layout = lay.make_layout(shape, "float64")
    planes = _planes(layout, "float64")
    f = lay.view(planes, layout)
    rng = np.random.default_rng(7)
    f[...] = 0.01 * rng.standard_normal(f.shape)
    solid = np.zeros(shape, np.uint8)
    solid[2, 1, 1:3] = 1
    ref = links_from_mask(solid)
    links = LinkList(ref.fluid, ref.solid, ref.q, np.arange(len(ref)) % 2)
    body_u = np.array([[0.01, -0.02, 0.03], [0.0, 0.05, 0.0]])
    link_u = 0.001 * rng.standard_normal((len(links), 3))
    before = f.copy()
    force = np.zeros((2, 3))
    exchange = np.zeros(len(links))
    bounce_back(planes, layout.pitch, links, body_u, link_u, 1.0, exchange, force)
    flat_before = before.reshape(Q, -1)
    flat = f.reshape(Q, -1)
    want_force = np.zeros((2, 3))
    for l in range(len(links)):
        q, b = links.q[l], links.body[l]
        ub = body_u[b] + link_u[l]
        out = flat_before[OPP[q], links.fluid[l]]
        back = out + 2 * W[q] * (C[q] @ ub) / CS2
        assert flat[q, links.solid[l]] == pytest.approx(back, abs=1e-16)
        assert exchange[l] == pytest.approx(out + back + 2 * W[q], abs=1e-16)
        want_force[b] -= C[q] * (out + back + 2 * W[q])
    np.testing.assert_allclose(force, want_force, atol=1e-15)
    untouched = np.ones(flat.shape, bool)
    untouched[links.q, links.solid] = False
    np.testing.assert_array_equal(flat[untouched], flat_before[untouched])
    # a closed body at rest in a fluid at rest feels no force: the weights cancel
    f[...] = 0.0
    force[...] = 0.0
    bounce_back(planes, layout.pitch, links, np.zeros((2, 3)), None, 1.0, None, force)
    np.testing.assert_allclose(force.sum(axis=0), 0.0, atol=1e-15)
