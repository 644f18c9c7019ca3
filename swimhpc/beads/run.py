"""Runner of the bead solver: scene -> kernel arguments -> :class:`~swimhpc.results.Outcome`.

``run(scene, model)`` is what :func:`swimhpc.simulate` calls. :class:`Run` allocates the
declared buffers (:func:`swimhpc.effects.allocate`; every array a run writes is one of them),
fits the history kernels, builds the kernel arguments (:mod:`swimhpc.beads.arguments`) and
integrates, in one piece or in segments that continue bit-identically (``advance``,
``state``/``restore``: the checkpoint of docs/beads.md). :func:`sedimentation` runs the same
scene with U = 0 and returns v_s with its protocol.
"""

from __future__ import annotations

import math
import time as _time

import numpy as np

from swimhpc.beads import arguments as A
from swimhpc.beads import declare, history, kernels, terms
from swimhpc.effects import AssembledModel, allocate, assemble
from swimhpc.geometry import shapes
from swimhpc.observables import (drag_series, fit_area, fit_window, lower_triangle_area,
                                 mean_velocity)
from swimhpc.results import Outcome, UnstableRun
from swimhpc.scene.derived import hydrodynamic_interaction, masses

#: Butcher tableaux (a, b, c) of the explicit integrators
TABLEAUX = {
    "rk2": ([[0.0, 0.0], [1.0, 0.0]], [0.5, 0.5], [0.0, 1.0]),                 # Heun
    "rk3": ([[0, 0, 0], [0.5, 0, 0], [-1.0, 2.0, 0]], [1 / 6, 2 / 3, 1 / 6],
            [0.0, 0.5, 1.0]),                                                  # Kutta
    "rk4": ([[0, 0, 0, 0], [0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 1.0, 0]],
            [1 / 6, 1 / 3, 1 / 3, 1 / 6], [0.0, 0.5, 0.5, 1.0]),
}


def spring_pairs(particle) -> np.ndarray:
    """Bonds: every pair of the tetrahedron, neighbours of the ring, none for one bead."""
    n, shape = particle["n_beads"], particle["shape"]
    if shape == "tetrahedron":
        return np.array([(i, j) for i in range(n) for j in range(i + 1, n)], dtype=np.int64)
    if shape == "ring":
        return np.array([(i, (i + 1) % n) for i in range(n)], dtype=np.int64)
    return np.zeros((0, 2), dtype=np.int64)


def initial_state(scene) -> tuple[np.ndarray, np.ndarray]:
    pos = shapes.positions(scene.particle)
    vel = np.zeros_like(pos)
    if scene.model["initial_velocity"] == "comoving":
        s = scene.shaking
        vel[:, 1] = s["amplitude"] * s["asymmetry"]        # u0(0) = U eps
    return pos, vel


def energy_tolerance(scene, mass, m_f, zeta, g, vel0) -> float:
    """Unforced runs (U = 0): the largest kinetic energy a dissipative system can reach --
    twice that of every bead moving at N times its terminal velocity (hydrodynamic interaction
    speeds a cluster up by less than N), or twice the initial one. Above it the run is
    reported unstable (``energy``). Forced runs: no energy check (inf)."""
    if scene.shaking["amplitude"] != 0.0:
        return math.inf
    mu = 0.5 * m_f if scene.effects["added_mass"] else 0.0
    n = len(mass)
    v_t = n * np.abs(mass - m_f) * g / zeta
    ke_t = float(np.sum(0.5 * (mass + mu) * v_t ** 2))
    ke_0 = float(np.sum(0.5 * (mass + mu) * np.sum(vel0 ** 2, axis=1)))
    return 2.0 * max(ke_t, ke_0) + 1e-12


def fits(scene, t_end: float):
    """Exponential fits of the kernels (exponential scheme) and their errors."""
    num, eff = scene.numerics, scene.effects
    out = {"blam": np.zeros(0), "bcoef": np.zeros(0), "olam": np.zeros(0), "cp": np.zeros((0, 0)),
           "cq": np.zeros((0, 0)),
           "r_ln0": 0.0, "r_dln": 1.0, "errors": {}}
    if num["history"] != "exponential":
        return out
    h, K = num["dt"], num["history_terms"]
    if eff["basset"]:
        out["blam"], out["bcoef"], out["errors"]["basset_fit"] = history.basset_exponentials(
            h, t_end, K)
    if eff["hydrodynamics"] == "dynamic-oseen":
        p = scene.particle
        a, b = p["bead_radius"], p["bond_length"]
        extent = float(np.ptp(shapes.positions(p), axis=0).max()) if p["n_beads"] > 1 else b
        r_min = 0.5 * num["min_gap"] * 2.0 * a
        r_max = 1.5 * num["max_stretch"] * max(b, extent)
        nu = scene.fluid["viscosity"] / scene.fluid["density"]
        (out["olam"], out["r_ln0"], out["r_dln"], out["cp"], out["cq"],
         out["errors"]["oseen_fit"]) = history.oseen_exponentials(h, t_end, K, nu, r_min, r_max)
    return out


