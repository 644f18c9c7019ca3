"""Declaration of the Maxey-Riley bead-spring solver (section 2.2, appendix A).

Each effect names the scene keys it needs, the buffers it asks for and its per-step cost;
an effect that is off allocates nothing and computes nothing. The runner is
``swimhpc.beads.run:run``.
"""

from __future__ import annotations

import math

from swimhpc.effects import Buffer, Effect, SolverSpec
from swimhpc.errors import SceneError
from swimhpc.observables import decimation
from swimhpc.scene.fields import REQUIRED, Field
from swimhpc.scene.registry import register
from swimhpc.scene.schema import BEAD_SHAPES, TIME

HISTORY_SCHEMES = ("full", "window", "exponential", "graded")
INTEGRATORS = {"rk4": 4, "rk2": 2, "rk3": 3}


def n_beads(scene) -> int:
    return scene.particle["n_beads"]


def n_steps(scene) -> int:
    return int(math.ceil(scene.numerics["periods"] * scene.shaking["period"]
                         / scene.numerics["dt"] - 1e-9))


def history_on(scene) -> bool:
    return bool(scene.effects["basset"]) or scene.effects["hydrodynamics"] == "dynamic-oseen"


def steps_per_period(scene) -> int:
    return max(1, int(round(scene.shaking["period"] / scene.numerics["dt"])))


def window_steps(scene) -> int:
    """Completed intervals kept exactly by the 'window' scheme."""
    return max(1, int(math.ceil(scene.numerics["history_window"] * scene.shaking["period"]
                                / scene.numerics["dt"])))


def windowed(scene) -> bool:
    """The window scheme, or the graded one with a window shorter than the run: lags beyond
    the window by the tail model (buffer ``tail_mean``)."""
    scheme = scene.numerics["history"]
    return history_on(scene) and (scheme == "window" or (
        scheme == "graded" and window_steps(scene) < n_steps(scene)))


def graded_cover(scene, which: str = "oseen"):
    """The layout of the graded scheme's cover of ``which`` memory, oseen or basset
    (:mod:`swimhpc.beads.graded_layout`)."""
    from swimhpc.beads import graded_layout as gl

    dt, T = scene.numerics["dt"], scene.shaking["period"]
    if which != "oseen":
        return gl.basset_layout_for(dt, T, window_steps(scene), n_steps(scene))
    return gl.layout_for(dt, T, window_steps(scene), n_steps(scene), far_zone_periods(scene))


def far_zone_periods(scene) -> float:
    """Where the graded dynamic Oseen far zone starts, in periods (graded_layout.far_periods):
    in the lab frame (`retarded`) from the liquid's displacement amplitude, otherwise
    graded_layout.FAR_PERIODS (the co-moving frame removes the liquid's oscillation; the
    current separation has no delta)."""
    from swimhpc.beads import graded_layout as gl
    from swimhpc.physics.shaking import displacement_amplitude  # compiled module: not at import

    if scene.model["oseen_separation"] != "retarded":
        return gl.FAR_PERIODS
    s, f = scene.shaking, scene.fluid
    amplitude = displacement_amplitude(s["amplitude"], 2 * math.pi / s["period"],
                                       s["asymmetry"])
    return gl.far_periods(s["period"], amplitude, f["viscosity"] / f["density"])


def history_length(scene, which: str = "oseen") -> int:
    """Length of the ``*_history`` buffers: full, every step of the run; window, the window,
    the period of the tail mean and a margin; exponential, the number of accumulators;
    graded, the raw samples the layout of ``which`` memory (oseen, basset) needs."""
    num = scene.numerics
    if num["history"] == "full":
        return n_steps(scene) + 1
    if num["history"] == "graded":
        return graded_cover(scene, which).samples
    if num["history"] == "window":
        return min(n_steps(scene) + 1, window_steps(scene) + steps_per_period(scene) + 4)
    return num["history_terms"]


def _history_buffers(prefix: str):
    """The signal (slip w for Basset, F^(1) for dynamic Oseen): its samples (full, window) or
    the Markovian accumulators S_k plus the two newest samples (exponential)."""
    def buffers(scene, value):
        n = n_beads(scene)
        scheme = scene.numerics["history"]
        out = [Buffer(f"{prefix}_history", (history_length(scene, prefix), n, 3),
                      doc=f"{prefix} {'accumulators' if scheme == 'exponential' else 'samples'}"
                      f" ({scheme})")]
        if scheme == "exponential":
            out.append(Buffer(f"{prefix}_samples", (2, n, 3), doc="two newest samples"))
        return tuple(out)
    return buffers


