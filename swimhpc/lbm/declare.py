"""Declaration of the D3Q19 lattice Boltzmann solver (section 2.3): scene keys, effects,
buffers, checks (no numba here: ``describe`` and ``plan`` import it).

Its numerics use a lattice resolution instead of a bead time step: the lattice spacing
``dx`` and the relaxation time ``tau`` fix the time step, dt = (tau - 1/2) dx^2 / (3 nu)
(:mod:`swimhpc.lbm.units`). The fluid runs for ``particle.shape = "none"``; the particle
couplings register in :mod:`swimhpc.lbm.run`.
"""

from __future__ import annotations

import math

from swimhpc.effects import Buffer, Effect, SolverSpec
from swimhpc.errors import SceneError
from swimhpc.lbm import capsule_declare as cap
from swimhpc.lbm import layout as lay
from swimhpc.lbm import sphere_spec, units
from swimhpc.lbm.walls import grid_shape, wall_link_count
from swimhpc.scene.fields import REQUIRED, Field
from swimhpc.scene.registry import register
from swimhpc.scene.schema import LENGTH

Q = 19

#: measured costs (benchmarks/lbm_speed.py, 128^3, float64, 1 thread; see
#: benchmarks/RESULTS.md): work units (campaign/cost.py: 1e-7 s) of one cell update of the
#: bare fluid step, and the extra of the body force per cell and of one wall link
CELL_UNITS = 0.3
BODY_FORCE_UNITS = 0.01
WALL_LINK_UNITS = 0.05
#: one sphere link per step (bounce-back, exchange, torques, Newton-Euler, covering/uncovering,
#: link rebuild): benchmarks/lbm_spheres.py coupling measured both sphere hooks at 9.2 % of
#: the fluid step of the 66 x 64 x 66 grid with 4396 links (benchmarks/RESULTS.md), i.e.
#: 0.092 CELL_UNITS 278784 / 4396 = 1.75 units per link
SPHERE_LINK_UNITS = 1.75

#: shapes whose particle is a solid (bounce-back) body: they need the solid mask
SOLID_SHAPES = sphere_spec.SPHERE_SHAPES
#: effects that spread a force density into the fluid: they need ``force_field``
FORCE_FIELD_EFFECTS: tuple[str, ...] = ()
#: effects that read the fluid's density and velocity: the fused step writes ``rho`` and
#: ``velocity`` when one of them is on
MACRO_EFFECTS: tuple[str, ...] = ()


def precision(scene) -> str:
    return scene.numerics["precision"]


def shape(scene) -> tuple[int, int, int]:
    return grid_shape(scene.numerics["box_cells"], bool(scene.effects["walls"]))


def _cells(scene) -> int:
    nx, ny, nz = shape(scene)
    return nx * ny * nz


def _steps(scene) -> int:
    return units.period_boundary(scene, scene.numerics["periods"])


def _density_cost(scene, value) -> float:
    return cap.DENSITY_CELL_UNITS * _cells(scene)


def _wall_buffers(scene, value):
    links = wall_link_count(shape(scene))
    return (Buffer("wall_links", (4, links), "int64",
                   "boundary links of the walls: fluid node, solid node, q, wall"),
            Buffer("wall_force", (4, 3), "float64",
                   "momentum given to each wall in the last step"))


def _wall_cost(scene, value) -> float:
    return WALL_LINK_UNITS * wall_link_count(shape(scene))


def _body_force_cost(scene, value) -> float:
    return BODY_FORCE_UNITS * _cells(scene)


