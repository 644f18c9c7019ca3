"""The variable-density MRT collision of the capsules (section 2.3 of the paper; Shao et al.
2015, with the MRT moment set of Premnath & Abraham 2007).

The density rho(x) is a field: rho_capsule at the lattice nodes inside the membrane and
rho_fluid outside (the paper tracks the inside nodes instead of solving Shao's phase field;
:mod:`swimhpc.lbm.interior`). The populations carry the "mean density" rho_0, a pressure
variable (p = c_s^2 rho_0), and the momentum rho u:

    rho_0 = sum_q f_q + (1/2) u . grad rho,        rho u = sum_q c_q f_q + F/2,
    f_q^eq = w_q [rho_0 + rho (c.u/c_s^2 + (c.u)^2/(2 c_s^4) - u^2/(2 c_s^2))],
    F_q = (c_q - u) . [grad rho c_s^2 (Gamma_q - w_q) + F Gamma_q] / c_s^2,
    Gamma_q = w_q [1 + c.u/c_s^2 + (c.u)^2/(2 c_s^4) - u^2/(2 c_s^2)],
    f* = f - M^-1 S M (f - f^eq + F/2) + F          (C = -S (f - f^eq) + F - S F/2).

Moments of the source (lattice sums of Gamma: sum Gamma = 1, sum c Gamma = u, sum c c Gamma
= c_s^2 1 + u u): sum_q F_q = u . grad rho and sum_q c_q F_q = F. So g = f - f^eq + F/2 has
no mass and no momentum, and the update is the fluid's MRT (:func:`swimhpc.lbm.collision.mrt`)
with this equilibrium and this source: the rates of the conserved moments drop out. Where
rho = rho_fluid and grad rho = 0 it reduces to MRT with the source (c - u) . F Gamma / c_s^2,
which differs from Guo's at O(u^2 F) only.

The density field reaches the kernel as the inside fraction phi of every node (the
``inside_fraction`` buffer: 1 at a node inside the membrane and 0 outside in the paper's
scheme, the fraction of the node's cell inside with ``model.density_field =
"volume-fraction"``) and the uint8 ``interior`` flags (1 where phi > 0, 2 on their lattice
neighbours, 0 elsewhere; :func:`mark_halo`): rho = rho_f (1 + contrast phi) with
contrast = rho_capsule / rho_fluid - 1, and grad rho = (1/c_s^2) sum_q w_q c_q rho(x + c_q)
(the isotropic central difference, periodic) where the flag is not 0 (rho_f at flag 0).
The capsule runs the fluid's own fused step everywhere and then redoes the step at the
flagged nodes only (:func:`collide_flagged`, the nodes listed by :func:`flagged_nodes`):
far from the capsule the fluid's vectorised collision stands. The body forces are
those of the fluid: the drive rho_f du0/dt on every node, inside too (the pressure gradient
that shakes the liquid acts on the capsule's volume as m_f du0/dt), plus the force field.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import prange

from swimhpc.compiled import njit
from swimhpc.lbm import collision
from swimhpc.lbm.collision import (RB, moment_sums, node_force, project_pair, relax_free,
                                   relax_pair, rest_moments)
from swimhpc.lbm.lattice import CS2, CX, CY, CZ, PAIRS, C, W
from swimhpc.lbm.stream import FLAGS, GROUP, _row_buffer, _stack_buffer

#: flags of the ``interior`` buffer: far (0), phi > 0 (1), a lattice neighbour of such a node
#: (2), phi = 1 with every lattice neighbour at phi = 1 (3: rho_capsule, no gradient)
OUTSIDE, INSIDE, HALO, CORE = 0, 1, 2, 3


class VariableDensityMRT(NamedTuple):
    """The MRT rates (as :class:`swimhpc.lbm.collision.MRT`) and the density field: the
    flat interior flags and inside fractions, the grid (ny, nz strides; nx for the periodic
    wrap) and contrast = rho_capsule/rho_fluid - 1 (lattice density: rho_fluid = 1)."""

    omega: float
    coef: np.ndarray
    mask: np.ndarray
    phi: np.ndarray
    nx: int
    ny: int
    nz: int
    contrast: float


def parameters(par, mask: np.ndarray, phi: np.ndarray, contrast: float) -> VariableDensityMRT:
    """The variable-density operator with the rates of ``par`` (:class:`collision.MRT`, or
    :class:`collision.BGK`: every rate 1/tau, i.e. zero MRT coefficients)."""
    coef = par.coef if isinstance(par, collision.MRT) else np.zeros(len(collision.FREE))
    nx, ny, nz = mask.shape
    if phi.shape != mask.shape:
        raise ValueError(f"inside fractions {phi.shape} and flags {mask.shape} differ")
    if not (mask.flags.c_contiguous and phi.flags.c_contiguous):
        raise ValueError("the interior fields must be contiguous (the kernel reads them flat)")
    return VariableDensityMRT(par.omega, coef, mask.reshape(-1), phi.reshape(-1), nx, ny, nz,
                              float(contrast))


@njit(inline="always")
def _neighbour(x, y, z, dx, dy, dz, nx, ny, nz):
    """Flat index of the node (x + dx, y + dy, z + dz) of the periodic (nx, ny, nz) grid
    (|dx|, |dy|, |dz| <= 1)."""
    xs = x + dx
    ys = y + dy
    zs = z + dz
    if xs < 0:
        xs += nx
    elif xs >= nx:
        xs -= nx
    if ys < 0:
        ys += ny
    elif ys >= ny:
        ys -= ny
    if zs < 0:
        zs += nz
    elif zs >= nz:
        zs -= nz
    return (xs * ny + ys) * nz + zs


@njit(inline="always")
def density_and_gradient(mask, phi, idx, nx, ny, nz, contrast):
    """(rho, d rho/dx, d rho/dy, d rho/dz) at the flat node index ``idx``."""
    m = mask[idx]
    if m == OUTSIDE:
        return 1.0, 0.0, 0.0, 0.0
    if m == CORE:
        return 1.0 + contrast, 0.0, 0.0, 0.0
    rho = 1.0 + contrast * phi[idx]
    z = idx % nz
    y = (idx // nz) % ny
    x = idx // (ny * nz)
    gx = 0.0
    gy = 0.0
    gz = 0.0
    for q in range(1, 19):
        w = 3.0 * W[q] * contrast * phi[_neighbour(x, y, z, CX[q], CY[q], CZ[q], nx, ny, nz)]
        gx += w * CX[q]
        gy += w * CY[q]
        gz += w * CZ[q]
    return rho, gx, gy, gz


@njit(inline="always")
def _vd_pair(rb, k, p, node):
    """The BGK part of the update of the pair p = (q, OPP[q]); returns the pair's
    non-equilibrium parts (g_q + g_o, g_q - g_o) for the MRT correction.

    With e = (9/2)(c.u)^2 - (3/2) u^2 (even in c) and o = 3 c.u (odd), Gamma_q = w (1 + e
    + o) and f_q^eq - w = w (drho0 + rho (e + o)); writing A = grad rho (Gamma - w) + 3 F
    Gamma = A_e +- A_o (A_e = w (e grad rho + 3 (1 + e) F), A_o = w o (grad rho + 3 F)),
    the source (c - u) . A splits into the even part c . A_o - u . A_e and the odd part
    c . A_e - u . A_o: the values of q are even + odd, of OPP[q] even - odd. ``node``:
    (rho, drho0, ux, uy, uz, usq, gx, gy, gz, u . grad rho, fx, fy, fz, u . F, omega)."""
    rho, drho0, ux, uy, uz, usq, gx, gy, gz, ugr, fx, fy, fz, uf, omega = node
    q = PAIRS[p]
    w = W[q]
    cx = CX[q]
    cy = CY[q]
    cz = CZ[q]
    cu = cx * ux + cy * uy + cz * uz
    cg = cx * gx + cy * gy + cz * gz
    cf = cx * fx + cy * fy + cz * fz
    e = 4.5 * cu * cu - usq
    od = 3.0 * cu
    eq_e = w * (drho0 + rho * e)
    eq_o = w * rho * od
    s_e = w * (od * (cg + 3.0 * cf) - e * ugr - 3.0 * (1.0 + e) * uf)
    s_o = w * (e * cg + 3.0 * (1.0 + e) * cf - od * (ugr + 3.0 * uf))
    return relax_pair(rb, k, p, eq_e, eq_o, s_e, s_o, omega)


@njit(inline="always")
def _vd_mrt_pair(rb, k, p, node, d):
    ge, gd = _vd_pair(rb, k, p, node)
    return project_pair(d, PAIRS[p], ge, gd)


@njit(inline="always")
def vd_update(rb, k, rho, gx, gy, gz, fx, fy, fz, om, coef):
    """The variable-density MRT update of node k of a row buffer (the module docstring's
    equations) with the density rho and its gradient given, in the pair form of
    :func:`swimhpc.lbm.collision.mrt`: the BGK update pair by pair, then the correction of
    the free moments (coef: :class:`VariableDensityMRT`.coef). The rest population has
    e = -(3/2) u^2 and o = 0. Returns the velocity u = (sum c f + F/2) / rho."""
    s0, jx, jy, jz = moment_sums(rb, k)
    inv = 1.0 / rho
    ux = (jx + 0.5 * fx) * inv
    uy = (jy + 0.5 * fy) * inv
    uz = (jz + 0.5 * fz) * inv
    ugr = ux * gx + uy * gy + uz * gz
    uf = ux * fx + uy * fy + uz * fz
    drho0 = s0 + 0.5 * ugr                      # rho_0 - 1 (shifted populations)
    usq = 1.5 * (ux * ux + uy * uy + uz * uz)
    w0 = W[0]
    s_r = w0 * (usq * ugr - 3.0 * (1.0 - usq) * uf)
    h0 = rb[k]
    g0 = h0 - w0 * (drho0 - rho * usq) + 0.5 * s_r
    rb[k] = h0 - om * g0 + s_r
    d = rest_moments(g0)
    node = (rho, drho0, ux, uy, uz, usq, gx, gy, gz, ugr, fx, fy, fz, uf, om)
    d = _vd_mrt_pair(rb, k, 0, node, d)
    d = _vd_mrt_pair(rb, k, 1, node, d)
    d = _vd_mrt_pair(rb, k, 2, node, d)
    d = _vd_mrt_pair(rb, k, 3, node, d)
    d = _vd_mrt_pair(rb, k, 4, node, d)
    d = _vd_mrt_pair(rb, k, 5, node, d)
    d = _vd_mrt_pair(rb, k, 6, node, d)
    d = _vd_mrt_pair(rb, k, 7, node, d)
    d = _vd_mrt_pair(rb, k, 8, node, d)
    relax_free(rb, k, d, coef)
    return ux, uy, uz




def set_equilibrium(f: np.ndarray, phi: np.ndarray, contrast: float, u,
                    carried: bool = True) -> None:
    """Shifted populations h[q, x, y, z] where phi > 0 := the equilibrium with rho_0 = 1 and
    the velocity u (momentum rho u, rho = 1 + contrast phi) or, with ``carried=False``, the
    momentum u (velocity u / rho): the liquid's momentum density (NumPy; set-up only)."""
    u = np.asarray(u, dtype=float)
    cu = C.astype(float) @ u / CS2
    where = phi > 0
    rho = 1.0 + contrast * phi[where]
    scale = rho if carried else 1.0 / rho        # the second-order terms: rho v v = m m / rho
    for q in range(len(W)):
        first = rho * cu[q] if carried else cu[q]
        f[q][where] = W[q] * (first + scale * (0.5 * cu[q] ** 2 - 0.5 * (u @ u) / CS2))


