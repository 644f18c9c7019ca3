"""Derived quantities of a scene, with the paper's formulas.

* bead volume V = 4 pi a^3 / 3, masses m_i = rho_i V, displaced masses m_f = rho_f V;
* Stokes drag of a bead zeta_b = 6 pi eta a;
* tau_v = m / zeta_b (eq. def_tau_v; the paper's tau_v ~ 0.07 is closer to (m - m_f)/zeta_b,
  given as ``tau_v_buoyant``); for capsules tau_v = 2 R^2 rho / (9 eta) (eq. def_tau_v_caps);
* tau_k = sqrt(m / k) (eq. def_tau_k), for capsules sqrt(rho V / G) (eq. def_tau_k_caps);
* v_s: the single-bead Stokes velocity and the rigid-body velocity F_g / zeta_tot with
  zeta_tot from the mobility method of appendix A (steady Oseen and RPY); negative = sinking;
* Re = rho_f U b / eta and St = b / (T U) (section 2.2; the capsule uses its radius).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

import numpy as np

from swimhpc.geometry import shapes
from swimhpc.physics.mobility import min_eigenvalue, mobility_matrix, zeta_tot
from swimhpc.scene.schema import BEAD_SHAPES
from swimhpc.scene.spec import Scene


def masses(scene: Scene) -> dict[str, Any]:
    """Per-bead masses and displaced masses (bead shapes) or the capsule's mass.

    The arrays are read-only: one result serves every scene with the same particle and
    fluid density (a campaign worker's tasks differ in the shaking only)."""
    return dict(_masses(scene.particle, scene.fluid["density"]))


@lru_cache(maxsize=64)
def _masses(p, rho_f: float) -> dict[str, Any]:
    if p["shape"] in BEAD_SHAPES:
        volume = 4.0 / 3.0 * math.pi * p["bead_radius"] ** 3
        m = shapes.bead_densities(p) * volume
        m_f = rho_f * volume * np.ones_like(m)
        m.setflags(write=False)
        m_f.setflags(write=False)
        return {"bead_volume": volume, "bead_mass": m, "bead_fluid_mass": m_f,
                "mass": float(m.sum()), "fluid_mass": float(rho_f * volume * len(m))}
    if p["shape"] == "none":
        return {"volume": 0.0, "mass": 0.0, "fluid_mass": 0.0}
    volume = 4.0 / 3.0 * math.pi * p["radius"] ** 3
    return {"volume": volume, "mass": p["density"] * volume, "fluid_mass": rho_f * volume}


def hydrodynamic_interaction(scene: Scene) -> str:
    """The steady mobility that matches the scene's ``hydrodynamics`` effect."""
    h = scene.effects.get("hydrodynamics", "none")
    return {"none": "none", "oseen": "oseen", "dynamic-oseen": "oseen", "rpy": "rpy"}.get(h, "none")


def derived(scene: Scene) -> dict[str, Any]:
    """All derived quantities as a flat dict of floats (model units)."""
    p, f, s = scene.particle, scene.fluid, scene.shaking
    eta, rho_f = f["viscosity"], f["density"]
    out: dict[str, Any] = {"omega": 2.0 * math.pi / s["period"], "nu": eta / rho_f}
    ms = masses(scene)
    out["mass"], out["fluid_mass"] = ms["mass"], ms["fluid_mass"]
    if scene.solver == "two-drag":
        _two_drag(scene, out)
    elif p["shape"] in BEAD_SHAPES:
        _beads(scene, ms, out)
    elif p["shape"] == "none":  # the fluid alone: no particle time scales (see the solver's
        return out              # own summary for its numbers, e.g. the lattice's)
    else:
        _capsule(scene, ms, out)
    length = _length(p)
    U = s["amplitude"]
    out["Re"] = rho_f * U * length / eta
    out["St"] = length / (s["period"] * U) if U > 0 else math.inf
    out["T_over_tau_v"] = s["period"] / out["tau_v"]
    out["T_over_tau_k"] = s["period"] / out["tau_k"] if out.get("tau_k") else None
    return out


def _two_drag(scene: Scene, out: dict[str, Any]) -> None:
    """The analytic model's own drags, tau_v = M/zeta and quasi-static v_s (section 3)."""
    from swimhpc.physics.two_drag import gravity_velocity

    z1, z2 = scene.two_drag["zeta1"], scene.two_drag["zeta2"]
    M, M_f = out["mass"], out["fluid_mass"]
    g = _g(scene)
    out.update(zeta1=z1, zeta2=z2, tau_v=M / max(z1, z2), tau_v_slow=M / min(z1, z2),
               v_s=gravity_velocity(z1, z2, M, M_f, g) if g is not None else None)


def _g(scene: Scene) -> float | None:
    """g where the gravity effect is on (a [gravity] table with the effect off weighs
    nothing: no v_s then)."""
    return scene.get("gravity.g") if scene.effects.get("gravity") else None


def _length(particle) -> float:
    """The length in Re and St: the bond length b (section 2.2), else 2a, else R."""
    if particle["shape"] == "capsule":
        return particle["radius"]
    return particle.get("bond_length") or 2.0 * particle["bead_radius"]


def _beads(scene: Scene, ms: dict[str, Any], out: dict[str, Any]) -> None:
    """Bead-model time scales and the rigid-body sedimentation velocities of appendix A."""
    p, eta, g = scene.particle, scene.fluid["viscosity"], _g(scene)
    a = p["bead_radius"]
    zeta_b = 6.0 * math.pi * eta * a
    m = float(ms["bead_mass"].max())
    m_f = float(ms["bead_fluid_mass"][0])
    out.update(zeta_b=zeta_b, bead_mass=m, bead_fluid_mass=m_f,
               tau_v=m / zeta_b, tau_v_buoyant=(m - m_f) / zeta_b)
    k = p.get("spring_stiffness")
    out["tau_k"] = math.sqrt(m / k) if k else None
    pos = shapes.positions(p)
    weight = (ms["bead_mass"] - ms["bead_fluid_mass"]).sum()
    for inter in ("none", "oseen", "rpy"):
        z = zeta_tot(pos, a, eta, inter)
        out[f"zeta_tot_{inter}"] = z
        out[f"v_s_{inter}"] = -weight * g / z if g is not None else None
        if len(pos) > 1 and inter != "none":
            out[f"mobility_min_eig_{inter}"] = min_eigenvalue(mobility_matrix(pos, a, eta, inter))
    out["v_s_single_bead"] = (-(m - m_f) * g / zeta_b) if g is not None else None
    inter = hydrodynamic_interaction(scene)
    out["zeta_tot"] = out[f"zeta_tot_{inter}"]
    out["v_s"] = out[f"v_s_{inter}"]


def _capsule(scene: Scene, ms: dict[str, Any], out: dict[str, Any]) -> None:
    """Capsule time scales, eqs. (def_tau_v_caps), (def_tau_k_caps), and Stokes settling."""
    p, eta, g = scene.particle, scene.fluid["viscosity"], _g(scene)
    R = p["radius"]
    zeta0 = 6.0 * math.pi * eta * R
    out.update(zeta_0=zeta0, zeta_tot=zeta0, tau_v=2.0 * R**2 * p["density"] / (9.0 * eta),
               tau_k=math.sqrt(ms["mass"] / p["shear_modulus"]))
    out["v_s"] = (-(ms["mass"] - ms["fluid_mass"]) * g / zeta0) if g is not None else None