EFFECTS = (
    Effect("body_force", "the drive rho_f du0/dt on every node (Guo forcing)", "sec. 2.3",
           "no body force: the liquid moves only through the walls",
           cost=_body_force_cost),
    Effect("gravity", "weight of the particle minus buoyancy", "sec. 2.3", "no weight",
           needs=("gravity.g",)),
    Effect("walls", "bounce-back walls in x and z moving with u0(t)", "sec. 2.3",
           "periodic in x and z", buffers=_wall_buffers, cost=_wall_cost),
    Effect("shear_flow", "walls sliding in opposite directions: simple shear u_y = gamma_dot "
           "(x - x_c) (the capsule validation of issue 11)", "issue 11",
           "walls move with u0(t) only", needs=("shear.rate",)),
    Effect("springs", "bead springs of the tetrahedron (moving-sphere beads)", "eq. (m)",
           "no springs", needs=("particle.spring_stiffness", "particle.bond_length")),
    Effect("lubrication", "lubrication correction for close spheres (Ladd 2001)", "sec. 2.3",
           "none"),
    Effect("membrane", "neo-Hookean membrane of the capsule", "sec. 2.1, V_NH", "no membrane",
           needs=("particle.shear_modulus",), buffers=cap.membrane_buffers,
           cost=cap.membrane_cost),
    Effect("bending", "membrane bending V_b", "eq. (cap_Vb)", "no bending",
           needs=("particle.bending_modulus",), buffers=cap.bending_buffers,
           cost=cap.bending_cost, parameters=("model.bending_reference",)),
    Effect("volume_penalty", "volume penalty V_v", "eq. (cap_V_Vol)", "no penalty",
           needs=("particle.volume_modulus",), cost=cap.volume_cost),
    Effect("density_contrast", "variable-density MRT scheme (Shao 2015): rho_capsule inside "
           "the membrane, rho_f outside", "sec. 2.3", "uniform fluid density (the capsule "
           "has the fluid's inertia)", cost=_density_cost),
)

_RATE = dict(positive=True, maximum=2.0)

SECTIONS = {
    "numerics": (
        Field("dx", float, "lattice spacing (sphere shapes: or numerics.radius_cells)", None,
              LENGTH, positive=True),
        Field("tau", float, "BGK/MRT relaxation time; nu = c_s^2 (tau - 1/2) dx^2/dt",
              REQUIRED),
        Field("box_cells", int, "fluid cells along each edge of the cubic box (walls add one "
              "solid layer on each side in x and z)", 151, minimum=8),
        Field("collision", str, "collision operator", "bgk", choices=("bgk", "mrt")),
        Field("precision", str, "floating-point type of the populations", "float64",
              choices=("float64", "float32")),
        Field("periods", int, "simulated periods", 20, positive=True),
        Field("transient_periods", int, "periods discarded before the v_n fit", 5, minimum=0),
        Field("mrt_s_e", float, "MRT rate of the energy moment e (bulk viscosity; "
              "d'Humieres et al. 2002)", 1.19, **_RATE),
        Field("mrt_s_eps", float, "MRT rate of the energy-square moment epsilon", 1.4,
              **_RATE),
        Field("mrt_s_q", float, "MRT rate of the energy fluxes q_x, q_y, q_z", 1.2, **_RATE),
        Field("mrt_s_pi", float, "MRT rate of the fourth-order moments pi_xx, pi_ww", 1.4,
              **_RATE),
        Field("mrt_s_m", float, "MRT rate of the third-order moments m_x, m_y, m_z", 1.98,
              **_RATE),
        Field("mrt_magic", float, "if given, mrt_s_q and mrt_s_m are set so that "
              "(tau - 1/2)(1/s - 1/2) equals it; 3/16 makes halfway bounce-back walls exact "
              "for a Poiseuille flow", None, positive=True),
        Field("min_tau", float, "stability limit: a tau below this is refused (the step "
              "loses stability as tau -> 1/2)", 0.51, minimum=0.5),
        Field("max_mach", float, "stability limit: a drive with lattice Mach number "
              "max|u0| dt/dx / c_s above this is refused, and a run whose fluid exceeds it "
              "stops as unstable ('mach')", 0.2, positive=True, maximum=1.0),
        Field("max_density_drift", float, "stability limit: a run with max|rho/rho_f - 1| "
              "above this stops as unstable ('density')", 0.05, positive=True),
        Field("check_every", int, "steps between two stability checks (NaN, Mach, density)",
              100, positive=True),
    ) + sphere_spec.NUMERICS + cap.NUMERICS,
    "model": (
        Field("initial_flow", str, "the liquid at step 0: 'shaken', moving with u0 (the exact "
              "uniform oscillation from the first step: fluid and particle at u0(1/2)), or "
              "'rest', fluid and particle at rest while the walls and the body force start at "
              "u0(0): the bulk then carries -u0(0) = -eps U until the walls take it out over "
              "the box's viscous time (a start from rest), or 'momentum', the liquid as "
              "'shaken' and the particle with the liquid's momentum density rho_f u0(1/2) "
              "(velocity rho_f/rho_p u0(1/2)): the periodic state's momentum, so that the "
              "particle's excess mass leaves no mean flow in the box "
              "(swimhpc/lbm/forcing.py)", "shaken",
              choices=("shaken", "rest", "momentum")),
    ) + sphere_spec.MODEL_FIELDS + cap.MODEL,
    "shear": cap.SHEAR,
}


