"""The capsule on the lattice: immersed-boundary coupling of the membrane to the fluid
(sections 2.1 and 2.3 of the paper), registered for ``particle.shape = "capsule"``.

Each step n (lattice units, dx = dt = rho_f = 1; :mod:`swimhpc.lbm.stepper`):

* ``before_step(n)``: the membrane forces F_m = -dV/dX_m of the node positions X^(n-1)
  (:mod:`swimhpc.lbm.membrane`) are spread into the force field (:mod:`swimhpc.lbm.ibm`),
  and gravity acts on the density contrast: every node receives -(rho_capsule - rho_f) g
  phi V / sum(phi) e_y, phi its inside fraction, so that the weight minus buoyancy is
  exactly (rho_capsule - rho_f) V g with V the mesh's volume (sum(phi) fluctuates by the
  surface's share of nodes as the capsule moves; its mean is V); without walls
  (``effects.walls = false``: periodic in all directions) nothing else could carry that
  weight and the whole box would accelerate for ever, so every node of the box also gets
  the uniform force density +(rho_capsule - rho_f) g V / N e_y (N the box's nodes: the mean
  pressure gradient of a periodic array, Hasimoto 1959), added to the drive
  (:class:`BalancedDrive`); the total momentum then stays zero;
* the fused step n collides with the drive rho_f du0/dt on every node -- inside the capsule
  too, it stands for the pressure gradient that shakes the liquid -- plus that field;
  with ``effects.density_contrast`` the nodes in and around the capsule (the interior flags)
  are then collided again from the same streamed populations with the variable-density MRT
  (:func:`swimhpc.lbm.variable_density.collide_flagged`), which overwrites the fluid's
  result there: the fluid's vectorised kernel runs unchanged everywhere else;
* ``after_step(n)``: the fluid velocity u^n is interpolated to the nodes, which move with
  it, X^n = X^(n-1) + U^n (explicit Euler; the membrane is massless), and the nodes inside
  the membrane are found again (:mod:`swimhpc.lbm.interior`).

Only the neighbourhood of the capsule is touched: the force field is cleared in the box the
last step wrote, the interior mask in the box of the last interior.
"""

from __future__ import annotations

import numpy as np

from swimhpc.geometry import icosphere
from swimhpc.lbm import capsule_observables as co
from swimhpc.lbm import ibm, membrane, units
from swimhpc.lbm.boxes import add_weighted, clear_box, clear_box3, sum_box
from swimhpc.lbm import variable_density as vd
from swimhpc.lbm.forcing import BalancedDrive
from swimhpc.lbm.interior import RayWork, mark_nodes, volume_fractions
from swimhpc.lbm.stepper import Coupling
from swimhpc.observables import decimation, fit_window, mean_velocity
from swimhpc.results import UnstableRun
from swimhpc.scene.schema import ENERGY, LENGTH, STIFFNESS, TIME, VOLUME_MODULUS

#: stencil half-width of the four-point kernel: a node at distance >= 2 gets no weight
STENCIL = 2


def box_of(x: np.ndarray, margin: int) -> tuple[int, int, int, int, int, int]:
    """Integer box [lo, hi) around the points, ``margin`` nodes beyond the stencil."""
    lo = np.floor(x.min(axis=0)).astype(int) - margin
    hi = np.floor(x.max(axis=0)).astype(int) + margin + 2
    return int(lo[0]), int(hi[0]), int(lo[1]), int(hi[1]), int(lo[2]), int(hi[2])


def lattice_membrane(scene, vertices: np.ndarray, triangles: np.ndarray, buffers=None):
    """The active membrane terms of a scene in lattice units (None for a term that is off),
    built on the reference mesh ``vertices``; with ``buffers`` (the run's allocated buffers,
    :mod:`swimhpc.lbm.capsule_declare`) the terms' arrays are those buffers."""
    lu = units.lattice_units(scene)
    p, eff = scene.particle, scene.effects
    alpha = p["elasticity_ratio"]
    factors = None
    if alpha != 1.0:
        factors = membrane.janus_factors(vertices, triangles, alpha, p["orientation"])
    shear = bend = vol = None
    if eff["membrane"]:
        shear = membrane.shear_elasticity(
            vertices, triangles, lu.to_lattice(p["shear_modulus"], STIFFNESS), factors)
    if eff["bending"]:
        bend = membrane.bending(vertices, triangles,
                                lu.to_lattice(p["bending_modulus"], ENERGY), factors,
                                scene.model["bending_reference"])
    if eff["volume_penalty"]:
        vol = membrane.volume_penalty(vertices, triangles,
                                      lu.to_lattice(p["volume_modulus"], VOLUME_MODULUS))
    if buffers is not None:
        shear = _into(shear, buffers, ("shear_modulus", "shear_area", "shear_metric"))
        bend = _into(bend, buffers, ("hinges", "bending_modulus", "bending_rest"))
    return shear, bend, vol


