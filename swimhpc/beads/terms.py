"""Pointwise forces of the bead model, one small scalar function per effect (DESIGN.md, 3).

Each function adds its contribution into ``out`` (N x 3) and returns its potential energy,
so that the energy check and the tests use the same formula as the force.

* :func:`spring` -- V = c (|r_i - r_j| - b)^2 per listed pair, force -2c (r - b) r_hat;
  c follows ``model.spring_convention`` (eq. m of the paper, see :func:`spring_factor`).
* :func:`bending` -- V_bend = -(kappa/2) sum_i ln(1 + cos beta_i) of the ring (eq. fp_bend),
  cos beta_i = e_{R_{i-1}} . e_{R_i}, R_i = r_i - r_{i+1}, indices modulo N.
* :func:`weight` -- F_g,i = -(m_i - m_f) g e_y (section 2.1), potential (m_i - m_f) g y_i.
"""

from __future__ import annotations

import math

from swimhpc.compiled import njit

SPRING_CONVENTIONS = {"as-written": 2.0, "pair": 1.0, "hooke": 0.5}


def spring_factor(convention: str, k: float) -> float:
    """c of V = c (r - b)^2 per pair: eq. (m) as written counts every pair twice (c = 2k,
    force 4k(r - b)); 'pair' counts it once (c = k); 'hooke' is k/2 (r - b)^2 (c = k/2)."""
    return SPRING_CONVENTIONS[convention] * k


@njit(inline="always")
def spring(pos, pairs, c, b, out) -> float:
    energy = 0.0
    for p in range(pairs.shape[0]):
        i = pairs[p, 0]
        j = pairs[p, 1]
        dx = pos[i, 0] - pos[j, 0]
        dy = pos[i, 1] - pos[j, 1]
        dz = pos[i, 2] - pos[j, 2]
        r = math.sqrt(dx * dx + dy * dy + dz * dz)
        ext = r - b
        energy += c * ext * ext
        f = -2.0 * c * ext / r
        out[i, 0] += f * dx
        out[i, 1] += f * dy
        out[i, 2] += f * dz
        out[j, 0] -= f * dx
        out[j, 1] -= f * dy
        out[j, 2] -= f * dz
    return energy


@njit(inline="always")
def bending(pos, kappa, out) -> float:
    n = pos.shape[0]
    energy = 0.0
    for i in range(n):
        im = (i - 1) % n
        ip = (i + 1) % n
        # R_{i-1} and R_i as tuples (no array temporaries: the kernels allocate nothing)
        ra = (pos[im, 0] - pos[i, 0], pos[im, 1] - pos[i, 1], pos[im, 2] - pos[i, 2])
        rb = (pos[i, 0] - pos[ip, 0], pos[i, 1] - pos[ip, 1], pos[i, 2] - pos[ip, 2])
        la = math.sqrt(ra[0] ** 2 + ra[1] ** 2 + ra[2] ** 2)
        lb = math.sqrt(rb[0] ** 2 + rb[1] ** 2 + rb[2] ** 2)
        cb = (ra[0] * rb[0] + ra[1] * rb[1] + ra[2] * rb[2]) / (la * lb)
        energy += -0.5 * kappa * math.log(1.0 + cb)
        dvdc = -0.5 * kappa / (1.0 + cb)
        for d in range(3):
            dca = (rb[d] / lb - cb * ra[d] / la) / la     # d cos / d R_a
            dcb = (ra[d] / la - cb * rb[d] / lb) / lb     # d cos / d R_b
            out[im, d] -= dvdc * dca
            out[i, d] -= dvdc * (dcb - dca)
            out[ip, d] += dvdc * dcb
    return energy


@njit(inline="always")
def weight(pos, mass, m_f, g, out) -> float:
    energy = 0.0
    for i in range(pos.shape[0]):
        w = (mass[i] - m_f) * g
        out[i, 1] -= w
        energy += w * pos[i, 1]
    return energy
