"""Names, long names, dimensions and CF attributes of the variables swimhpc writes.

Dimensions are exponents of (mass, length, time). Values are stored in the scene's model
units, which are a nondimensionalisation (section 2.2 of the paper: lengths in s_l, times in
s_t, masses in s_m), so the CF ``units`` of a model-unit quantity is ``"1"`` (valid UDUNITS);
its dimension is stated in ``model_units`` (e.g. ``"model_length model_time-1"``) and, where
the scene's ``[units]`` table gives the SI scales of the model units, ``si_units`` and
``si_scale_factor`` say how to get SI: SI value = stored value * si_scale_factor. No CF
``scale_factor`` is used, so xarray never rescales on open. See docs/campaigns.md, "Units and
CF conventions".
"""

from __future__ import annotations

from typing import Any, Mapping

from swimhpc.scene.schema import ACCELERATION, DRAG, LENGTH, TIME, VELOCITY
from swimhpc.scene.units import MODEL_SYMBOLS, Scales, si_unit
from swimhpc.scene.units import unit_string as _unit_string

NONE = (0, 0, 0)
AREA = (0, 2, 0)
ENERGY = (1, 2, -2)

#: the series' dimension and coordinate (CF reserves a coordinate named "time" for
#: calendar time with "<unit> since <epoch>" units; this is elapsed model time)
TIME_DIM = "t"

VARIABLES: dict[str, tuple[str, tuple[int, int, int]]] = {
    TIME_DIM: ("time since the start of the run", TIME),
    "v_n": ("mean velocity of the centre of mass along y (swimming minus sinking)", VELOCITY),
    "v_s": ("sedimentation velocity (U = 0) along y; negative = sinking", VELOCITY),
    "v_n_shaking": ("part of v_n due to the shaking (v_n - v_s)", VELOCITY),
    "v_n_over_v_s": ("v_n / |v_s|", NONE),
    "y_c": ("y of the centre of mass", LENGTH),
    "x_c": ("x of the capsule's volume centroid (lattice node index x dx: the walls at "
            "0.5 dx and (box_cells + 0.5) dx, the middle (box_cells + 1) dx / 2)", LENGTH),
    "z_c": ("z of the capsule's volume centroid (lattice node index x dx: the walls at "
            "0.5 dx and (box_cells + 0.5) dx, the middle (box_cells + 1) dx / 2)", LENGTH),
    "v": ("particle velocity along y", VELOCITY),
    "zeta_tot": ("drag coefficient of the frozen shape (appendix A)", DRAG),
    "area": ("area of the lower triangle of the tetrahedron", AREA),
    "area_mean": ("A_0 of eq. (tetraground)", AREA),
    "area_amplitude": ("A-bar of eq. (tetraground)", AREA),
    "area_phase": ("Theta of eq. (tetraground)", NONE),
    "kinetic_energy": ("kinetic energy of the beads", ENERGY),
    "positions": ("bead positions", LENGTH),
    "Re": ("Reynolds number rho_f U b / eta", NONE),
    "St": ("Strouhal number b / (T U)", NONE),
    "g": ("gravitational acceleration", ACCELERATION),
    "runtime": ("wall time of the task", NONE),
    "u_mean": ("mass-weighted mean fluid velocity along y", VELOCITY),
    "u_deviation": ("max over samples and fluid nodes of |u - u0(t) e_y| / U", NONE),
    "mass_drift": ("max over samples of |M(t) / M(0) - 1|, M the fluid mass", NONE),
    "deformation": ("Taylor deformation (a1 - a3)/(a1 + a3) of the capsule's equivalent "
                    "ellipsoid", NONE),
    "deformation_mean": ("mean Taylor deformation of the capsule over the fit window", NONE),
    "deformation_max": ("largest Taylor deformation of the capsule over the run", NONE),
    "inclination": ("angle of the capsule's long axis from the flow (y) towards the gradient "
                    "(x) axis, radians", NONE),
    "inclination_mean": ("mean inclination of the capsule's long axis over the fit window, "
                         "radians", NONE),
    "volume_ratio": ("capsule volume over its reference volume V/V_0", NONE),
    "area_ratio": ("capsule surface area over its reference area A/A_0", NONE),
    "volume_drift": ("max over samples of |V/V_0 - 1| of the capsule", NONE),
    "area_drift": ("max over samples of |A/A_0 - 1| of the capsule", NONE),
}


def unit_string(dim: tuple[int, int, int]) -> str:
    """The dimension of a model-unit quantity, e.g. 'model_length model_time-1'."""
    return _unit_string(dim, MODEL_SYMBOLS)


def scales_of(units: Mapping[str, Any] | None) -> Scales | None:
    """The SI scales of a scene's ``[units]`` table, if it gives all three."""
    units = units or {}
    if all(units.get(k) for k in ("length", "mass", "time")):
        return Scales(units["length"], units["mass"], units["time"])
    return None


def cf_attributes(long_name: str, dim: tuple[int, int, int],
                  scales: Scales | None = None) -> dict[str, Any]:
    """CF attributes of a quantity of dimension ``dim`` stored in model units."""
    attrs: dict[str, Any] = {"long_name": long_name, "units": "1"}
    if dim != NONE:
        attrs["model_units"] = unit_string(dim)
        if scales is not None:
            attrs["si_units"] = si_unit(dim)
            attrs["si_scale_factor"] = scales.factor(dim)
    return attrs


def attributes(name: str, scales: Scales | None = None) -> dict[str, Any]:
    """CF attributes of the variable ``name`` (a name not in :data:`VARIABLES` is treated
    as dimensionless)."""
    long_name, dim = VARIABLES.get(name, (name, NONE))
    return cf_attributes(long_name, dim, scales)