def model_of(scene, mass: np.ndarray, vel0: np.ndarray, n_steps: int) -> A.Model:
    """The numbers every run has (the optional terms None when off)."""
    p, f, s, num, eff = scene.particle, scene.fluid, scene.shaking, scene.numerics, scene.effects
    a, eta, rho_f = float(p["bead_radius"]), float(f["viscosity"]), float(f["density"])
    g = float(scene.get("gravity.g") or 0.0)
    m_f = rho_f * 4.0 / 3.0 * math.pi * a ** 3
    zeta = 6.0 * math.pi * eta * a
    b = float(p.get("bond_length") or 2.0 * a)
    springs = None
    if eff["springs"]:
        springs = A.Springs(spring_pairs(p), float(terms.spring_factor(
            scene.model["spring_convention"], p["spring_stiffness"])), b,
            float(num["max_stretch"] * b))
    potentials = A.Potentials(
        gravity=A.Gravity(m_f, g) if eff["gravity"] else None, springs=springs,
        bending=A.Bending(float(p.get("bending_stiffness") or 0.0)) if eff["bending"] else None)
    return A.Model(
        mass=mass, dt=float(num["dt"]), t0=0.0, n_steps=int(n_steps),
        shaking=shaking_of(scene), potentials=potentials,
        fluid_acceleration=m_f if eff["fluid_acceleration"] else None,
        added_mass=0.5 * m_f if eff["added_mass"] else None,
        stokes_drag=zeta if eff["stokes_drag"] else None,
        min_distance=float(num["min_gap"] * 2.0 * a) if len(mass) > 1 else 0.0,
        energy_tolerance=float(energy_tolerance(scene, mass, m_f, zeta, g, vel0)))


def shaking_of(scene) -> A.Shaking:
    s = scene.shaking
    return A.Shaking(float(s["amplitude"]), 2.0 * math.pi / float(s["period"]),
                     float(s["asymmetry"]))


def hydro_of(scene, buf: dict) -> A.Hydro | None:
    kind = scene.effects["hydrodynamics"]
    if kind == "none":
        return None
    p, f, num = scene.particle, scene.fluid, scene.numerics
    eta, a, rho_f = float(f["viscosity"]), float(p["bead_radius"]), float(f["density"])
    zeta = 6.0 * math.pi * eta * a
    return A.Hydro(
        oseen=A.Oseen(eta) if kind == "oseen" else None,
        rpy=A.RPY(eta, a) if kind == "rpy" else None,
        dynamic=(A.NewestInterval(float(num["dt"]), eta / rho_f, rho_f)
                 if kind == "dynamic-oseen" else None),
        mobility=A.Mobility(eta, zeta) if kind in ("oseen", "dynamic-oseen") else None,
        matrix=buf["hydro_matrix"], system=buf["hydro_system"], rhs_copy=buf["rhs_copy"])


#: the graded sums at every Runge-Kutta stage: False or None, no (the default: the Oseen sum
#: extrapolated, the Basset sum at every stage offset once per step); True forces every stage
#: (benchmarks and tests compare the two)
EVERY_STAGE = None


def graded_every_stage(scene) -> bool:
    """Whether the graded sums are evaluated at every Runge-Kutta stage (only when forced by
    EVERY_STAGE; benchmarks and tests compare): by default the dynamic Oseen sum is evaluated
    every ``graded_layout.evaluation_every`` steps and extrapolated quadratically in between,
    and the Basset sum is taken once per step at all the stage offsets at once
    (graded_history.basset_disturbance). Measured (benchmarks/beads_graded.py extrapolation,
    both retarded separations, dt = 1e-3 to 2.5e-4): the Oseen extrapolation moves v_n by at
    most 5e-6 v_s at U/v_s <= 250 (the whole history, and windows of 0.5 to 8 T with their
    tail model) and 8.6e-5 v_s at 500; the Basset stage sums are the every-stage sums up to
    round-off and the far zone's block entry (docs/beads.md, "When the sums are
    evaluated")."""
    return bool(EVERY_STAGE)