@njit(parallel=True)
def mark_halo(mask, phi, x0, x1, y0, y1, z0, z1):
    """Within the box [x0, x1) x [y0, y1) x [z0, z1) (indices wrap): flag CORE where phi = 1
    at the node and its 18 lattice neighbours, INSIDE where phi > 0 otherwise, HALO where
    phi = 0 but a lattice neighbour has phi > 0, OUTSIDE elsewhere. The box must reach one
    node beyond the nodes with phi > 0. Parallel over x planes: a flag depends on phi alone,
    so even a box wider than the grid (two planes on one node) writes the same value."""
    nx, ny, nz = mask.shape
    for a in prange(x0, x1):
        x = a % nx
        xs = ((x - 1) % nx, x, (x + 1) % nx)  # the neighbours' indices, wrapped once
        for b in range(y0, y1):
            y = b % ny
            ys = ((y - 1) % ny, y, (y + 1) % ny)
            for c in range(z0, z1):
                z = c % nz
                zs = ((z - 1) % nz, z, (z + 1) % nz)
                if phi[x, y, z] > 0.0:
                    mask[x, y, z] = INSIDE
                    if phi[x, y, z] == 1.0:
                        core = True
                        for q in range(1, 19):
                            if phi[xs[CX[q] + 1], ys[CY[q] + 1], zs[CZ[q] + 1]] != 1.0:
                                core = False
                                break
                        if core:
                            mask[x, y, z] = CORE
                    continue
                mask[x, y, z] = OUTSIDE
                for q in range(1, 19):
                    if phi[xs[CX[q] + 1], ys[CY[q] + 1], zs[CZ[q] + 1]] > 0.0:
                        mask[x, y, z] = HALO
                        break


