"""The variable-density MRT collision of the capsules (swimhpc.lbm.variable_density) against a
NumPy transcription of the paper's equations (section 2.3; Shao et al. 2015)."""

from __future__ import annotations

import numpy as np
import pytest

from swimhpc.lbm import collision, stream
from swimhpc.lbm import layout as lay
from swimhpc.lbm import variable_density as vd
from swimhpc.lbm.lattice import CS2, Q, C, W, equilibrium

RATES = {"e": 1.19, "eps": 1.4, "q": 1.2, "pi": 1.4, "m": 1.98}
RNG = np.random.default_rng(5)


def _rates(tau, rates):
    s = np.zeros(Q)
    for name in collision.SHEAR:
        s[collision.MOMENTS.index(name)] = 1 / tau
    for name, r in zip(collision.FREE, collision.FREE_RATE):
        s[collision.MOMENTS.index(name)] = rates[r] if rates else 1 / tau
    for name in ("rho", "jx", "jy", "jz"):
        s[collision.MOMENTS.index(name)] = 1 / tau
    return s


def reference(f, phi, contrast, F, tau, rates):
    """Pull streaming by np.roll, then the paper's collision written out with dense
    matrices: rho from phi, grad rho by the isotropic central difference, rho u =
    sum c f + F/2, rho_0 = sum f + u.grad rho/2, f* = f - M^-1 S M (f - f^eq) + M^-1 (1 -
    S/2) M F_q, with rho = 1 + contrast phi."""
    fs = np.stack([np.roll(f[q], tuple(int(v) for v in C[q]), axis=(0, 1, 2))
                   for q in range(Q)])
    rho = 1.0 + contrast * phi
    grad = np.zeros(phi.shape + (3,))
    for q in range(Q):
        shifted = np.roll(rho, tuple(-int(v) for v in C[q]), axis=(0, 1, 2))   # rho(x + c)
        grad += (W[q] / CS2) * shifted[..., None] * C[q]
    c = C.astype(float)
    j = np.einsum("qa,q...->...a", c, fs)
    u = (j + 0.5 * F) / rho[..., None]
    rho0 = fs.sum(0) + 0.5 * (u * grad).sum(-1)
    cu = np.einsum("qa,...a->q...", c, u)
    usq = (u * u).sum(-1)
    poly = cu / CS2 + cu ** 2 / (2 * CS2 ** 2) - usq / (2 * CS2)
    wq = W.reshape((Q, 1, 1, 1))
    feq = wq * (rho0 + rho * poly)
    gamma = wq * (1 + poly)
    cmu = c.reshape((Q, 1, 1, 1, 3)) - u
    src = (np.einsum("q...a,...a->q...", cmu, grad) * CS2 * (gamma - wq)
           + np.einsum("q...a,...a->q...", cmu, F) * gamma) / CS2
    M = collision.M
    S = np.diag(_rates(tau, rates))
    A = np.linalg.inv(M) @ S @ M
    B = np.linalg.inv(M) @ (np.eye(Q) - 0.5 * S) @ M
    post = fs - np.einsum("pq,q...->p...", A, fs - feq) + np.einsum("pq,q...->p...", B, src)
    return post, rho, u, fs, grad


def _state(shape):
    u = 0.04 * RNG.standard_normal(shape + (3,))
    rho = 1.0 + 0.01 * RNG.standard_normal(shape)
    return equilibrium(rho, u) * (1.0 + 0.03 * RNG.standard_normal((Q,) + shape))


def _fields(shape, fractions=True):
    """Inside fractions phi (a block, one node across the periodic edges; random fractions
    on one face of the block when ``fractions``) and the flags of :func:`vd.mark_halo`."""
    phi = np.zeros(shape)
    phi[1:6, 1:5, 2:8] = 1.0
    if fractions:
        phi[1, 1:5, 2:8] = RNG.uniform(0.1, 0.9, phi[1, 1:5, 2:8].shape)
    phi[0, 5, 0] = 1.0
    mask = np.zeros(shape, dtype=np.uint8)
    vd.mark_halo(mask, phi, 0, shape[0], 0, shape[1], 0, shape[2])
    return mask, phi