def _hydro_buffers(scene, value):
    n = n_beads(scene)
    out = [Buffer("hydro_matrix", (3 * n, 3 * n), doc="coupling M_ij of the implicit solve",
                  scratch=True),
           Buffer("hydro_system", (3 * n, 3 * n), doc="matrix of the linear solve", scratch=True),
           Buffer("rhs_copy", (3 * n,), doc="right-hand side kept for the fallback solve",
                  scratch=True)]
    if value == "dynamic-oseen":
        out.append(Buffer("disturbance", (n, 3), doc="history part of the disturbance flow",
                          scratch=True))
        out += list(_history_buffers("oseen")(scene, value))
        if scene.numerics["history"] == "exponential":
            out.append(Buffer("oseen_stage_sums", (n, 3, scene.numerics["history_terms"]),
                              doc="accumulators at the stage time", scratch=True))
        if scene.numerics["history"] == "graded":
            out += _graded_buffers(scene, "oseen")
        elif scene.model["oseen_separation"] != "current":
            out.append(Buffer("position_history", (history_length(scene), n, 3),
                              doc="past frame positions for the retarded separation"))
    return tuple(out)


def _graded_buffers(scene, which: str) -> list:
    """The arrays of the graded history of ``which`` (oseen, basset): state and scratch."""
    from swimhpc.beads import graded_layout as gl

    specs = getattr(gl, f"{which}_buffers")(graded_cover(scene, which), n_beads(scene),
                                            n_steps(scene))
    return [Buffer(name, shape, dtype, doc=f"graded history ({which})", scratch=scratch)
            for name, shape, dtype, scratch in specs]


def _basset_buffers(scene, value):
    n = n_beads(scene)
    graded = (tuple(_graded_buffers(scene, "basset")) if scene.numerics["history"] == "graded"
              else ())
    return _history_buffers("basset")(scene, value) + graded + (
        Buffer("basset_integral", (n, 3), doc="history integral I_i", scratch=True),
        Buffer("slip", (n, 3), doc="slip w_i of the stage", scratch=True),
        Buffer("initial_slip", (n, 3), doc="slip w_i(0)"))


#: work units of one stored history sample (full and window schemes) of one bead or pair,
#: relative to one unit of the rest: the kernel weights, the retarded positions and the sum
#: cost more than a plain term. Measured (benchmarks/RESULTS.md, "Cost model"): with a weight
#: of 1, measured / predicted was 2.0-3.3 for full and window against 1.06 for exponential.
HISTORY_UNIT = 2.5
#: work units of one quadrature node of the graded scheme per pair (or bead) and stage:
#: measured against HISTORY_UNIT per node, measured / predicted was 0.15 (1 T window, every
#: stage) and 0.23 (the whole history, extrapolated) on the tetrahedron at dt = 1e-3
#: (benchmarks/cost_model.py, 2026-12-24): a node is cheaper than a sample of full/window
GRADED_NODE_UNIT = 0.45


def _history_units(scene, which: str) -> float:
    if scene.numerics["history"] == "graded":
        # the quadrature nodes of one pair's cover (two per fine interval and block), per
        # stage; the dynamic Oseen sum once every `every` steps (it is extrapolated between)
        from swimhpc.beads import graded_layout as gl

        lay = graded_cover(scene, which)
        units = GRADED_NODE_UNIT * 2.0 * (lay.fine + gl.max_pieces(lay, n_steps(scene)))
        if which == "oseen":
            num = scene.numerics
            units /= INTEGRATORS[num["integrator"]] * gl.evaluation_every(
                num["dt"], scene.shaking["period"])
        return units
    weight = 1.0 if scene.numerics["history"] == "exponential" else HISTORY_UNIT
    return weight * history_length(scene, which)


def _hydro_cost(scene, value):
    n = n_beads(scene)
    if value in ("oseen", "rpy"):
        return float(n * n)
    return float(n * n) * _history_units(scene, "oseen")