@njit
def smooth(phi, x0, x1, y0, y1, z0, z1, passes, work):
    """Apply ``passes`` times the binomial filter [1/4, 1/2, 1/4] along x, y and z to phi in
    the box [x0, x1) x [y0, y1) x [z0, z1) (indices wrap). The box must reach ``passes``
    nodes beyond the support of phi; the filter keeps sum(phi) and 0 <= phi <= 1. ``work``:
    two scratch arrays of at least the box's shape, (2, bx, by, bz)."""
    nx, ny, nz = phi.shape
    bx, by, bz = x1 - x0, y1 - y0, z1 - z0
    a = work[0]
    b = work[1]
    for i in range(bx):
        for j in range(by):
            for k in range(bz):
                a[i, j, k] = phi[(x0 + i) % nx, (y0 + j) % ny, (z0 + k) % nz]
    for _ in range(passes):
        for axis in range(3):
            for i in range(bx):
                for j in range(by):
                    for k in range(bz):
                        c = a[i, j, k]
                        if axis == 0:
                            lo = a[i - 1, j, k] if i > 0 else 0.0
                            hi = a[i + 1, j, k] if i < bx - 1 else 0.0
                        elif axis == 1:
                            lo = a[i, j - 1, k] if j > 0 else 0.0
                            hi = a[i, j + 1, k] if j < by - 1 else 0.0
                        else:
                            lo = a[i, j, k - 1] if k > 0 else 0.0
                            hi = a[i, j, k + 1] if k < bz - 1 else 0.0
                        b[i, j, k] = 0.5 * c + 0.25 * (lo + hi)
            for i in range(bx):
                for j in range(by):
                    for k in range(bz):
                        a[i, j, k] = b[i, j, k]
    for i in range(bx):
        for j in range(by):
            for k in range(bz):
                phi[(x0 + i) % nx, (y0 + j) % ny, (z0 + k) % nz] = a[i, j, k]