def _planes(layout, f=None):
    """Shifted populations f - w in a fresh set of planes (zeros without f)."""
    planes = lay.planes(np.zeros(lay.buffer_length(layout)), layout)
    if f is not None:
        lay.view(planes, layout)[...] = f - W.reshape(Q, 1, 1, 1)
    return planes


def _redo(src, layout, par, drive, field, nodes=None, dst=None, macro=None):
    """vd.collide_flagged at ``nodes`` (every node by default) from ``src`` into ``dst``
    (fresh planes by default) and ``macro``; (dst, rho, u) with rho and u flat."""
    shape = (layout.nx, layout.ny, layout.nz)
    dst = _planes(layout) if dst is None else dst
    if macro is None:
        macro = (np.zeros(layout.cells), np.zeros(3 * layout.cells))
    nodes = np.arange(layout.cells) if nodes is None else nodes
    # a writeable field, as the capsule's: a read-only one is another signature, another
    # compile of the kernel (2 min)
    field = np.array(np.broadcast_to(field, shape + (3,))).reshape(-1)
    vd.collide_flagged(src, dst, layout.pitch, shape, nodes, len(nodes), par, drive, field,
                       macro)
    return dst, macro[0], macro[1]


@pytest.mark.parametrize("operator", ["bgk", "mrt"])
def test_variable_density_collision_against_the_reference(operator):
    """The redo at every node (the streaming included) against the reference, to round-off
    (1e-14 of populations of order 1; the same formulas in another order)."""
    shape = (7, 6, 9)
    layout = lay.make_layout(shape, "float64")
    f0 = _state(shape)
    src = _planes(layout, f0)
    tau = 0.74
    base = collision.BGK(1 / tau) if operator == "bgk" else collision.mrt_parameters(tau,
                                                                                     RATES)
    mask, phi = _fields(shape)
    par = vd.parameters(base, mask, phi, 1.0)
    field = 1e-3 * RNG.standard_normal(shape + (3,))
    drive = (0.0, 2e-3, 0.0)
    dst, rho_out, u_out = _redo(src, layout, par, drive, field)
    want, rho, u, fs, grad = reference(f0, phi, 1.0, field + np.array(drive), tau,
                                       None if operator == "bgk" else RATES)
    got = lay.view(dst, layout) + W.reshape(Q, 1, 1, 1)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-14)
    np.testing.assert_allclose(rho_out.reshape(shape), rho, rtol=0, atol=1e-15)
    np.testing.assert_allclose(u_out.reshape(shape + (3,)), u, rtol=0, atol=1e-14)
    # the gradient is non-zero exactly where the mask says "near the interface"
    near = np.abs(grad).sum(-1) > 1e-12
    assert np.all(mask[near] != vd.OUTSIDE) and not np.any(mask[near] == vd.CORE)
    assert near.sum() > 20 and (mask == vd.CORE).sum() > 0


def test_moments_of_the_collision():
    """Momentum gains exactly F (sum c F_q = F); mass gains u . grad rho (sum F_q), the
    source of the pressure equation; without contrast the mass is conserved to round-off."""
    shape = (6, 6, 6)
    layout = lay.make_layout(shape, "float64")
    f0 = _state(shape)
    mask, phi = _fields(shape)
    F = np.array([1e-3, -2e-3, 4e-4])
    for contrast in (0.0, 1.0):
        src = _planes(layout, f0)
        par = vd.parameters(collision.mrt_parameters(0.74, RATES), mask, phi, contrast)
        dst, _, _ = _redo(src, layout, par, tuple(F), 0.0)
        _, rho, u, fs, grad = reference(f0, phi, contrast, np.broadcast_to(F, shape + (3,)),
                                        0.74, RATES)
        post = lay.view(dst, layout) + W.reshape(Q, 1, 1, 1)
        c = C.astype(float)
        np.testing.assert_allclose(np.einsum("qa,q...->...a", c, post),
                                   np.einsum("qa,q...->...a", c, fs) + F, atol=1e-15)
        np.testing.assert_allclose(post.sum(0), fs.sum(0) + (u * grad).sum(-1), atol=1e-15)
        if contrast == 0.0:
            np.testing.assert_allclose(post.sum(), fs.sum(), rtol=1e-15)