def _basset_cost(scene, value):
    return float(n_beads(scene)) * _history_units(scene, "basset")


def _pairs_cost(scene, value):
    n = n_beads(scene)
    return float(n * (n - 1) / 2)


EFFECTS = (
    Effect("gravity", "weight and buoyancy -(m_i - m_f) g e_y", "sec. 2.1, F_g,i",
           "no weight", needs=("gravity.g",)),
    Effect("fluid_acceleration", "F^(0) = m_f du_i/dt", "eq. (fd0)", "term dropped"),
    Effect("added_mass", "-(m_f/2) d(v_i - u_i)/dt, on the left-hand side", "eq. (fd1)",
           "term dropped"),
    Effect("stokes_drag", "-zeta_b (v_i - u_i)", "eq. (fd1)", "term dropped"),
    Effect("basset", "Basset history force -6 pi eta a^2 int d(v-u)/dtau / sqrt(pi nu (t-tau))",
           "eq. (fd1)", "no history kept", buffers=_basset_buffers,
           cost=_basset_cost, parameters=("numerics.history",)),
    Effect("hydrodynamics", "flow disturbance of the other beads, from -F_j^(1)",
           "eq. (ui), appendix A", "u_i = u0(t)", choices=("none", "oseen", "rpy",
                                                            "dynamic-oseen"),
           off="none", buffers=_hydro_buffers, cost=_hydro_cost,
           parameters=("model.oseen_separation",)),
    Effect("springs", "Hookean springs V_spring", "eq. (m)", "beads move independently",
           needs=("particle.spring_stiffness", "particle.bond_length"), cost=_pairs_cost,
           parameters=("model.spring_convention",)),
    Effect("bending", "bending potential V_bend of the ring", "eq. (fp_bend)", "no bending",
           needs=("particle.bending_stiffness",)),
)

SECTIONS = {
    "model": (
        Field("spring_convention", str, "how eq. (m) counts pairs: 'as-written' (each pair "
              "twice, force 4k(r-b)), 'pair' (k(r-b)^2 per pair, force 2k(r-b)) or 'hooke' "
              "(k/2 (r-b)^2 per pair, force k(r-b))", "as-written",
              choices=("as-written", "pair", "hooke")),
        Field("oseen_separation", str, "separation in the dynamic Oseen kernel: current "
              "r_i(t)-r_j(t), retarded r_i(t)-r_j(t') in the lab frame, or retarded in the "
              "frame co-moving with the shaken liquid", "current",
              choices=("current", "retarded", "retarded-comoving")),
        Field("initial_velocity", str, "beads start at rest or co-moving with u0(0)", "rest",
              choices=("rest", "comoving")),
        Field("basset_initial_slip", str, "keep or drop the w0/sqrt(t) term of an initial "
              "slip in the Basset force", "include", choices=("include", "exclude")),
    ),
    "numerics": (
        Field("dt", float, "time step", REQUIRED, TIME, positive=True),
        Field("periods", int, "simulated periods", 60, positive=True),
        Field("transient_periods", int, "periods discarded before the v_n fit", 10,
              minimum=0),
        Field("integrator", str, "time integrator", "rk4", choices=tuple(INTEGRATORS)),
        Field("history", str, "history scheme of Basset and dynamic Oseen", "exponential",
              choices=HISTORY_SCHEMES),
        Field("history_window", float, "window length in periods (schemes 'window' and "
              "'graded'; for 'graded' a window >= the run keeps the whole history)", 1.0,
              positive=True),
        Field("history_terms", int, "number of exponentials (scheme 'exponential')", 24,
              positive=True),
        Field("max_stretch", float, "stability check: spring length / b above this is "
              "reported unstable", 3.0, positive=True),
        Field("min_gap", float, "stability check: bead distance / (2a) below this is an "
              "overlap", 1.0, positive=True),
    ),
}