def _graded_parts(scene, buf: dict, fit: dict):
    """(GradedBasset or None, GradedOseen or None) of the graded scheme; the far-zone fit
    errors go into fit['errors']."""
    from swimhpc.beads import graded_history as gh
    from swimhpc.beads import graded_layout as gl

    num, eff, f = scene.numerics, scene.effects, scene.fluid
    lay = declare.graded_cover(scene, "oseen")
    dt, T = float(num["dt"]), float(scene.shaking["period"])
    t_end = declare.n_steps(scene) * dt
    basset = oseen = None
    if eff["basset"]:
        lay_b = declare.graded_cover(scene, "basset")
        far, err = gh.far_basset(lay_b, buf, dt, t_end)
        if far is not None:
            fit["errors"]["graded_basset_fit"] = err
        basset = gh.graded_basset(lay_b, buf, far, dt=dt,
                                  stage_c=TABLEAUX[num["integrator"]][2],
                                  every_stage=graded_every_stage(scene))
    if eff["hydrodynamics"] == "dynamic-oseen":
        p, s = scene.particle, scene.shaking
        sep = scene.model["oseen_separation"]
        extent = float(np.ptp(shapes.positions(p), axis=0).max()) if p["n_beads"] > 1 else 0.0
        b = float(p.get("bond_length") or 2.0 * p["bead_radius"])
        # the far zone's table of u = |xi_i(t) - c_j|^2: the particle stretched to its limit,
        # plus the liquid's displacement range in the co-moving frame
        r_max = 1.5 * num["max_stretch"] * max(b, extent)
        if sep == "retarded-comoving":
            r_max += 2.0 * abs(s["amplitude"]) * (1.0 + abs(s["asymmetry"])) * T / (2 * math.pi)
        far, err = gh.far_oseen(lay, buf, dt, t_end, f["viscosity"] / f["density"], r_max)
        if far is not None:
            fit["errors"]["graded_oseen_fit"] = err
        every_stage = graded_every_stage(scene)
        every = 1 if every_stage else gl.evaluation_every(dt, T)
        oseen = gh.graded_oseen(lay, buf, far, current=sep == "current",
                                comoving=shaking_of(scene) if sep == "retarded-comoving"
                                else None, every=every, every_stage=every_stage)
    return basset, oseen


def effects_of(scene, buf: dict, fit: dict, c: np.ndarray) -> A.Effects:
    """The history and hydrodynamic parts of the kernel arguments (None when off)."""
    num, eff, f = scene.numerics, scene.effects, scene.fluid
    dt = float(num["dt"])
    expo = num["history"] == "exponential"
    samples = "samples" if expo else "history"
    graded_basset = graded_oseen = None
    if num["history"] == "graded":
        graded_basset, graded_oseen = _graded_parts(scene, buf, fit)
    basset = None
    if eff["basset"]:
        a, eta, rho_f = (float(scene.particle["bead_radius"]), float(f["viscosity"]),
                         float(f["density"]))
        nu = eta / rho_f
        c_b = 6.0 * math.pi * eta * a * a / math.sqrt(math.pi * nu)
        basset = A.Basset(
            c_b=c_b, implicit=2.0 * c_b * math.sqrt(dt),
            slip_jump=scene.model["basset_initial_slip"] == "include",
            samples=buf[f"basset_{samples}"], initial_slip=buf["initial_slip"],
            slip=buf["slip"], integral=buf["basset_integral"],
            exponential=A.BassetExponential(
                buf["basset_history"], history.stage_weights(fit["blam"], fit["bcoef"], dt, c))
            if expo else None, graded=graded_basset)
    oseen = None
    if eff["hydrodynamics"] == "dynamic-oseen":
        eta, rho_f = float(f["viscosity"]), float(f["density"])
        sep = scene.model["oseen_separation"]
        oseen = A.DynamicOseen(
            nu=eta / rho_f, rho_f=rho_f, samples=buf[f"oseen_{samples}"],
            disturbance=buf["disturbance"],
            retarded=None if sep == "current" or graded_oseen is not None else A.Retarded(
                buf["position_history"],
                shaking_of(scene) if sep == "retarded-comoving" else None),
            exponential=A.OseenExponential(
                buf["oseen_history"],
                history.stage_weights(fit["olam"], np.ones_like(fit["olam"]), dt, c),
                fit["cp"], fit["cq"], float(fit["r_ln0"]), float(fit["r_dln"]),
                buf["oseen_stage_sums"]) if expo else None,
            graded=graded_oseen)
    window = None
    if declare.windowed(scene):
        window = A.Window(int(declare.window_steps(scene)), int(declare.steps_per_period(scene)),
                          buf["tail_mean"])
    return A.Effects(hydro_of(scene, buf), basset, oseen, window)


