"""Lattice nodes inside the membrane (swimhpc.lbm.interior)."""

from __future__ import annotations

import numpy as np
import pytest

from swimhpc.geometry import icosphere
from swimhpc.lbm.interior import mark_nodes, volume_fractions

RNG = np.random.default_rng(11)


def winding_number(points, vertices, triangles):
    """Generalised winding number (sum of solid angles / 4 pi; Van Oosterom & Strackee
    1983): 1 inside a closed outward surface, 0 outside. The brute-force reference."""
    out = np.zeros(len(points))
    for chunk in np.array_split(np.arange(len(points)), max(1, len(points) // 500)):
        p = points[chunk][:, None, :]
        a, b, c = (vertices[triangles[:, k]][None] - p for k in range(3))
        la, lb, lc = (np.linalg.norm(v, axis=-1) for v in (a, b, c))
        num = np.einsum("...i,...i", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("...i,...i", a, b) * lc
               + np.einsum("...i,...i", a, c) * lb + np.einsum("...i,...i", b, c) * la)
        out[chunk] = (2 * np.arctan2(num, den)).sum(axis=1) / (4 * np.pi)
    return out


def _check_against_winding(x, triangles, shape):
    mask = np.zeros(shape, dtype=np.uint8)
    n = mark_nodes(x, triangles, mask, 1)
    grid = np.stack(np.meshgrid(*(np.arange(s) for s in shape), indexing="ij"),
                    axis=-1).reshape(-1, 3).astype(float)
    w = winding_number(grid, x, triangles).reshape(shape)
    # no lattice node lies within round-off of the surface for these random placements
    assert np.all((np.abs(w) < 1e-6) | (np.abs(w - 1) < 1e-6))
    np.testing.assert_array_equal(mask, (w > 0.5).astype(np.uint8))
    assert n == mask.sum()
    return mask


def test_sphere_interior_matches_winding_number():
    mesh = icosphere.icosphere(2, radius=5.3)
    x = mesh.vertices + np.array([8.37, 7.91, 8.12])
    mask = _check_against_winding(x, mesh.triangles, (17, 17, 17))
    vol = icosphere.enclosed_volume(x, mesh.triangles)
    assert abs(mask.sum() - vol) < 0.1 * vol       # node count ~ volume (one node per cell)


def test_deformed_capsule_interior_matches_winding_number():
    mesh = icosphere.icosphere(3, radius=6.0)
    x = mesh.vertices * np.array([1.4, 0.7, 1.0])
    x = x + 0.15 * RNG.standard_normal(x.shape) + np.array([10.2, 9.6, 9.9])
    _check_against_winding(x, mesh.triangles, (21, 20, 20))


def test_nodes_on_edges_and_vertices_counted_once():
    """An icosphere centred on a node with poles on lattice lines: many rays pass through
    vertices and edges exactly; the tie rule still gives a watertight count."""
    mesh = icosphere.icosphere(1, radius=4.0)
    x = mesh.vertices + np.array([6.0, 6.0, 6.0])
    mask = np.zeros((13, 13, 13), dtype=np.uint8)
    mark_nodes(x, mesh.triangles, mask, 1)
    grid = np.stack(np.meshgrid(*(np.arange(13),) * 3, indexing="ij"), axis=-1)
    w = winding_number(grid.reshape(-1, 3).astype(float), x, mesh.triangles).reshape(mask.shape)
    clear = (np.abs(w) < 1e-6) | (np.abs(w - 1) < 1e-6)
    np.testing.assert_array_equal(mask[clear], (w[clear] > 0.5).astype(np.uint8))
    assert mask[6, 6, 6] == 1 and mask[6, 2, 6] in (0, 1)
    # the column through both poles (x = z = 6) holds j in [2, 10): the half-open rule
    assert mask[6, :, 6].tolist() == [0, 0, 1, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0]


def test_periodic_wrap_and_clearing():
    """A capsule across the periodic y edge marks the same number of nodes as one inside the
    box, and marking it again with 0 clears exactly what was set."""
    mesh = icosphere.icosphere(2, radius=4.0)
    shape = (12, 16, 12)
    mask = np.zeros(shape, dtype=np.uint8)
    inside = mark_nodes(mesh.vertices + np.array([5.7, 8.3, 6.2]), mesh.triangles, mask, 1)
    other = np.zeros_like(mask)
    across = mark_nodes(mesh.vertices + np.array([5.7, 16.3, 6.2]), mesh.triangles, other, 1)
    assert inside == across == mask.sum() == other.sum()
    assert other[:, 0, :].any() and other[:, 15, :].any()
    mark_nodes(mesh.vertices + np.array([5.7, 16.3, 6.2]), mesh.triangles, other, 0)
    assert not other.any()


def test_volume_fractions():
    """The inside fraction of each cell: between 0 and 1, 1 deep inside and 0 outside (as the
    node marks), summing to the enclosed volume (exact along y; the sub-rays sample x and z,
    error ~ the surface's share at 1/sub resolution: 0.5 % at sub = 4), continuous as the
    surface moves along y."""
    mesh = icosphere.icosphere(3, radius=4.0)
    x = mesh.vertices + np.array([6.3, 6.7, 6.1])
    vol = icosphere.enclosed_volume(x, mesh.triangles)
    phi = np.zeros((14, 14, 14))
    total = volume_fractions(x, mesh.triangles, phi, 4)
    assert total == pytest.approx(phi.sum(), rel=1e-12)
    assert total == pytest.approx(vol, rel=5e-3)
    assert phi.min() >= 0.0 and phi.max() <= 1.0 + 1e-12
    nodes = np.zeros(phi.shape, dtype=np.uint8)
    mark_nodes(x, mesh.triangles, nodes, 1)
    assert np.all(phi[nodes == 0] < 1.0) and np.all(phi[nodes == 1] > 0.0)
    assert (phi == 1.0).sum() > 100
    moved = np.zeros_like(phi)
    volume_fractions(x + [0.0, 1e-3, 0.0], mesh.triangles, moved, 4)
    assert np.abs(moved - phi).max() < 2e-3


def test_volume_fractions_are_the_same_on_any_number_of_threads_and_across_x():
    """The parallel fill (one work item per lattice column x) gives phi bit for bit on 1 and
    2 threads, reusing its buffers (RayWork) changes nothing, and a surface across the
    periodic x boundary gives the rolled phi (to round-off of the shifted coordinates)."""
    import numba

    from swimhpc.lbm.interior import RayWork

    mesh = icosphere.icosphere(3, radius=4.0)
    x = mesh.vertices + np.array([6.3, 6.7, 6.1])
    out = {}
    work = RayWork()
    before = numba.get_num_threads()
    try:
        for threads in sorted({1, min(2, numba.config.NUMBA_NUM_THREADS)}):
            numba.set_num_threads(threads)
            for w in (None, work, work):
                phi = np.zeros((14, 14, 14))
                volume_fractions(x, mesh.triangles, phi, 4, work=w)
                out.setdefault("phi", phi)
                assert np.array_equal(phi, out["phi"]), (threads, w)
    finally:
        numba.set_num_threads(before)
    across = np.zeros((14, 14, 14))
    volume_fractions(x - [6.0, 0.0, 0.0], mesh.triangles, across, 4, work=work)
    np.testing.assert_allclose(across, np.roll(out["phi"], -6, axis=0), atol=1e-12)


def test_a_surface_wider_than_the_grid_is_refused():
    """Two columns of the surface on one node of a periodic grid would be filled by two
    parallel work items at once: refused with the reason instead."""
    mesh = icosphere.icosphere(2, radius=4.0)
    with pytest.raises(ValueError, match="spans more than the grid"):
        volume_fractions(mesh.vertices + 3.0, mesh.triangles, np.zeros((6, 14, 14)), 4)


def test_open_surface_refused():
    mesh = icosphere.icosphere(2, radius=4.0)
    x = mesh.vertices + 6.3
    mask = np.zeros((14, 14, 14), dtype=np.uint8)
    with pytest.raises(ValueError, match="odd number"):
        mark_nodes(x, mesh.triangles[:-5], mask, 1)