def _check(scene) -> None:
    eff, num, p = scene.effects, scene.numerics, scene.particle
    if eff["bending"] and p["shape"] != "ring":
        raise SceneError("effects.bending", "only the ring has a bending potential (V_bend, "
                         f"eq. fp_bend); shape is '{p['shape']}'")
    if eff["springs"] and p["shape"] == "bead":
        raise SceneError("effects.springs", "a single bead has no springs")
    if eff["basset"] and not eff["stokes_drag"]:
        raise SceneError("effects.basset", "the Basset force is the unsteady part of the "
                         "Stokes drag; it cannot be on with effects.stokes_drag = false")
    if eff["hydrodynamics"] != "none" and not eff["stokes_drag"]:
        raise SceneError("effects.hydrodynamics", "hydrodynamic interaction is built from the "
                         "drag forces F^(1); it needs effects.stokes_drag = true")
    if num["transient_periods"] >= num["periods"]:
        raise SceneError("numerics.transient_periods", f"must be < numerics.periods "
                         f"({num['periods']}) so that whole periods remain for the v_n fit")
    if (num["history"] == "exponential" and eff["hydrodynamics"] == "dynamic-oseen"
            and scene.model["oseen_separation"] != "current"):
        raise SceneError("model.oseen_separation", "the exponential (Markovian) history of "
                         "the dynamic Oseen tensor needs the current separation; use "
                         "numerics.history = 'full' or 'window' for the retarded variants")
    if num["dt"] > 0.5 * scene.shaking["period"]:
        raise SceneError("numerics.dt", "must resolve the shaking: dt <= T/2")


def record_every(scene) -> int:
    """Steps between two samples of the time series (output.samples_per_period)."""
    return decimation(steps_per_period(scene), scene.output["samples_per_period"])


def n_records(scene) -> int:
    return n_steps(scene) // record_every(scene) + 1


#: series computed from the recorded positions (the tetrahedron's area fit needs them too)
POSITION_SERIES = ("positions", "zeta_tot", "kinetic_energy", "area")


def records_positions(scene) -> bool:
    """Positions are recorded for the tetrahedron (its deformation fit A-bar, Theta, A_0) and
    when a series computed from them is asked for; otherwise only time and y_c."""
    return (scene.particle["shape"] == "tetrahedron"
            or any(s in POSITION_SERIES for s in scene.output["series"]))


def _base_buffers(scene):
    n = n_beads(scene)
    stages = INTEGRATORS[scene.numerics["integrator"]]
    k = n_records(scene)
    out = (Buffer("positions", (n, 3)), Buffer("velocities", (n, 3)),
           Buffer("forces", (n, 3), doc="potential forces F^(P)", scratch=True),
           Buffer("stages", (stages, n, 6), doc="RK slopes", scratch=True),
           Buffer("stage_positions", (n, 3), scratch=True),
           Buffer("stage_velocities", (n, 3), scratch=True),
           Buffer("accelerations", (n, 3), scratch=True),
           Buffer("fluid_forces", (n, 3), doc="F^(1) of the stage solve", scratch=True),
           Buffer("rhs", (3 * n,), scratch=True),
           Buffer("record_time", (k,), doc="sample times"),
           Buffer("record_y_c", (k,), doc="centre-of-mass height y_c"))
    if records_positions(scene):
        out += (Buffer("record_positions", (k, n, 3), doc="bead positions"),)
    if windowed(scene):
        out += (Buffer("tail_mean", (3, n, 3), doc="count, summed slip and force of the "
                       "period before the window"),)
    return out


BEADS = register(SolverSpec(
    name="beads",
    doc="Maxey-Riley bead-spring model with (dynamic) Oseen hydrodynamic interaction",
    shapes=BEAD_SHAPES,
    effects=EFFECTS,
    sections=SECTIONS,
    series=("y_c", "zeta_tot", "area", "positions", "kinetic_energy", "v"),
    runner="swimhpc.beads.run:run",
    check=_check,
    base_buffers=_base_buffers,
    steps=n_steps,
    implemented=True,
    checkpoint=True,  # swimhpc.beads.run.integrate: at period boundaries, bit-identical
    # 2 (2026-12-24): the graded history's lab-frame far zone starts where the liquid's
    # displacement allows (v_n moved by up to 20 v_s at large U: docs/REPRODUCTION.md); 3
    # (the same day): its Basset sum taken at stage 0 at every stage offset, and the window's
    # oldest interval no longer dropped when the window first fills (v_n moved by ~4e-4 v_s
    # with a 0.5 T window, < 1e-5 v_s with the whole history: docs/beads.md). Results of an
    # older version are stale
    version="3",
))
