"""Which lattice nodes lie inside the capsule's membrane (section 2.3 of the paper: the
density field of the variable-density scheme is rho_capsule inside and rho_fluid outside,
set "by tracking nodes inside the capsule").

Rays along y (the periodic direction, along which the capsule travels) are cast through every
lattice column (i, k) that the capsule's projection covers; where a ray meets the surface is
found triangle by triangle, and the nodes between the first and second, third and fourth ...
crossing are inside (half-open: y_in <= j < y_out).

A point of the (x, z) plane on a projected edge or vertex must be counted by exactly one of
the triangles that share it (otherwise a ray through an edge would cross the surface twice
or never). The edge functions are evaluated in one canonical direction (lower node index
first) so that both triangles of an edge see the same number with opposite signs, and ties
go by the top-left rule of rasterisation (Pineda 1988): on an edge whose direction, taken
counter-clockwise, has d_z > 0 (or d_z = 0 and d_x < 0) the point belongs to the triangle.
Together this makes the count watertight for any closed surface whose triangles do not
project to zero area exactly on a column.

:func:`mark_nodes` marks the nodes inside (the paper's density field); :func:`volume_fractions`
measures the fraction of each cell inside, along several rays per column.

Node (i, j, k) sits at position (i, j, k) (lattice units); marker coordinates are not wrapped,
node indices wrap periodically.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from swimhpc.compiled import njit

#: most surface crossings of one column (a convex capsule has 2)
MAX_CROSSINGS = 32


@njit(inline="always")
def _edge(x, u, v, qx, qz):
    """cross2(P_v - P_u, q - P_u) in the (x, z) plane, evaluated with the lower node index as
    the origin so that the two triangles of an edge get exactly opposite values."""
    if u < v:
        return ((x[v, 0] - x[u, 0]) * (qz - x[u, 2])
                - (x[v, 2] - x[u, 2]) * (qx - x[u, 0]))
    return -((x[u, 0] - x[v, 0]) * (qz - x[v, 2])
             - (x[u, 2] - x[v, 2]) * (qx - x[v, 0]))


@njit(inline="always")
def _owns(x, u, v, sign):
    """Top-left rule for the edge u -> v of a triangle made counter-clockwise by ``sign``."""
    dx = sign * (x[v, 0] - x[u, 0])
    dz = sign * (x[v, 2] - x[u, 2])
    return dz > 0.0 or (dz == 0.0 and dx < 0.0)


@njit
def crossings(x, triangles, lo_x, lo_z, cross, count):
    """Fill ``cross[i - lo_x, k - lo_z, :count]`` with the y where column (i, k) meets the
    surface. Returns False if a column has more than ``cross.shape[2]`` crossings."""
    ncx, ncz, cap = cross.shape[0], cross.shape[1], cross.shape[2]
    count[:, :] = 0
    ok = True
    for t in range(triangles.shape[0]):
        a, b, c = triangles[t, 0], triangles[t, 1], triangles[t, 2]
        s2 = ((x[b, 0] - x[a, 0]) * (x[c, 2] - x[a, 2])
              - (x[b, 2] - x[a, 2]) * (x[c, 0] - x[a, 0]))
        if s2 == 0.0:
            continue
        sign = 1.0 if s2 > 0.0 else -1.0
        i_lo = int(math.ceil(min(x[a, 0], x[b, 0], x[c, 0])))
        i_hi = int(math.floor(max(x[a, 0], x[b, 0], x[c, 0])))
        k_lo = int(math.ceil(min(x[a, 2], x[b, 2], x[c, 2])))
        k_hi = int(math.floor(max(x[a, 2], x[b, 2], x[c, 2])))
        own_ab = _owns(x, a, b, sign)
        own_bc = _owns(x, b, c, sign)
        own_ca = _owns(x, c, a, sign)
        for i in range(i_lo, i_hi + 1):
            for k in range(k_lo, k_hi + 1):
                qx = float(i)
                qz = float(k)
                w_c = sign * _edge(x, a, b, qx, qz)      # weight of c
                if w_c < 0.0 or (w_c == 0.0 and not own_ab):
                    continue
                w_a = sign * _edge(x, b, c, qx, qz)
                if w_a < 0.0 or (w_a == 0.0 and not own_bc):
                    continue
                w_b = sign * _edge(x, c, a, qx, qz)
                if w_b < 0.0 or (w_b == 0.0 and not own_ca):
                    continue
                y = (w_a * x[a, 1] + w_b * x[b, 1] + w_c * x[c, 1]) / (w_a + w_b + w_c)
                ci = i - lo_x
                ck = k - lo_z
                if ci < 0 or ci >= ncx or ck < 0 or ck >= ncz:
                    continue
                n = count[ci, ck]
                if n >= cap:
                    ok = False
                    continue
                cross[ci, ck, n] = y
                count[ci, ck] = n + 1
    return ok


@njit
def fill(cross, count, lo_x, lo_z, mask, value):
    """mask[node] = value for the nodes between pairs of sorted crossings. Returns the
    number of nodes set, or -1 if a column has an odd number of crossings."""
    nx, ny, nz = mask.shape
    total = 0
    odd = False
    for ci in range(cross.shape[0]):
        for ck in range(cross.shape[1]):
            n = count[ci, ck]
            if n == 0:
                continue
            if n % 2 == 1:
                odd = True
                continue
            ys = np.sort(cross[ci, ck, :n])
            i = (lo_x + ci) % nx
            k = (lo_z + ck) % nz
            for p in range(0, n, 2):
                for j in range(int(math.ceil(ys[p])), int(math.ceil(ys[p + 1]))):
                    mask[i, j % ny, k] = value
                    total += 1
    return -1 if odd else total


def column_box(x: np.ndarray) -> tuple[int, int, int, int]:
    """The integer columns (i, k) the surface can cover: lo_x, n_x, lo_z, n_z."""
    lo_x, hi_x = int(math.ceil(x[:, 0].min())), int(math.floor(x[:, 0].max()))
    lo_z, hi_z = int(math.ceil(x[:, 2].min())), int(math.floor(x[:, 2].max()))
    return lo_x, max(0, hi_x - lo_x + 1), lo_z, max(0, hi_z - lo_z + 1)


def mark_nodes(x: np.ndarray, triangles: np.ndarray, out: np.ndarray, value,
               max_crossings: int = MAX_CROSSINGS) -> int:
    """out[node] = value for every lattice node inside the closed surface ``x``; returns
    their number. Raises ValueError if the surface is not closed (an odd crossing count)."""
    lo_x, ncx, lo_z, ncz = column_box(x)
    cross = np.empty((ncx, ncz, max_crossings))
    count = np.zeros((ncx, ncz), dtype=np.int64)
    if not crossings(x, triangles, lo_x, lo_z, cross, count):
        raise ValueError(f"a lattice column crosses the membrane more than {max_crossings} "
                         "times")
    n = fill(cross, count, lo_x, lo_z, out, value)
    if n < 0:
        raise ValueError("a lattice column crosses the membrane an odd number of times: "
                         "the surface is not closed or intersects itself")
    return n


@njit
def lattice_columns(lo_x, ncx, sub):
    """(first lattice column, number of lattice columns) that the ``ncx`` sub-ray columns
    from ``lo_x`` fall in, ``sub`` sub-rays per lattice column (floor division)."""
    g0 = lo_x // sub
    return g0, ((lo_x + ncx - 1) // sub - g0 + 1 if ncx > 0 else 0)


@njit(inline="always")
def _fill_group(cross, count, ci_lo, ci_hi, lo_z, sub, phi, weight, i):
    """The sub-ray columns ci_lo <= ci < ci_hi (all in lattice column i) of
    :func:`fill_fractions`; returns (volume added, whether a sub-ray had an odd count)."""
    ny, nz = phi.shape[1], phi.shape[2]
    total = 0.0
    for ci in range(ci_lo, ci_hi):
        for ck in range(cross.shape[1]):
            n = count[ci, ck]
            if n == 0:
                continue
            if n % 2 == 1:
                return total, True
            if n == 2:  # a convex surface: no sort (no allocation in the parallel loop)
                a, b = cross[ci, ck, 0], cross[ci, ck, 1]
                cross[ci, ck, 0], cross[ci, ck, 1] = min(a, b), max(a, b)
                ys = cross[ci, ck, :2]
            else:
                ys = np.sort(cross[ci, ck, :n])
            k = ((lo_z + ck) // sub) % nz
            for p in range(0, n, 2):
                y_in = ys[p]
                y_out = ys[p + 1]
                j0 = int(math.floor(y_in + 0.5))
                j1 = int(math.floor(y_out + 0.5))
                for j in range(j0, j1 + 1):
                    lo = max(y_in, j - 0.5)
                    hi = min(y_out, j + 0.5)
                    if hi > lo:
                        phi[i, j % ny, k] += weight * (hi - lo)
                        total += weight * (hi - lo)
    return total, False


@njit(parallel=True)
def fill_fractions(cross, count, lo_x, lo_z, sub, phi, weight):
    """phi[i, j, k] += weight * (length of the inside part of sub-ray (a, b) of column (i, k)
    within the cell [j - 1/2, j + 1/2]), for the sub-rays a, b = 0..sub-1 of every column
    (``cross`` indexed by sub-ray). Returns the total added (the enclosed volume when
    weight = 1/sub^2), or -1 if a sub-ray has an odd number of crossings.

    Parallel over the lattice columns i: the sub-rays of one column i are one work item (no
    two items write the same node, so phi is the same for any number of threads, bit for
    bit; only the returned total's summation order depends on it). The caller makes sure
    that the surface spans at most the grid in x (:func:`volume_fractions`)."""
    nx = phi.shape[0]
    ncx = cross.shape[0]
    g0, groups = lattice_columns(lo_x, ncx, sub)
    total = 0.0
    odd = 0
    for g in prange(groups):
        part, bad = _fill_group(cross, count, max(0, (g0 + g) * sub - lo_x),
                                min(ncx, (g0 + g + 1) * sub - lo_x), lo_z, sub, phi, weight,
                                (g0 + g) % nx)
        total += part
        odd += int(bad)
    return -1.0 if odd else total


class RayWork:
    """Scratch buffers of :func:`volume_fractions`, kept between calls (the crossings of a
    capsule of radius 13 cells with 4 x 4 rays per column are 5 MB: allocated anew each step,
    their first touch alone cost about a millisecond)."""

    def __init__(self) -> None:
        self.cross = np.empty((0, 0, 0))
        self.count = np.zeros((0, 0), dtype=np.int64)

    def get(self, ncx: int, ncz: int, cap: int) -> tuple[np.ndarray, np.ndarray]:
        c = self.cross
        if c.shape[0] < ncx or c.shape[1] < ncz or c.shape[2] != cap:
            self.cross = np.empty((ncx + 8, ncz + 8, cap))
            self.count = np.zeros((ncx + 8, ncz + 8), dtype=np.int64)
        return self.cross[:ncx, :ncz], self.count[:ncx, :ncz]


def volume_fractions(x: np.ndarray, triangles: np.ndarray, phi: np.ndarray, sub: int,
                     weight: float = 1.0, max_crossings: int = MAX_CROSSINGS,
                     work: RayWork | None = None) -> float:
    """Add ``weight`` times the fraction of each lattice cell (the unit cube around its node)
    that lies inside the closed surface ``x`` to ``phi``, measured along ``sub`` x ``sub``
    rays per column (along y the inside length is exact, so phi changes continuously as the
    surface moves along y). Returns the volume added / weight. ``work``: buffers to reuse."""
    xs = x.copy()
    xs[:, 0] = sub * (x[:, 0] + 0.5) - 0.5       # sub-ray (i, a) at integer i*sub + a
    xs[:, 2] = sub * (x[:, 2] + 0.5) - 0.5
    lo_x, ncx, lo_z, ncz = column_box(xs)
    if lattice_columns(lo_x, ncx, sub)[1] > phi.shape[0]:
        raise ValueError(f"the surface spans more than the grid's {phi.shape[0]} columns in x")
    cross, count = (work or RayWork()).get(ncx, ncz, max_crossings)
    if not crossings(xs, triangles, lo_x, lo_z, cross, count):
        raise ValueError(f"a sub-ray crosses the membrane more than {max_crossings} times")
    total = fill_fractions(cross, count, lo_x, lo_z, sub, phi, weight / sub ** 2)
    if total < 0:
        raise ValueError("a sub-ray crosses the membrane an odd number of times: the surface "
                         "is not closed or intersects itself")
    return total / weight