@njit
def flagged_nodes(mask, x0, x1, y0, y1, z0, z1, out):
    """Flat indices of the nodes of the box (indices wrap) whose flag is not OUTSIDE, into
    ``out``; returns their number (at most out.size)."""
    nx, ny, nz = mask.shape
    n = 0
    for a in range(x0, x1):
        for b in range(y0, y1):
            for c in range(z0, z1):
                x, y, z = a % nx, b % ny, c % nz
                if mask[x, y, z] != OUTSIDE and n < out.size:
                    out[n] = (x * ny + y) * nz + z
                    n += 1
    return n


FLAGGED_BLOCK = 512   # flagged nodes per parallel work item (each owns its buffers)
#: a group's density, gradient and force (7 GROUP) and velocity (3 GROUP) on the stack
_GROUP_IN = 7 * GROUP
_GROUP_U = 3 * GROUP


@njit(parallel=True, fastmath=FLAGS, error_model="numpy")
def collide_flagged(src, dst, pitch, shape, nodes, n, par, drive, field, macro):
    """Redo step n at the flagged nodes with the variable-density collision: pull their
    populations from ``src`` (the post-collision planes of step n - 1), collide with ``par``
    (:class:`VariableDensityMRT`) and the force drive + field, and overwrite what the fluid's
    fused step wrote into ``dst`` and into the macroscopic output ``macro`` = (rho, u) (flat
    views). Far from the capsule the fluid's own (vectorised) collision stands; the flagged
    nodes are a box around the capsule. Parallel over blocks of FLAGGED_BLOCK nodes, each
    with its own stack buffers (the nodes are distinct, so no two threads write one place).

    In groups of GROUP nodes, as the fluid's grouped kernel (:mod:`swimhpc.lbm.stream`):
    the gathers (populations, density and gradient, force) node by node into stack buffers,
    then the collision of the group in one loop of a compile-time trip count, which LLVM
    vectorises, then the scatter. A block's last group, if short, repeats the block's last
    node (collided twice from the same inputs to the same values; written once)."""
    nx, ny, nz = shape
    fx0, fy0, fz0 = drive
    rho_out, u_out = macro
    om = par.omega
    coef = par.coef
    for b in prange((n + FLAGGED_BLOCK - 1) // FLAGGED_BLOCK):
        rb = _row_buffer(src)
        gin = _stack_buffer(_GROUP_IN)
        gu = _stack_buffer(_GROUP_U)
        start = b * FLAGGED_BLOCK
        end = min(n, start + FLAGGED_BLOCK)
        for g0 in range(start, end, GROUP):
            for j in range(GROUP):
                idx = nodes[min(g0 + j, end - 1)]
                z = idx % nz
                y = (idx // nz) % ny
                x = idx // (ny * nz)
                for q in range(19):
                    up = _neighbour(x, y, z, -CX[q], -CY[q], -CZ[q], nx, ny, nz)
                    rb[q * RB + j] = src[q * pitch + up]
                rho, gx, gy, gz = density_and_gradient(par.mask, par.phi, idx, nx, ny, nz,
                                                       par.contrast)
                fx, fy, fz = node_force(fx0, fy0, fz0, field, idx)
                gin[j] = rho
                gin[GROUP + j] = gx
                gin[2 * GROUP + j] = gy
                gin[3 * GROUP + j] = gz
                gin[4 * GROUP + j] = fx
                gin[5 * GROUP + j] = fy
                gin[6 * GROUP + j] = fz
            for j in range(GROUP):
                ux, uy, uz = vd_update(rb, j, gin[j], gin[GROUP + j], gin[2 * GROUP + j],
                                       gin[3 * GROUP + j], gin[4 * GROUP + j],
                                       gin[5 * GROUP + j], gin[6 * GROUP + j], om, coef)
                gu[j] = ux
                gu[GROUP + j] = uy
                gu[2 * GROUP + j] = uz
            for j in range(min(GROUP, end - g0)):
                idx = nodes[g0 + j]
                for q in range(19):
                    dst[q * pitch + idx] = rb[q * RB + j]
                rho_out[idx] = gin[j]
                u_out[3 * idx] = gu[j]
                u_out[3 * idx + 1] = gu[GROUP + j]
                u_out[3 * idx + 2] = gu[2 * GROUP + j]