def state_of(buf: dict) -> A.State:
    return A.State(buf["positions"], buf["velocities"], buf["stages"], buf["stage_positions"],
                   buf["stage_velocities"], buf["accelerations"], buf["fluid_forces"],
                   buf["forces"], buf["rhs"])


def record_of(scene, buf: dict) -> A.Record:
    return A.Record(int(declare.record_every(scene)), buf["record_time"], buf["record_y_c"],
                    buf.get("record_positions"))


class Run:
    """One run of a scene, prepared: its declared buffers, the kernel arguments and the step
    counter ``step`` (the state is that at t = step * dt).

    ``advance(until)`` integrates the steps [step, until) (to the end by default; at the end
    also the checks and sample of the last step). ``state()`` is the checkpoint: every
    non-scratch buffer (views) -- with ``step`` it is all a run carries; ``restore(arrays,
    step)`` puts one back into a new ``Run`` of the same scene, which then continues
    bit-identically to a run that was never interrupted."""

    def __init__(self, scene, model: AssembledModel | None = None):
        self.scene = scene
        self.model = model or assemble(scene)
        num = scene.numerics
        self.n_steps = self.model.steps
        self.mass = masses(scene)["bead_mass"].astype(float)
        pos0, vel0 = initial_state(scene)
        self.fit = fits(scene, self.n_steps * num["dt"])
        self.buffers = allocate(self.model)
        self.buffers["positions"][:] = pos0
        self.buffers["velocities"][:] = vel0
        a, b, c = (np.asarray(x, dtype=float) for x in TABLEAUX[num["integrator"]])
        self.args = (state_of(self.buffers), model_of(scene, self.mass, vel0, self.n_steps),
                     A.Tableau(a, b, c), effects_of(scene, self.buffers, self.fit, c),
                     record_of(scene, self.buffers))
        self.step = 0
        self.kernel_wall_s = 0.0

    def advance(self, until: int | None = None) -> None:
        """Integrate [step, until); raises UnstableRun (``step`` is then the failing step)."""
        until = self.n_steps if until is None else int(until)
        if not self.step <= until <= self.n_steps:
            raise ValueError(f"until = {until} must be in [{self.step}, {self.n_steps}]")
        start = _time.perf_counter()
        code, step, value = kernels.run(*self.args, self.step, until)
        self.kernel_wall_s += _time.perf_counter() - start
        self.step = step
        if code != 0:
            check = kernels.CHECKS[code]
            raise UnstableRun(check, step * self.scene.numerics["dt"],
                              _detail(check, value, self.scene))

    def state(self) -> dict[str, np.ndarray]:
        """The checkpoint's arrays: the non-scratch buffers (views, not copies)."""
        return {b.name: self.buffers[b.name] for b in self.model.buffers if not b.scratch}

    def restore(self, arrays: dict[str, np.ndarray], step: int) -> None:
        """Continue from a checkpoint (``state()`` of a run of the same scene, and its step)."""
        wanted = set(self.state())
        if set(arrays) != wanted:
            raise ValueError(f"checkpoint buffers {sorted(arrays)} != {sorted(wanted)}")
        for name, value in arrays.items():
            if value.shape != self.buffers[name].shape:
                raise ValueError(f"checkpoint buffer {name}: shape {value.shape} != "
                                 f"{self.buffers[name].shape}")
            self.buffers[name][...] = value
        self.step = int(step)

    def samples(self) -> dict:
        buf = self.buffers
        out = {"time": buf["record_time"], "y_c": buf["record_y_c"], "mass": self.mass}
        if "record_positions" in buf:
            out["positions"] = buf["record_positions"]
        return out

    def extras(self) -> dict:
        return {"kernel_wall_s": self.kernel_wall_s, "steps": self.n_steps, **self.fit["errors"]}


#: the solver name in a checkpoint's metadata
SOLVER = "beads"


