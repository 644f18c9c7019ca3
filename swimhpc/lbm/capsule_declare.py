"""The capsule's part of the lattice Boltzmann declaration (sections 2.1 and 2.3 of the paper):
its scene keys, buffers, costs and checks. Plain Python (``describe`` and ``plan`` import it);
:mod:`swimhpc.lbm.declare` includes it.

Buffers of ``particle.shape = "capsule"`` (N = 10 4^s + 2 nodes, M = 20 4^s triangles,
E = 30 4^s hinges):

* always: the node positions, forces and velocities (N, 3), the record of the samples, the
  force field and the macroscopic output of the fused step (the immersed boundary spreads
  into the one and interpolates from the other);
* ``inside_fraction`` (nx, ny, nz) and the ``interior`` flags (uint8), when gravity (it
  acts on the inside) or the density contrast (it sets rho there) is on;
* ``capsule_positions`` (samples, N, 3) only when ``output.series`` asks for ``positions``
  or ``zeta_tot``;
* per effect: ``membrane`` the triangles' G_s, A_0 and inverse reference metric,
  ``bending`` the hinges with their kappa and beta^0 -- the named tuples of
  :mod:`swimhpc.lbm.membrane` hold these buffers, filled from the reference mesh.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from swimhpc.effects import Buffer
from swimhpc.errors import SceneError
from swimhpc.geometry import icosphere
from swimhpc.scene.fields import Field

#: columns of the capsule record (:class:`swimhpc.lbm.capsule.CapsuleCoupling`)
RECORD = ("time", "x_c", "y_c", "z_c", "volume", "area", "deformation", "inclination",
          "area_ratio_min", "area_ratio_max")

#: series a capsule run can return
SERIES = ("x_c", "y_c", "z_c", "zeta_tot", "deformation", "inclination", "volume_ratio",
          "area_ratio", "positions")

#: work units (1e-7 s) per step: per triangle of the neo-Hookean force, per hinge of the
#: bending force, per triangle of the volume penalty, per node of the immersed boundary
#: (interpolation + spreading, 2 x 64 stencil nodes) and per inside node of the interior
#: tracking and gravity (measured: benchmarks/lbm_capsule.py, benchmarks/RESULTS.md)
TRIANGLE_UNITS = 0.25
HINGE_UNITS = 0.4
VOLUME_UNITS = 0.1
MARKER_UNITS = 12.0
INSIDE_UNITS = 0.05
#: extra per cell of the variable-density collision over the plain MRT
DENSITY_CELL_UNITS = 0.05


def nodes(scene) -> int:
    return 10 * 4 ** scene.particle["mesh_subdivisions"] + 2


def triangles(scene) -> int:
    return 20 * 4 ** scene.particle["mesh_subdivisions"]


def hinges(scene) -> int:
    return 30 * 4 ** scene.particle["mesh_subdivisions"]


MODEL = (
    Field("bending_reference", str, "rest angle beta^0 of the bending V_b = kappa_c/2 "
          "sum (beta - beta^0)^2 (eq. cap_Vb, each pair of neighbouring triangles once): "
          "'initial', the angles of the initial mesh (Krüger 2011: the sphere is free of "
          "stress), or 'flat', beta^0 = 0 (the equation as written)", "initial",
          choices=("initial", "flat")),
    Field("density_field", str, "how the density field rho_capsule / rho_f of the "
          "variable-density scheme and the weight are laid on the lattice: 'nodes' (the "
          "paper: rho_capsule at the nodes inside the membrane, rho_f outside) or "
          "'volume-fraction' (rho_f + (rho_capsule - rho_f) phi, phi the inside fraction "
          "of each node's cell, numerics.fraction_rays^2 rays per column; it moves "
          "continuously with the membrane)", "volume-fraction",
          choices=("nodes", "volume-fraction")),
)

SHEAR = (
    Field("rate", float, "shear rate gamma_dot of effects.shear_flow: the walls x = 1/2 and "
          "x = n + 1/2 slide along y with -+ gamma_dot n/2", None, (0, 0, -1), positive=True),
)

NUMERICS = (
    Field("min_area_ratio", float, "stability limit of a capsule: a triangle whose area "
          "ratio A/A_0 falls below this (or turns inside out) stops the run as unstable "
          "('membrane')", 0.2, positive=True),
    Field("max_area_ratio", float, "stability limit of a capsule: a triangle stretched "
          "beyond A/A_0 = this stops the run as unstable ('membrane')", 5.0, positive=True),
    Field("max_volume_drift", float, "stability limit of a capsule: |V/V_0 - 1| above this "
          "stops the run as unstable ('volume': the membrane leaks or collapses)", 0.1,
          positive=True),
    Field("fraction_rays", int, "rays per column and direction measuring the inside "
          "fractions (model.density_field = 'volume-fraction')", 4, positive=True),
    Field("density_smoothing", int, "passes of the binomial filter [1/4, 1/2, 1/4] along "
          "each axis over the inside fractions (the interface of the density field widens "
          "by about one cell per pass; 0: as laid, the paper's sharp field)", 2, minimum=0),
    Field("max_mesh_spacing", float, "a mesh whose longest edge exceeds this many lattice "
          "cells is refused: the four-point kernels of neighbouring nodes stop overlapping "
          "and fluid leaks through the membrane (the paper's 642 nodes on R = 13.2 cells: "
          "2.17)", 2.5, positive=True),
    Field("min_mesh_spacing", float, "a mesh whose shortest edge is below this many "
          "lattice cells is refused: the four-point kernel averages over several nodes, so "
          "the mesh's shortest deformations are not damped by the fluid; measured "
          "(docs/REPRODUCTION.md, 'The mesh on the lattice'): at U = 0.5 m/s the capsule's "
          "deformation grows without end with 642 nodes on R = 4 cells (edges from 0.55), "
          "stays constant with 162 nodes (from 1.10)", 0.75, positive=True),
    Field("min_capsule_radius_cells", float, "a capsule radius below this many lattice "
          "cells is refused (the four-point kernel spreads over 4 cells)", 3.0, positive=True),
)


@lru_cache(maxsize=None)
def edge_range(subdivisions: int) -> tuple[float, float]:
    """The shortest and the longest edge of the unit icosphere."""
    mesh = icosphere.icosphere(subdivisions)
    e = icosphere.edges(mesh.triangles)
    length = np.linalg.norm(mesh.vertices[e[:, 0]] - mesh.vertices[e[:, 1]], axis=1)
    return float(length.min()), float(length.max())


def membrane_buffers(scene, value):
    m = triangles(scene)
    return (Buffer("shear_modulus", (m,), doc="G_s per triangle (Janus: alpha G on one half)"),
            Buffer("shear_area", (m,), doc="reference area A_0 per triangle"),
            Buffer("shear_metric", (m, 3), doc="inverse reference metric (11, 12, 22)"))


def bending_buffers(scene, value):
    e = hinges(scene)
    return (Buffer("hinges", (e, 4), "int64", "per hinge: nodes a, b, c, d"),
            Buffer("bending_modulus", (e,), doc="kappa_c per hinge (Janus: mean factor)"),
            Buffer("bending_rest", (e,), doc="rest angle beta^0 per hinge"))


def membrane_cost(scene, value) -> float:
    return TRIANGLE_UNITS * triangles(scene)


def bending_cost(scene, value) -> float:
    return HINGE_UNITS * hinges(scene)


def volume_cost(scene, value) -> float:
    return VOLUME_UNITS * triangles(scene)


def base_buffers(scene, grid: tuple[int, int, int], record: int) -> tuple[Buffer, ...]:
    n = nodes(scene)
    eff = scene.effects
    out = [Buffer("nodes", (n, 3), doc="membrane node positions (lattice units)"),
           Buffer("node_forces", (n, 3), doc="membrane forces on the nodes"),
           Buffer("node_velocities", (n, 3), doc="fluid velocity at the nodes"),
           Buffer("capsule_record", (record, len(RECORD)), doc="samples: " + ", ".join(RECORD))]
    if eff["gravity"] or eff["density_contrast"]:
        out.append(Buffer("inside_fraction", grid, doc="phi: 1 inside the membrane, 0 outside "
                          "(fractions with model.density_field = 'volume-fraction')"))
        out.append(Buffer("interior", grid, "uint8", "flags: phi > 0 (1), a lattice "
                          "neighbour of such a node (2)"))
    if {"positions", "zeta_tot"} & set(scene.output["series"]):
        out.append(Buffer("capsule_positions", (record, n, 3),
                          doc="sampled node positions (model units)"))
    return tuple(out)


def cost(scene, cells: int) -> float:
    """Work units per step of the capsule's coupling (the membrane terms count as effects)."""
    n = nodes(scene)
    r = scene.get("particle.radius") or 0.0
    inside = 4.2 * (r / scene.numerics["dx"]) ** 3
    extra = DENSITY_CELL_UNITS * cells if scene.effects["density_contrast"] else 0.0
    return MARKER_UNITS * n + INSIDE_UNITS * inside + extra


