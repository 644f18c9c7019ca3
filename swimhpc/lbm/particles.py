"""The coupling of moving spheres to the lattice Boltzmann fluid (shapes ``bead`` and
``tetrahedron``; section 2.3 and appendix B of the paper).

Step n of the loop (:mod:`swimhpc.lbm.stepper`; lattice units):

* ``before_step(n)``: the balance force density of the weight (``model.weight_balance``)
  is set for the fused step; the boundary pre-pass (:func:`swimhpc.lbm.boundary.
  bounce_back`) writes the bounced-back populations of every sphere link with the wall
  velocity u_b = V + Omega x (r_b - R) of the streaming from n - 1 to n and sums the momentum
  exchanged: the hydrodynamic force F_h of the step; the torque follows from the per-link
  sums (:func:`swimhpc.lbm.moving.link_torques`).
* ``after_step(n)``: Newton-Euler (:func:`swimhpc.lbm.rigid.advance`) with F_h, the springs,
  the weight minus buoyancy, the drive F_n per unit volume times the sphere volume (the
  pressure gradient that shakes the liquid acts on the sphere as on the fluid it displaces)
  and the weight balance likewise; then the nodes the spheres covered are destroyed and
  those they uncovered created (:mod:`swimhpc.lbm.moving`), the mass difference is spread
  over the fluid, the links of the new positions are built, and every ``decimation`` steps the
  particle is sampled.

The sphere velocity stored after step n is the one of the streaming from n to n + 1 (time
n + 1/2), like the walls' u0(n + 1/2): a neutrally buoyant sphere in the uniform oscillation
moves exactly with the fluid. All state lives in declared buffers (``sphere_*``), so a run
stopped at a period boundary continues bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

from swimhpc.beads import terms
from swimhpc.geometry import shapes
from swimhpc.lbm import lubrication  # noqa: F401  (compiled with rigid)
from swimhpc.lbm import moving, radius, rigid, sphere_spec, spheres, units
from swimhpc.lbm.boundary import bounce_back
from swimhpc.lbm.forcing import BalancedDrive
from swimhpc.lbm.lattice import C, OPP, W
from swimhpc.lbm.stepper import Coupling
from swimhpc.lbm.walls import LinkList
from swimhpc.physics import shaking
from swimhpc.observables import (decimation, drag_series, fit_area, fit_window,
                                 lower_triangle_area, mean_velocity)
from swimhpc.results import UnstableRun
from swimhpc.scene.schema import LENGTH, STIFFNESS, TIME, VELOCITY


def spring_pairs(scene) -> np.ndarray:
    """Every pair of the tetrahedron's spheres (the bead solver's bonds); none for one sphere."""
    n = sphere_spec.n_spheres(scene)
    if not scene.effects["springs"]:
        return np.zeros((0, 2), dtype=np.int64)
    return np.array([(i, j) for i in range(n) for j in range(i + 1, n)], dtype=np.int64)


class SphereCoupling(Coupling):
    """Moving bounce-back spheres with Newton-Euler dynamics (see the module docstring)."""

    name = "spheres"

    def __init__(self, scene, model, state, drive):
        self.scene, self.drive, self.state = scene, drive, state
        lu = units.lattice_units(scene)
        self.lu = lu
        num, eff, p = scene.numerics, scene.effects, scene.particle
        n = sphere_spec.n_spheres(scene)
        a_h = sphere_spec.radius_cells(scene, lu.dx)
        self.a_h = a_h
        self.a0 = radius.input_radius(scene, a_h)
        vol = 4.0 / 3.0 * math.pi * a_h ** 3
        rho_f = scene.fluid["density"]
        mass = shapes.bead_densities(p) / rho_f * vol
        self.volume = vol
        self.bodies = rigid.Bodies(mass, 0.4 * mass * a_h * a_h, np.full(n, a_h), vol,
                                   spring_pairs(scene))
        spring_c = 0.0
        if eff["springs"]:
            spring_c = terms.spring_factor(scene.model["spring_convention"],
                                           p["spring_stiffness"])
            sphere_spec.check_springs(scene, spring_c, lu.dt)
            spring_c = lu.to_lattice(spring_c, STIFFNESS)
        walls = bool(eff["walls"])
        x_lo, x_hi, z_lo, z_hi = sphere_spec.wall_planes(state.shape)
        self.par = rigid.Params(
            g=units.gravity(scene), spring_c=spring_c,
            bond=lu.to_lattice(p.get("bond_length") or 0.0, LENGTH),
            eta=units.lattice_viscosity(num["tau"]),
            lub_cutoff=num["lubrication_cutoff"] if eff["lubrication"] else 0.0,
            min_gap=num["min_gap_cells"], walls=walls, x_lo=x_lo, x_hi=x_hi, z_lo=z_lo,
            z_hi=z_hi)
        self.balance_on = bool(eff["gravity"]) and scene.model["weight_balance"] == "pressure"
        self.weight = float(np.sum(mass - vol)) * self.par.g
        self.grid = spheres.Grid(*state.shape, True, True, True)
        b = state.buffers
        self.st = rigid.State(b["sphere_position"], b["sphere_velocity"],
                              b["sphere_orientation"], b["sphere_omega"])
        self.force, self.torque = b["sphere_force"], b["sphere_torque"]
        lk, geo = b["sphere_links"], b["sphere_link_geometry"]
        self.links = spheres.Links(lk[0], lk[1], lk[2], lk[3], geo[0], geo[1])
        self.exchange = b["sphere_link_exchange"]
        self.counts = b["sphere_counts"]
        self.moved = b["sphere_moved"]
        self.record = b["sphere_record"]
        self.work = rigid.Work(self.force, self.torque, np.zeros((n, 3)), np.zeros((n, 3)),
                               np.zeros((n, 3)), np.zeros((n, 3)))
        self.body = np.zeros((4, 3))
        self.account = np.zeros(n)
        self.rho_new = np.zeros(self.moved.shape[1])
        self.every = decimation(int(round(units.steps_per_period(scene))),
                                scene.output["samples_per_period"])
        self.solid = state.solid
        self.pitch = state.layout.pitch
        self.balance = 0.0
        self.contact_mass = 0.0
        self.stepper = None
        if state.step == 0:
            self._initial()

    # -- set-up ------------------------------------------------------------------------
    def _initial(self) -> None:
        st = self.st
        st.position[...] = sphere_spec.centres(self.scene, self.lu.dx, self.state.shape)
        st.velocity[...] = 0.0
        st.velocity[:, 1] = [self.drive.particle_velocity(r)
                             for r in self.bodies.mass / self.volume]
        st.orientation[...] = 0.0
        st.orientation[:, 0] = 1.0
        st.omega[...] = 0.0
        f = self.state.f
        for i in range(len(st.position)):
            spheres.mark(self.grid, st.position[i], self.a0, self.solid, 1)
        # the covered nodes hold no fluid: their populations are never read
        inside = self.solid != 0
        for q in range(f.shape[0]):
            f[q][inside] = 0.0
        self.counts[1] = int(np.count_nonzero(self.solid == 0))
        self._build_links()

    def _build_links(self) -> None:
        n = 0
        for i in range(len(self.st.position)):
            n = spheres.boundary_links(self.grid, C, self.solid, i, self.st.position[i],
                                       self.a0, self.st.omega[i], self.links, n)
        self.counts[0] = n

    def start(self, stepper) -> None:
        self.stepper = stepper
        if self.balance_on:
            self.balanced = BalancedDrive(stepper.drive)
            stepper.drive = self.balanced
        if self.state.step == 0:
            self.sample(0)

    # -- the hooks ---------------------------------------------------------------------
    def _linklist(self) -> LinkList:
        n = int(self.counts[0])
        lk = self.links
        return LinkList(lk.fluid[:n], lk.solid[:n], lk.q[:n], lk.body[:n])

    def before_step(self, state, n: int) -> None:
        if self.balance_on:
            # b (N_fluid + sum V_p) = total weight minus buoyancy: no net momentum from gravity
            self.balance = self.weight / (float(self.counts[1]) + len(self.st.position)
                                          * self.volume)
            self.balanced.extra = self.balance
        count = int(self.counts[0])
        self.force[...] = 0.0
        bounce_back(state.current, self.pitch, self._linklist(), self.st.velocity,
                    self.links.rot[:count], 1.0, self.exchange[:count], self.force)
        moving.link_torques(C, self.links, count, self.exchange, self.torque)
        self.contact_mass = 0.0
        if self._near_contact():
            for i in range(len(self.st.position)):
                _, m = spheres.contacts(self.grid, C, W, self.solid, self.st.position[i],
                                        self.a0, self.st.velocity[i], self.st.omega[i],
                                        self.force[i], self.torque[i])
                self.contact_mass += m

    def _near_contact(self) -> bool:
        """Whether two bodies' nodes may touch: a geometric gap (input radius) below the
        longest link, sqrt(2)."""
        h = rigid.gaps(self.st, self.bodies, self.par)
        return h + 2.0 * (self.a_h - self.a0) < math.sqrt(2.0) + 1e-9

    def after_step(self, state, n: int) -> None:
        st, work = self.st, self.work
        old = st.position.copy()
        work.impulse[...] = 0.0
        work.angular[...] = 0.0
        self.account[...] = 0.0
        code = rigid.advance(st, self.bodies, self.par, self.drive.force(n) + self.balance,
                             work)
        if code != 0:
            self._unstable(rigid.CHECKS[code], n)
        planes = state.current
        cov, unc = self.moved[0], self.moved[1]
        for i in range(len(st.position)):
            nc, nu = spheres.moved_nodes(self.grid, old[i], st.position[i], self.a0, cov, unc)
            if nc == 0 and nu == 0:
                continue
            body = self.body
            body[0], body[1] = st.velocity[i], st.omega[i]
            body[2:] = 0.0
            destroyed = moving.destroy(self.grid, C, planes, self.pitch, self.solid, cov, nc,
                                       st.position[i], body[2], body[3])
            created = moving.create(self.grid, C, W, planes, self.pitch, self.solid, unc,
                                    nu, st.position[i], body, self.rho_new)
            st.velocity[i] += body[2] / self.bodies.mass[i]
            st.omega[i] += body[3] / self.bodies.inertia[i]
            self.counts[1] += nu - nc
            self.account[i] = destroyed - created
        self._build_links()
        amount = float(self.account.sum()) + self.contact_mass
        if amount != 0.0:
            moving.spread_mass(planes, state.layout.cells, amount, int(self.counts[1]))
        if n % self.every == 0:
            self.sample(n)

    def _unstable(self, check: str, n: int) -> None:
        t = self.lu.to_model(float(n), TIME)
        if check == "overlap":
            h = rigid.gaps(self.st, self.bodies, self.par)
            raise UnstableRun("overlap", t, f"gap {h:.4g} cells between two spheres or a "
                              f"sphere and a wall < numerics.min_gap_cells = "
                              f"{self.par.min_gap:g} after step {n}")
        raise UnstableRun("nan", t, f"non-finite sphere state after step {n}")

    def sample(self, n: int) -> None:
        m = self.bodies.mass
        row = self.record[n // self.every]
        row[0] = self.lu.to_model(float(n), TIME)
        row[1] = self.lu.to_model(float(m @ self.st.position[:, 1] / m.sum()), LENGTH)
        row[2] = self.lu.to_model(float(m @ self.st.velocity[:, 1] / m.sum()), VELOCITY)
        row[3:] = self.lu.to_model(1.0, LENGTH) * self.st.position.ravel()

    # -- results -----------------------------------------------------------------------
    def results(self, state):
        scene, lu = self.scene, self.lu
        rows = self.record[: state.step // self.every + 1]
        t, y, v = rows[:, 0].copy(), rows[:, 1].copy(), rows[:, 2].copy()
        pos = rows[:, 3:].reshape(len(rows), -1, 3)
        num, sh = scene.numerics, scene.shaking
        window = fit_window(sh["period"], num["periods"], num["transient_periods"])
        fitted = mean_velocity(t, y, window, sh["period"])
        scalars = {"v_n": fitted["v_n"]}
        series = {"time": t, "y_c": y}
        wanted = set(scene.output["series"])
        p = scene.particle
        if p["shape"] == "tetrahedron":
            area = lower_triangle_area(pos)
            scalars.update(fit_area(t, area, sh["period"], window))
            if "area" in wanted:
                series["area"] = area
        if "positions" in wanted:
            series["positions"] = pos
        if "zeta_tot" in wanted:
            series["zeta_tot"] = drag_series(pos, p["bead_radius"], scene.fluid["viscosity"],
                                             "oseen")
        # the particle Reynolds number of the slip: max |v_c - u0| 2a / nu over the window
        sel = (t >= window[0] - 1e-12)
        w = 2.0 * math.pi / sh["period"]
        u0 = np.array([shaking.velocity(ti + 0.5 * lu.dt, sh["amplitude"], w, sh["asymmetry"])
                       for ti in t])
        nu = scene.fluid["viscosity"] / scene.fluid["density"]
        slip = float(np.abs(v[sel] - u0[sel]).max()) if sel.any() else math.nan
        proto = {"observable": "v_n = slope of a least-squares line (+ 4 harmonics of T) "
                               "through y_c(t) sampled over the fit window",
                 "fit_window": list(window), "duration": num["periods"] * sh["period"],
                 "periods": num["periods"], "transient_periods": num["transient_periods"],
                 "samples_per_period": scene.output["samples_per_period"],
                 "v_n_line": fitted["v_n_line"], "v_n_endpoints": fitted["v_n_endpoints"],
                 "sphere_radius_cells": self.a_h,
                 "sphere_input_radius_cells": self.a0,
                 "sphere_radius_offset_cells": self.a_h - self.a0,
                 "radius_calibration": num["radius_calibration"],
                 "spring_convention": scene.model["spring_convention"],
                 "weight_balance": scene.model["weight_balance"],
                 "slip_max": slip, "Re_slip": slip * 2.0 * p["bead_radius"] / nu,
                 "zeta_tot_series": "frozen-shape steady Oseen mobility of the sampled "
                                    "centres (appendix A), as the bead solver"}
        return scalars, series, proto
