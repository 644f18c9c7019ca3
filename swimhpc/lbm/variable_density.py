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
(the isotropic central difference, periodic) where the flag is not 0. Far from the capsule
(flag 0) the kernel reads one byte per node and nothing else. The body forces are
those of the fluid: the drive rho_f du0/dt on every node, inside too (the pressure gradient
that shakes the liquid acts on the capsule's volume as m_f du0/dt), plus the force field.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import prange

from swimhpc.compiled import njit
from swimhpc.lbm import collision
from swimhpc.lbm.collision import MF, RB, node_force, node_moments
from swimhpc.lbm.lattice import CS2, CX, CY, CZ, C, W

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
def vd_mrt(rb, k, idx, fx, fy, fz, par):
    rho, gx, gy, gz = density_and_gradient(par.mask, par.phi, idx, par.nx, par.ny, par.nz,
                                           par.contrast)
    s0, jx, jy, jz = node_moments(rb, RB, k)
    inv = 1.0 / rho
    ux = (jx + 0.5 * fx) * inv
    uy = (jy + 0.5 * fy) * inv
    uz = (jz + 0.5 * fz) * inv
    ugr = ux * gx + uy * gy + uz * gz
    drho0 = s0 + 0.5 * ugr                      # rho_0 - 1 (shifted populations)
    usq = 1.5 * (ux * ux + uy * uy + uz * uz)
    omega = par.omega
    d0 = d1 = d2 = d3 = d4 = d5 = d6 = d7 = d8 = d9 = 0.0
    for q in range(19):
        h = rb[q * RB + k]
        cx = CX[q]
        cy = CY[q]
        cz = CZ[q]
        cu = 3.0 * (cx * ux + cy * uy + cz * uz)
        poly = cu + 0.5 * cu * cu - usq
        gamma = W[q] * (1.0 + poly)
        heq = W[q] * (drho0 + rho * poly)
        # F_q = (c - u) . [grad rho (Gamma - w) + 3 F Gamma]
        src = ((cx - ux) * (gx * (gamma - W[q]) + 3.0 * fx * gamma)
               + (cy - uy) * (gy * (gamma - W[q]) + 3.0 * fy * gamma)
               + (cz - uz) * (gz * (gamma - W[q]) + 3.0 * fz * gamma))
        g = h - heq + 0.5 * src
        rb[q * RB + k] = h - omega * g + src
        d0 += MF[0, q] * g
        d1 += MF[1, q] * g
        d2 += MF[2, q] * g
        d3 += MF[3, q] * g
        d4 += MF[4, q] * g
        d5 += MF[5, q] * g
        d6 += MF[6, q] * g
        d7 += MF[7, q] * g
        d8 += MF[8, q] * g
        d9 += MF[9, q] * g
    a = par.coef
    d0 *= a[0]
    d1 *= a[1]
    d2 *= a[2]
    d3 *= a[3]
    d4 *= a[4]
    d5 *= a[5]
    d6 *= a[6]
    d7 *= a[7]
    d8 *= a[8]
    d9 *= a[9]
    for q in range(19):
        rb[q * RB + k] -= (d0 * MF[0, q] + d1 * MF[1, q] + d2 * MF[2, q] + d3 * MF[3, q]
                           + d4 * MF[4, q] + d5 * MF[5, q] + d6 * MF[6, q] + d7 * MF[7, q]
                           + d8 * MF[8, q] + d9 * MF[9, q])
    return rho, ux, uy, uz


collision.register(VariableDensityMRT, vd_mrt)


def set_equilibrium(f: np.ndarray, phi: np.ndarray, contrast: float, u) -> None:
    """Shifted populations h[q, x, y, z] where phi > 0 := the equilibrium with rho_0 = 1 and
    momentum (1 + contrast phi) u (NumPy; set-up only)."""
    u = np.asarray(u, dtype=float)
    cu = C.astype(float) @ u / CS2
    poly = cu + 0.5 * cu * cu - 0.5 * (u @ u) / CS2
    where = phi > 0
    rho = 1.0 + contrast * phi[where]
    for q in range(len(W)):
        f[q][where] = W[q] * rho * poly[q]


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


FLAGGED_BLOCK = 512   # flagged nodes per parallel work item (each owns its row buffer)


@njit(parallel=True)
def collide_flagged(src, dst, pitch, shape, nodes, n, par, drive, field, macro):
    """Redo step n at the flagged nodes with the variable-density collision: pull their
    populations from ``src`` (the post-collision planes of step n - 1), collide with ``par``
    (:class:`VariableDensityMRT`) and the force drive + field, and overwrite what the fluid's
    fused step wrote into ``dst`` and into the macroscopic output ``macro`` = (rho, u) (flat
    views). Far from the capsule the fluid's own (vectorised) collision stands; the flagged
    nodes are a box around the capsule. Parallel over blocks of FLAGGED_BLOCK nodes, each
    with its own row buffer (the nodes are distinct, so no two threads write one place)."""
    nx, ny, nz = shape
    fx0, fy0, fz0 = drive
    rho_out, u_out = macro
    for b in prange((n + FLAGGED_BLOCK - 1) // FLAGGED_BLOCK):
        rb = np.empty(19 * RB)
        for i in range(b * FLAGGED_BLOCK, min(n, (b + 1) * FLAGGED_BLOCK)):
            idx = nodes[i]
            z = idx % nz
            y = (idx // nz) % ny
            x = idx // (ny * nz)
            for q in range(19):
                rb[q * RB] = src[q * pitch + _neighbour(x, y, z, -CX[q], -CY[q], -CZ[q], nx, ny, nz)]
            fx, fy, fz = node_force(fx0, fy0, fz0, field, idx)
            rho, ux, uy, uz = vd_mrt(rb, 0, idx, fx, fy, fz, par)
            for q in range(19):
                dst[q * pitch + idx] = rb[q * RB]
            rho_out[idx] = rho
            u_out[3 * idx] = ux
            u_out[3 * idx + 1] = uy
            u_out[3 * idx + 2] = uz