def check(scene) -> None:
    eff, p, num = scene.effects, scene.particle, scene.numerics
    shape = p["shape"]
    if eff["shear_flow"] and not eff["walls"]:
        raise SceneError("effects.shear_flow", "the shear is driven by the walls: it needs "
                         "effects.walls = true")
    if eff["density_contrast"] and shape != "capsule":
        raise SceneError("effects.density_contrast", "the variable-density scheme tracks the "
                         f"inside of a capsule's membrane; shape is '{shape}'")
    if shape != "capsule":
        return
    radius_cells = p["radius"] / num["dx"]
    if radius_cells < num["min_capsule_radius_cells"]:
        raise SceneError("particle.radius", f"is {radius_cells:.3g} lattice cells, below "
                         "numerics.min_capsule_radius_cells = "
                         f"{num['min_capsule_radius_cells']:g}: refine numerics.dx")
    shortest, spacing = (e * radius_cells for e in edge_range(p["mesh_subdivisions"]))
    if spacing > num["max_mesh_spacing"]:
        raise SceneError("particle.mesh_subdivisions", f"{p['mesh_subdivisions']} gives mesh "
                         f"edges up to {spacing:.3g} lattice cells, above "
                         f"numerics.max_mesh_spacing = {num['max_mesh_spacing']:g}: the fluid "
                         "would leak through the membrane (subdivide the mesh further)")
    if shortest < num["min_mesh_spacing"]:
        raise SceneError("particle.mesh_subdivisions", f"{p['mesh_subdivisions']} gives mesh "
                         f"edges down to {shortest:.3g} lattice cells, below "
                         f"numerics.min_mesh_spacing = {num['min_mesh_spacing']:g}: the "
                         "fluid does not damp the mesh's shortest deformations (subdivide "
                         "the mesh less, or refine numerics.dx)")
    if num["min_area_ratio"] >= 1.0 or num["max_area_ratio"] <= 1.0:
        raise SceneError("numerics.min_area_ratio", "the area-ratio limits must bracket 1 "
                         f"(got {num['min_area_ratio']:g} and {num['max_area_ratio']:g})")
    if eff["walls"]:
        # the box holds the capsule with the four-point stencil clear of the walls
        needed = 2.0 * radius_cells + 4.0
        if num["box_cells"] < needed:
            raise SceneError("numerics.box_cells", f"{num['box_cells']} cells cannot hold a "
                             f"capsule of radius {radius_cells:.3g} cells with its immersed-"
                             f"boundary stencil clear of the walls (needs >= {needed:.3g})")
    elif num["box_cells"] < 2.0 * radius_cells + 4.0:
        raise SceneError("numerics.box_cells", f"{num['box_cells']} cells: the capsule "
                         f"(radius {radius_cells:.3g} cells) would touch its periodic images")