def test_rest_stays_at_rest():
    """A fluid at rest (rho_0 = 1, u = 0) with a density contrast and no force does not move:
    the source vanishes with u and F."""
    shape = (8, 8, 8)
    layout = lay.make_layout(shape, "float64")
    src, dst = _planes(layout), _planes(layout)
    par = vd.parameters(collision.mrt_parameters(0.74, RATES), *_fields(shape), 1.0)
    for _ in range(3):
        _redo(src, layout, par, (0.0, 0.0, 0.0), 0.0, dst=dst)
        src, dst = dst, src
    assert np.abs(src).max() == 0.0


def test_groups_and_blocks_do_not_change_the_bits():
    """The redo collides in groups of GROUP nodes within blocks of FLAGGED_BLOCK, the last
    group of a block padded with its last node: every node alone (a group of one node
    repeated), the nodes in reverse order and all at once (two blocks, the second ending in
    a short group) give the same bits."""
    shape = (7, 9, 9)                      # 567 nodes: blocks of 512 and 55 (6 groups + 7)
    assert shape[0] * shape[1] * shape[2] % vd.FLAGGED_BLOCK % vd.GROUP != 0
    layout = lay.make_layout(shape, "float64")
    src = _planes(layout, _state(shape))
    par = vd.parameters(collision.mrt_parameters(0.74, RATES), *_fields(shape), 1.0)
    field = 1e-3 * RNG.standard_normal(shape + (3,))
    drive = (0.0, 2e-3, 0.0)
    dst, rho, u = _redo(src, layout, par, drive, field)
    rev, rho_rev, u_rev = _redo(src, layout, par, drive, field,
                                nodes=np.arange(layout.cells)[::-1].copy())
    one = _planes(layout)
    macro = (np.zeros(layout.cells), np.zeros(3 * layout.cells))
    for i in range(layout.cells):
        _redo(src, layout, par, drive, field, nodes=np.array([i]), dst=one, macro=macro)
    for planes, r, v in ((rev, rho_rev, u_rev), (one, *macro)):
        np.testing.assert_array_equal(lay.view(planes, layout), lay.view(dst, layout))
        np.testing.assert_array_equal(r, rho)
        np.testing.assert_array_equal(v, u)


def test_mark_halo():
    shape = (9, 8, 10)
    phi = np.zeros(shape)
    phi[3:6, 2:5, 4:7] = 0.5
    mask = np.full(shape, vd.HALO, dtype=np.uint8)      # stale flags: all reset
    vd.mark_halo(mask, phi, 0, 9, 0, 8, 0, 10)
    inside = phi > 0
    near = np.zeros(shape, dtype=bool)
    for cvec in C[1:]:
        near |= np.roll(inside, tuple(int(v) for v in cvec), axis=(0, 1, 2))
    want = np.where(inside, vd.INSIDE, np.where(near, vd.HALO, vd.OUTSIDE))
    np.testing.assert_array_equal(mask, want)
    phi[3:6, 2:5, 4:7] = 1.0                            # now the middle node is deep inside
    phi[2:7, 1:6, 3:8] = np.where(phi[2:7, 1:6, 3:8] > 0, phi[2:7, 1:6, 3:8], 0.5)
    phi[3:6, 2:5, 4:7] = 1.0
    vd.mark_halo(mask, phi, 0, 9, 0, 8, 0, 10)
    assert mask[4, 3, 5] == vd.CORE
    assert (mask == vd.CORE).sum() == 1