def integrate(scene, model: AssembledModel | None = None):
    """Run the kernel over the whole run. Returns (samples dict, protocol extras); raises
    UnstableRun. The samples hold ``positions`` when they are recorded
    (:func:`swimhpc.beads.declare.records_positions`).

    In a campaign task (:func:`swimhpc.solvers.checkpoint.current`) the run goes from period
    boundary to period boundary (every ``steps_per_period`` steps) and offers its checkpoint
    (``Run.state()``, the step) at each: saved on a drain (then the task stops) or every
    ``--checkpoint-every`` seconds; a task that has one continues from it, bit-identically
    (docs/campaigns.md "Checkpoints", tests/unit/test_beads_checkpoint.py)."""
    from swimhpc.solvers import checkpoint

    ckpt = checkpoint.current(scene.hash)
    if ckpt is None:
        r = Run(scene, model)
        r.advance()
        return r.samples(), r.extras()
    r = ckpt.resume(SOLVER, lambda: Run(scene, model), declare.n_steps(scene))
    period = declare.steps_per_period(scene)
    for boundary in range((r.step // period + 1) * period, r.n_steps, period):
        r.advance(boundary)
        ckpt.boundary(boundary, r.state, SOLVER, total=r.n_steps)
    r.advance()
    return r.samples(), r.extras()


def _detail(check: str, value: float, scene) -> str:
    a = scene.particle["bead_radius"]
    if check == "overlap":
        return f"bead distance {value:.4g} < min_gap * 2a = {scene.numerics['min_gap'] * 2 * a:.4g}"
    if check == "stretch":
        return (f"spring length {value:.4g} > max_stretch * b = "
                f"{scene.numerics['max_stretch'] * scene.particle['bond_length']:.4g}")
    if check == "mobility":
        return "the steady Oseen grand mobility lost positive definiteness"
    if check == "energy":
        return f"mechanical energy grew by {value:.4g} with no forcing (U = 0)"
    return f"non-finite state (value {value})"


def protocol(scene, extras: dict) -> dict:
    num, T = scene.numerics, scene.shaking["period"]
    t0, t1 = fit_window(T, num["periods"], num["transient_periods"])
    return {"observable": "v_n = slope of a least-squares line (+ 4 harmonics of T) through "
                          "y_c(t) sampled over the fit window",
            "fit_window": [t0, t1], "duration": num["periods"] * T,
            "periods": num["periods"], "transient_periods": num["transient_periods"],
            "samples_per_period": scene.output["samples_per_period"],
            "dt": num["dt"], "integrator": num["integrator"], "history": num["history"],
            "history_window": num["history_window"], "history_terms": num["history_terms"],
            "initial_velocity": scene.model["initial_velocity"],
            "basset_initial_slip": scene.model["basset_initial_slip"],
            "oseen_separation": scene.model["oseen_separation"],
            "spring_convention": scene.model["spring_convention"],
            **{k: float(v) for k, v in extras.items()}}


def run(scene, model: AssembledModel) -> Outcome:
    """Simulate one scene: v_n (and the deformation fit for the tetrahedron), y_c(t) and the
    series asked for in ``output.series``."""
    samples, extras = integrate(scene, model)
    t, y = samples["time"], samples["y_c"]
    proto = protocol(scene, extras)
    fitted = mean_velocity(t, y, tuple(proto["fit_window"]), scene.shaking["period"])
    scalars = {"v_n": fitted["v_n"]}
    proto["v_n_line"] = fitted["v_n_line"]
    proto["v_n_endpoints"] = fitted["v_n_endpoints"]
    series = {"time": t, "y_c": y}
    wanted = set(scene.output["series"])
    pos = samples.get("positions")         # recorded when needed (declare.records_positions)
    if scene.particle["shape"] == "tetrahedron":
        area = lower_triangle_area(pos)
        scalars.update(fit_area(t, area, scene.shaking["period"], tuple(proto["fit_window"])))
        if "area" in wanted:
            series["area"] = area
    if "positions" in wanted:
        series["positions"] = pos
    if "kinetic_energy" in wanted or "v" in wanted:
        dt_s = np.gradient(t)
        vy = np.gradient(y) / np.where(dt_s > 0, dt_s, 1.0)
        if "v" in wanted:
            series["v"] = vy
        if "kinetic_energy" in wanted:
            vel = np.gradient(pos, t, axis=0)
            series["kinetic_energy"] = 0.5 * np.einsum("i,tij->t", samples["mass"], vel ** 2)
    if "zeta_tot" in wanted:
        p = scene.particle
        series["zeta_tot"] = drag_series(pos, p["bead_radius"], scene.fluid["viscosity"],
                                         hydrodynamic_interaction(scene))
    return Outcome(scalars=scalars, series=series, protocol=proto)


def sedimentation(scene) -> tuple[float, dict]:
    """v_s: v_n of the same scene with U = 0 (pure sedimentation), with its protocol."""
    still = scene.replace({"shaking.amplitude": 0.0})
    outcome = run(still, assemble(still))
    return outcome.scalars["v_n"], outcome.protocol