def _check(scene) -> None:
    num, eff = scene.numerics, scene.effects
    sphere_spec.check_lattice_spacing(scene)
    if num["tau"] <= 0.5:
        raise SceneError("numerics.tau", f"must be > 1/2 (got {num['tau']!r}): the lattice "
                         "viscosity nu = c_s^2 (tau - 1/2) must be positive")
    if num["min_tau"] <= 0.5:
        raise SceneError("numerics.min_tau", f"must be > 1/2 (got {num['min_tau']!r})")
    if num["tau"] < num["min_tau"]:
        raise SceneError("numerics.tau", f"{num['tau']!r} is below numerics.min_tau = "
                         f"{num['min_tau']!r}: the lattice Boltzmann step is unstable as "
                         "tau -> 1/2 (raise tau, or refine dx at the same tau)")
    if num["transient_periods"] >= num["periods"]:
        raise SceneError("numerics.transient_periods",
                         f"must be < numerics.periods ({num['periods']})")
    ma = units.mach(scene)
    if not ma <= num["max_mach"]:
        raise SceneError("shaking.amplitude", f"the drive's lattice Mach number max|u0| dt/dx "
                         f"/ c_s = {ma:.4g} exceeds numerics.max_mach = {num['max_mach']:g} "
                         "(lower U, or raise numerics.tau or lower numerics.dx: dt/dx "
                         "shrinks with dx)")
    shape_ = scene.particle["shape"]
    if shape_ == "none" and eff["gravity"]:
        raise SceneError("effects.gravity", "gravity acts on a particle's density contrast; "
                         "particle.shape is 'none'")
    capsule_only = ("membrane", "bending", "volume_penalty")
    for name in capsule_only:
        if eff[name] and shape_ != "capsule":
            raise SceneError(f"effects.{name}", f"is a capsule membrane effect; shape is "
                             f"'{shape_}'")
    if eff["springs"] and shape_ != "tetrahedron":
        raise SceneError("effects.springs", "springs join the spheres of the tetrahedron; "
                         f"shape is '{shape_}'")
    if eff["lubrication"] and shape_ != "tetrahedron":
        raise SceneError("effects.lubrication", "lubrication acts between spheres; shape is "
                         f"'{shape_}'")
    if sphere_spec.has_spheres(scene):
        _check_spheres(scene)
    cap.check(scene)


def _check_spheres(scene) -> None:
    """The sphere limits (:func:`swimhpc.lbm.sphere_spec.check`), with the calibrated radius
    offset of :mod:`swimhpc.lbm.radius` (a tau or radius outside its table is refused)."""
    from swimhpc.lbm import radius

    lu = units.lattice_units(scene)

    def offset(a_h: float) -> float:
        try:
            return a_h - radius.input_radius(scene, a_h)
        except radius.OutOfTable as exc:
            raise SceneError(exc.key, str(exc)) from None

    sphere_spec.check(scene, lu.dx, lu.dt, shape(scene), offset)


def record_length(scene) -> int:
    """Samples of the particle-free run: one at step 0 and one every decimation step."""
    from swimhpc.observables import decimation

    every = decimation(int(round(units.steps_per_period(scene))),
                       scene.output["samples_per_period"])
    return _steps(scene) // every + 1