def test_smoothing_keeps_the_sum_and_the_bounds():
    shape = (12, 10, 12)
    phi = np.zeros(shape)
    phi[4:8, 3:7, 4:9] = 1.0
    phi[4, 3:7, 4:9] = 0.3
    total = phi.sum()
    work = np.empty((2, 12, 12, 12))
    vd.smooth(phi, 2, 10, 1, 9, 2, 11, 2, work)
    assert phi.sum() == pytest.approx(total, rel=1e-14)
    assert phi.min() >= 0.0 and phi.max() <= 1.0
    assert (phi > 0).sum() > 4 * 4 * 5
    ref = np.zeros(shape)                              # against a NumPy binomial filter
    ref[4:8, 3:7, 4:9] = 1.0
    ref[4, 3:7, 4:9] = 0.3
    for _ in range(2):
        for ax in range(3):
            ref = 0.5 * ref + 0.25 * (np.roll(ref, 1, ax) + np.roll(ref, -1, ax))
    np.testing.assert_allclose(phi, ref, atol=1e-15)


def test_parameters_need_a_contiguous_mask():
    mask = np.zeros((6, 6, 12), dtype=np.uint8)[:, :, ::2]
    with pytest.raises(ValueError, match="contiguous"):
        vd.parameters(collision.BGK(1.0), mask, np.zeros((6, 6, 6)), 1.0)
    with pytest.raises(ValueError, match="differ"):
        vd.parameters(collision.BGK(1.0), np.zeros((6, 6, 6), np.uint8), np.zeros((6, 6, 7)),
                      1.0)


def test_redoing_the_flagged_nodes_overwrites_them_alone():
    """The capsule runs the fluid's own fused step everywhere and then redoes the flagged
    nodes with the variable-density collision (collide_flagged): at those nodes the result
    is the variable-density step's bit for bit (populations, density, velocity), elsewhere
    the fluid's stands."""
    shape = (7, 6, 9)
    layout = lay.make_layout(shape, "float64")
    grid = stream.Grid(*shape, layout.pitch, 0, shape[0], 0, shape[2])
    src = _planes(layout, _state(shape))
    mrt = collision.mrt_parameters(0.74, RATES)
    mask, phi = _fields(shape)
    par = vd.parameters(mrt, mask, phi, 1.0)
    field = 1e-3 * RNG.standard_normal(shape + (3,))
    drive = (0.0, 2e-3, 0.0)
    want, rho_want, u_want = _redo(src, layout, par, drive, field)
    got = _planes(layout)
    macro = (np.zeros(layout.cells), np.zeros(3 * layout.cells))
    stream.step_kernel(grid)(src, got, grid, mrt, drive, field.reshape(-1), macro)
    fluid = lay.view(got, layout).reshape(Q, -1).copy()
    nodes = np.empty(mask.size, dtype=np.int64)
    n = vd.flagged_nodes(mask, 0, shape[0], 0, shape[1], 0, shape[2], nodes)
    assert n == (mask != vd.OUTSIDE).sum() > 0
    _redo(src, layout, par, drive, field, nodes=nodes[:n], dst=got, macro=macro)
    flagged = (mask != vd.OUTSIDE).reshape(-1)
    g, w = lay.view(got, layout).reshape(Q, -1), lay.view(want, layout).reshape(Q, -1)
    np.testing.assert_array_equal(g[:, flagged], w[:, flagged])
    np.testing.assert_array_equal(macro[1].reshape(-1, 3)[flagged],
                                  u_want.reshape(-1, 3)[flagged])
    np.testing.assert_array_equal(macro[0][flagged], rho_want[flagged])
    np.testing.assert_array_equal(g[:, ~flagged], fluid[:, ~flagged])
    # elsewhere the fluid's MRT with Guo forcing stands: it takes the density from sum f
    # where the variable-density scheme takes rho_f, a difference of O((sum f - 1) u), here
    # ~0.03 x 0.04 (the random state's density deviation and velocity)
    diff = np.abs(g[:, ~flagged] - w[:, ~flagged]).max()
    assert 0 < diff < 2e-3