def _into(term, buffers, names):
    """The named tuple ``term`` with its arrays copied into the declared buffers."""
    if term is None:
        return None
    for name, array in zip(names, term):
        buffers[name][...] = array
    return type(term)(*(buffers[name] for name in names))


def initial_centre(shape: tuple[int, int, int]) -> np.ndarray:
    """The middle of the fluid box (fluid nodes 1..n between walls at 1/2 and n + 1/2 in a
    walled direction; 0..n-1 in a periodic one: the middle is the same formula)."""
    nx, ny, nz = shape
    return np.array([(nx - 1) / 2.0, ny / 2.0, (nz - 1) / 2.0])


class CapsuleCoupling(Coupling):
    """The capsule of ``particle.shape = "capsule"``: see the module docstring."""

    name = "capsule"

    def __init__(self, scene, model, state, drive):
        self.scene = scene
        self.lu = units.lattice_units(scene)
        p, eff, num = scene.particle, scene.effects, scene.numerics
        radius = self.lu.to_lattice(p["radius"], LENGTH)
        mesh = icosphere.icosphere(p["mesh_subdivisions"], radius)
        self.triangles = mesh.triangles
        self.reference = mesh.vertices.copy()
        self.ref_area = icosphere.triangle_areas(mesh.vertices, mesh.triangles)
        self.area0 = float(self.ref_area.sum())
        self.volume0 = float(icosphere.enclosed_volume(mesh.vertices, mesh.triangles))
        buf = state.buffers
        self.terms = lattice_membrane(scene, mesh.vertices, mesh.triangles, buf)
        self.x = buf["nodes"]
        self.x[...] = mesh.vertices + initial_centre(state.shape)
        self.forces = buf["node_forces"]
        self.velocity = buf["node_velocities"]
        self.field = state.force_field
        self.shape = state.shape
        self.mask = self.phi = None
        if "interior" in buf:
            self.mask = buf["interior"].reshape(state.shape)
            self.phi = buf["inside_fraction"].reshape(state.shape)
        self.fraction_rays = (num["fraction_rays"]
                              if scene.model["density_field"] == "volume-fraction" else 0)
        self.smoothing = num["density_smoothing"]
        self._work = None
        self._rays = RayWork()  # scratch of the inside fractions
        self.contrast = p["density"] / scene.fluid["density"] - 1.0
        self.g = units.gravity(scene)
        self.walls = bool(eff["walls"])
        self.limits = (num["min_area_ratio"], num["max_area_ratio"], num["max_volume_drift"])
        self._box = None
        self._mask_box = None
        self.every = decimation(int(round(units.steps_per_period(scene))),
                                scene.output["samples_per_period"])
        self.record = buf["capsule_record"]
        self.positions = buf.get("capsule_positions")
        self.energies = (0.0, 0.0, 0.0)
        self.phi_sum = 0.0
        self._step = 0
        self.vd_par = None
        self._nodes = None
        self._n_flagged = 0
        self.stepper = None
        self._update_interior()

    # -- the coupling hooks ------------------------------------------------------------

    def start(self, stepper) -> None:
        """Keep the stepper; with ``effects.density_contrast`` build the variable-density
        collision of the fluid's rates (BGK: all rates 1/tau) over the interior fields that
        :meth:`after_step` keeps up to date, and at step 0 give the inside nodes the
        equilibrium of the capsule's density moving with the liquid (rho_0 = 1, momentum
        rho_capsule u; with the "momentum" start the liquid's momentum rho_f u)."""
        self.stepper = stepper
        if self.g != 0.0 and self.phi is not None and not self.walls:
            stepper.drive = BalancedDrive(stepper.drive)
        if self.scene.effects["density_contrast"]:
            self.vd_par = vd.parameters(stepper.par, self.mask, self.phi, self.contrast)
            self._flagged()
            if stepper.state.step == 0:
                u = (0.0, stepper.drive.initial_velocity(), 0.0)
                vd.set_equilibrium(stepper.state.f, self.phi, self.contrast, u,
                                   carried=not stepper.drive.momentum_start)
        if stepper.state.step == 0:
            self.sample(0)

    def before_step(self, state, n: int) -> None:
        x = self.x
        shear, bend, vol = self.terms
        self.energies = membrane.membrane_forces(x, self.triangles, shear, bend, vol,
                                                 self.forces)
        if self._box is not None:
            clear_box(self.field, *self._box)
        box = box_of(x, STENCIL)
        ibm.spread(self.forces, x, self.field)
        if self.g != 0.0 and self.phi is not None and self.phi_sum > 0.0:
            volume = float(icosphere.enclosed_volume(x, self.triangles))
            weight = -self.contrast * self.g * volume / self.phi_sum
            add_weighted(self.field, self.phi, *box, 1, weight)
            if isinstance(self.stepper.drive, BalancedDrive):
                nx, ny, nz = self.shape
                self.stepper.drive.extra = self.contrast * self.g * volume / (nx * ny * nz)
        self._box = box

    def after_step(self, state, n: int) -> None:
        self._step = n
        if self.vd_par is not None:
            vd.collide_flagged(state.planes[(n - 1) % 2], state.current, state.layout.pitch,
                               state.shape, self._nodes, self._n_flagged, self.vd_par,
                               self.stepper.force(n), self.field.reshape(-1),
                               (state.rho.reshape(-1), state.u.reshape(-1)))
        ibm.interpolate(state.u, self.x, self.velocity)
        self.x += self.velocity
        self._update_interior()
        if n % self.every == 0:
            self.sample(n)

    def check(self, state, n: int) -> None:
        t = self.lu.to_model(float(n), TIME)
        if not np.all(np.isfinite(self.x)):
            raise UnstableRun("membrane", t, f"non-finite node positions after step {n}")
        lo_ratio, hi_ratio = membrane.area_ratio_range(self.x, self.triangles, self.ref_area)
        min_r, max_r, max_dv = self.limits
        if not (lo_ratio >= min_r and hi_ratio <= max_r):
            raise UnstableRun("membrane", t, f"triangle area ratio A/A0 in [{lo_ratio:.4g}, "
                              f"{hi_ratio:.4g}] outside [numerics.min_area_ratio = {min_r:g}, "
                              f"numerics.max_area_ratio = {max_r:g}] after step {n} (a "
                              "negative ratio is a triangle turned inside out)")
        dv = float(icosphere.enclosed_volume(self.x, self.triangles)) / self.volume0 - 1.0
        if not abs(dv) <= max_dv:
            raise UnstableRun("volume", t, f"capsule volume drift |V/V0 - 1| = {abs(dv):.4g} "
                              f"> numerics.max_volume_drift = {max_dv:g} after step {n}")
        self.check_clearance(t, n)

    def check_clearance(self, t: float, n: int) -> None:
        """The kernel's stencil must not reach a wall's solid layer (x, z in [2, n - 1])."""
        if not self.walls:
            return
        nx, _, nz = self.shape
        for axis, size, name in ((0, nx, "x"), (2, nz, "z")):
            lo, hi = float(self.x[:, axis].min()), float(self.x[:, axis].max())
            if lo < STENCIL or hi > size - 1 - STENCIL:
                gap = min(lo - 0.5, size - 1.5 - hi)
                raise UnstableRun("wall_contact", t, f"a membrane node is {gap:.3g} cells "
                                  f"from the {name} wall after step {n}: the immersed "
                                  "boundary's four-point stencil reaches the wall (needs "
                                  ">= 1.5 cells)")

    # -- interior ------------------------------------------------------------------------

    def _update_interior(self) -> None:
        """The inside fractions phi of the nodes (the paper: 1 at the nodes inside, 0
        outside; or the cells' inside fractions) and the interior flags around them."""
        if self.phi is None:
            return
        box = box_of(self.x, 1 + self.smoothing)
        if self._mask_box is not None:
            clear_box3(self.phi, *self._mask_box)
        try:
            if self.fraction_rays:
                volume_fractions(self.x, self.triangles, self.phi, self.fraction_rays,
                                 work=self._rays)
            else:
                mark_nodes(self.x, self.triangles, self.phi, 1.0)
        except ValueError as err:
            raise UnstableRun("membrane", self.lu.to_model(float(self._step), TIME),
                              f"interior tracking failed after step {self._step}: {err}") from None
        if self.smoothing:
            inner = box_of(self.x, self.smoothing)
            shape = (2, inner[1] - inner[0], inner[3] - inner[2], inner[5] - inner[4])
            if self._work is None or any(a < b for a, b in zip(self._work.shape, shape)):
                self._work = np.empty((2,) + tuple(n + 4 for n in shape[1:]))
            vd.smooth(self.phi, *inner, self.smoothing, self._work)
        union = box if self._mask_box is None else tuple(
            min(a, b) if k % 2 == 0 else max(a, b)
            for k, (a, b) in enumerate(zip(box, self._mask_box)))
        vd.mark_halo(self.mask, self.phi, *union)
        self._mask_box = box
        self.phi_sum = sum_box(self.phi, *box)
        if self.vd_par is not None:
            self._flagged()

    def _flagged(self) -> None:
        """The flat indices of the nodes the variable-density collision redoes."""
        box = self._mask_box
        size = (box[1] - box[0]) * (box[3] - box[2]) * (box[5] - box[4])
        if self._nodes is None or self._nodes.size < size:
            self._nodes = np.empty(2 * size, dtype=np.int64)
        self._n_flagged = vd.flagged_nodes(self.mask, *box, self._nodes)

    # -- observables --------------------------------------------------------------------

    def sample(self, n: int) -> None:
        x, tri = self.x, self.triangles
        vol, centre, _ = co.volume_moments(x, tri)
        semi, dirs = co.equivalent_ellipsoid(x, tri)
        lo_ratio, hi_ratio = membrane.area_ratio_range(x, tri, self.ref_area)
        row = self.record[n // self.every]
        # X^n = X^0 + sum_k u^k, u^k the velocity at time k: X^n is X(t) at t = n + 1/2
        row[0] = self.lu.to_model(n + 0.5 if n > 0 else 0.0, TIME)
        row[1:4] = [self.lu.to_model(float(c), LENGTH) for c in centre]
        row[4] = vol / self.volume0
        row[5] = float(icosphere.surface_area(x, tri)) / self.area0
        row[6] = co.taylor_deformation(semi)
        row[7] = co.inclination(dirs[:, 0], flow=1, gradient=0)
        row[8], row[9] = lo_ratio, hi_ratio
        if self.positions is not None:
            self.positions[n // self.every] = self.lu.to_model(1.0, LENGTH) * x

    def results(self, state):
        rows = self.record[: state.step // self.every + 1]
        scene = self.scene
        num, T = scene.numerics, scene.shaking["period"]
        t = rows[:, 0]
        window = fit_window(T, num["periods"], num["transient_periods"])
        fitted = mean_velocity(t, rows[:, 2], window, T)
        sel = (t >= window[0] - 1e-12 * T) & (t <= window[1] + 1e-12 * T)
        scalars = {"v_n": fitted["v_n"],
                   "volume_drift": float(np.abs(rows[:, 4] - 1.0).max()),
                   "area_drift": float(np.abs(rows[:, 5] - 1.0).max()),
                   "deformation_mean": float(rows[sel, 6].mean()),
                   "deformation_max": float(rows[:, 6].max()),
                   "inclination_mean": float(rows[sel, 7].mean())}
        series = {"time": t.copy(), "x_c": rows[:, 1].copy(), "y_c": rows[:, 2].copy(),
                  "z_c": rows[:, 3].copy(), "deformation": rows[:, 6].copy(),
                  "inclination": rows[:, 7].copy(), "volume_ratio": rows[:, 4].copy(),
                  "area_ratio": rows[:, 5].copy()}
        wanted = set(scene.output["series"])
        if self.positions is not None:
            pos = self.positions[: len(rows)]
            if "positions" in wanted:
                series["positions"] = pos.copy()
            if "zeta_tot" in wanted:
                a = co.node_radius(scene.particle["mesh_subdivisions"]) * scene.particle["radius"]
                eta = scene.fluid["viscosity"]
                series["zeta_tot"] = np.array([co.drag_coefficient(p, a, eta) for p in pos])
        proto = {"observable": "v_n = slope of a least-squares line (+ 4 harmonics of T) "
                               "through the capsule's volume centroid y_c(t) over the fit "
                               "window",
                 "fit_window": list(window), "samples_every_steps": self.every,
                 "v_n_line": fitted["v_n_line"], "v_n_endpoints": fitted["v_n_endpoints"],
                 "mesh_nodes": int(len(self.x)),
                 "radius_cells": float(self.lu.to_lattice(scene.particle["radius"], LENGTH)),
                 "rest_volume_cells": self.volume0,
                 "bending_reference": scene.model["bending_reference"]}
        return scalars, series, proto