#: columns of the particle-free run's record: time (model), mean velocity u_y (model),
#: max |u - u0(t)| over the fluid nodes (model), fluid mass (lattice)
RECORD_COLUMNS = ("time", "u_mean", "u_deviation", "mass")


def _base_buffers(scene) -> tuple[Buffer, ...]:
    layout = lay.make_layout(shape(scene), precision(scene))
    n = lay.buffer_length(layout)
    out = [Buffer("populations_a", (n,), precision(scene),
                  "populations, planes of the layout (even steps current)"),
           Buffer("populations_b", (n,), precision(scene),
                  "populations, planes of the layout (odd steps current)")]
    eff = scene.effects
    nxyz = shape(scene)
    if eff["walls"] or scene.particle["shape"] in SOLID_SHAPES:
        out.append(Buffer("solid", nxyz, "uint8", "solid mask: walls and particle nodes"))
    capsule = scene.particle["shape"] == "capsule"
    if capsule or any(eff[name] for name in FORCE_FIELD_EFFECTS):
        out.append(Buffer("force_field", nxyz + (3,), "float64",
                          "force density added to the drive"))
    if capsule or any(eff[name] for name in MACRO_EFFECTS):
        out.append(Buffer("rho", nxyz, "float64", "density of the last step"))
        out.append(Buffer("velocity", nxyz + (3,), "float64", "velocity of the last step"))
    if scene.particle["shape"] == "none":
        out.append(Buffer("fluid_record", (record_length(scene), len(RECORD_COLUMNS)),
                          "float64", "samples of the particle-free run"))
    if capsule:
        out.extend(cap.base_buffers(scene, nxyz, record_length(scene)))
    if sphere_spec.has_spheres(scene):
        out.extend(_sphere_buffers(scene))
    return tuple(out)


def _sphere_buffers(scene) -> tuple[Buffer, ...]:
    from swimhpc.lbm import radius

    a_h = sphere_spec.radius_cells(scene, units.lattice_units(scene).dx)
    return sphere_spec.buffers(scene, radius.input_radius(scene, a_h), record_length(scene))


def _sphere_cost(scene) -> float:
    """The links of the spheres (bounce-back and momentum exchange) per step, and the
    covering/uncovering and Newton-Euler, in wall-link units (benchmarks/lbm_spheres.py)."""
    from swimhpc.lbm import radius

    a_h = sphere_spec.radius_cells(scene, units.lattice_units(scene).dx)
    links = sphere_spec.expected_links(radius.input_radius(scene, a_h))
    return SPHERE_LINK_UNITS * links * sphere_spec.n_spheres(scene)


def _base_cost(scene) -> float:
    cost = CELL_UNITS * _cells(scene)
    if sphere_spec.has_spheres(scene):
        cost += _sphere_cost(scene)
    if scene.particle["shape"] == "capsule":
        cost += cap.cost(scene, _cells(scene))
    return cost


def summary(scene, model) -> dict:
    """The lattice block of ``swimhpc describe`` (see :mod:`swimhpc.lbm.summary`)."""
    from swimhpc.lbm.summary import lattice_summary

    return lattice_summary(scene, model)


LBM = register(SolverSpec(
    name="lbm",
    doc="D3Q19 lattice Boltzmann (BGK/MRT, Guo forcing) with bounce-back walls; moving "
        "spheres (bead, tetrahedron) or an immersed-boundary capsule",
    shapes=("none",) + sphere_spec.SPHERE_SHAPES + ("capsule",),
    effects=EFFECTS,
    sections=SECTIONS,
    series=("u_mean", "area", "positions") + cap.SERIES,
    runner="swimhpc.lbm.run:run",
    check=_check,
    base_buffers=_base_buffers,
    base_cost=_base_cost,
    steps=_steps,
    summary=summary,
    implemented=("none", "capsule") + sphere_spec.SPHERE_SHAPES,
    checkpoint=True,  # swimhpc.lbm.run.run: at period boundaries, bit-identical
    # 2 (2026-12-24): the capsules' variable-density collision in the pair form of the
    # fluid's MRT, collided in groups (swimhpc.lbm.variable_density): the same equations,
    # summed in another order (last bits). Results of an older version are stale
    version="2",
))
