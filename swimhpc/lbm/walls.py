"""Geometry of the box and of its walls (pure NumPy; section 2.3 of the paper).

With ``effects.walls`` the box of ``numerics.box_cells`` = n fluid cells per edge is closed in
x and z by halfway bounce-back walls: one layer of solid nodes on each side, so the arrays are
(n + 2, n, n + 2) and the walls lie halfway between the solid layer and the first fluid layer,
a distance n apart (fluid nodes at 1..n, walls at 1/2 and n + 1/2). The box is periodic in y
(and in x and z without walls: arrays n^3).

A *boundary link* joins a fluid node x to a solid node x - c_q: the fluid node pulls
population q from there, so the boundary pre-pass (:mod:`swimhpc.lbm.boundary`) writes the
bounced-back value into that slot. :func:`links_from_mask` finds the links of any solid mask;
:func:`wall_links` builds those of the walls from one (x, z) cross-section (the walls do not
depend on y), with the wall each link belongs to as its body id.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from swimhpc.lbm.lattice import C, Q

#: axes closed by walls when ``effects.walls`` is on (x and z; y is the shaking direction)
WALL_AXES = (0, 2)
#: body ids of the four walls, in the order of :func:`wall_links`
WALL_NAMES = ("x-", "x+", "z-", "z+")


class LinkList(NamedTuple):
    """Boundary links: flat index of the fluid node, flat index of the solid node x - c_q
    (the slot the pre-pass writes), the direction q, and the body the solid node belongs to.
    Flat index = (x * ny + y) * nz + z."""

    fluid: np.ndarray   # int64
    solid: np.ndarray   # int64
    q: np.ndarray       # int64
    body: np.ndarray    # int64

    def __len__(self) -> int:
        return int(self.fluid.size)


def grid_shape(box_cells: int, walls: bool) -> tuple[int, int, int]:
    n = int(box_cells)
    return (n + 2, n, n + 2) if walls else (n, n, n)


def wall_mask(shape: tuple[int, int, int], axes: tuple[int, ...] = WALL_AXES) -> np.ndarray:
    """uint8 mask, 1 on the first and last layer along each axis in ``axes``."""
    solid = np.zeros(shape, dtype=np.uint8)
    for a in axes:
        index = [slice(None)] * 3
        for end in (0, shape[a] - 1):
            index[a] = end
            solid[tuple(index)] = 1
    return solid


def links_from_mask(solid: np.ndarray) -> LinkList:
    """All boundary links of a solid mask (periodic wrap), in the order of :func:`_sorted`;
    body 0."""
    shape = solid.shape
    fluid_nodes = solid == 0
    flat = np.arange(solid.size, dtype=np.int64).reshape(shape)
    parts_f, parts_s, parts_q = [], [], []
    for q in range(1, Q):
        c = tuple(int(v) for v in C[q])
        # pulled from x - c_q: np.roll(a, c)[x] = a[x - c]
        hit = fluid_nodes & (np.roll(solid, c, axis=(0, 1, 2)) != 0)
        parts_f.append(flat[hit])
        parts_s.append(np.roll(flat, c, axis=(0, 1, 2))[hit])
        parts_q.append(np.full(int(hit.sum()), q, dtype=np.int64))
    return _sorted(np.concatenate(parts_f), np.concatenate(parts_s), np.concatenate(parts_q),
                   np.zeros(sum(p.size for p in parts_f), dtype=np.int64))


def _sorted(fluid, solid, q, body) -> LinkList:
    """The links sorted by population q, then fluid node: the boundary pre-pass then reads
    and writes each population's plane in order (2x faster than in node order for the
    walls of a 128^3 box, whose z walls otherwise touch a new cache line per link:
    ``python benchmarks/lbm_speed.py --no-speed --phases``, benchmarks/RESULTS.md). Every link writes its own solid slot, so the order changes no
    population, only the order in which the exchanged momenta are summed."""
    order = np.lexsort((fluid, q))
    return LinkList(fluid[order], solid[order], q[order], body[order])


def _cross_section(shape, axes):
    """Links of the walls in the (x, z) plane: (x, z, q, body) for every q (any c_y)."""
    nx, _, nz = shape
    solid = wall_mask((nx, 1, nz), axes)[:, 0, :]
    xs, zs = np.meshgrid(np.arange(nx), np.arange(nz), indexing="ij")
    rows = []
    for q in range(1, Q):
        cx, cz = int(C[q, 0]), int(C[q, 2])
        sx, sz = (xs - cx) % nx, (zs - cz) % nz
        hit = (solid == 0) & (solid[sx, sz] != 0)
        body = np.where(sx[hit] == 0, 0, np.where(sx[hit] == nx - 1, 1,
                                                  np.where(sz[hit] == 0, 2, 3)))
        for x, z, b in zip(xs[hit], zs[hit], body):
            rows.append((int(x), int(z), q, int(b)))
    return np.array(rows, dtype=np.int64).reshape(-1, 4)


def wall_link_count(shape: tuple[int, int, int], axes: tuple[int, ...] = WALL_AXES) -> int:
    return len(_cross_section(shape, axes)) * shape[1]


def wall_links(shape: tuple[int, int, int], axes: tuple[int, ...] = WALL_AXES) -> LinkList:
    """The links of the walls, body ids 0..3 as in :data:`WALL_NAMES` (a link into a corner
    solid node belongs to the x wall)."""
    nx, ny, nz = shape
    cs = _cross_section(shape, axes)
    x, z, q, body = (np.repeat(cs[:, i][None, :], ny, axis=0) for i in range(4))
    y = np.repeat(np.arange(ny, dtype=np.int64)[:, None], len(cs), axis=1)
    sy = (y - C[q, 1]) % ny
    sx, sz = (x - C[q, 0]) % nx, (z - C[q, 2]) % nz
    fluid = (x * ny + y) * nz + z
    solid = (sx * ny + sy) * nz + sz
    return _sorted(fluid.ravel(), solid.ravel(), q.ravel(), body.ravel())
