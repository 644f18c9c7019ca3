#!/usr/bin/env python
"""The sign of the symmetric capsule's shaking drift (docs/REPRODUCTION.md, "The sign of the
capsule's shaking drift"): the capsule of campaigns/scenes/capsule.toml at the reduced
resolution of campaigns/paper/fig12_ci.toml (R = 4 cells) for eps = -1 and +1, with a 20x
stiffer membrane, and its rigid twin on the independent bounce-back sphere solver (a sphere
of the same radius, density, box, fluid and shaking; radius 5 cells and tau = 0.7, the
calibrated range of the bounce-back radius), each at U = 0.19 m/s.

    .venv/bin/python docs/capsule_sign_check.py [--only capsule|sphere|ode]

Prints v_n, the shaking part v_n - v_s and the mean Taylor deformation of each run in mm/s
(about 4 minutes per capsule run and 2-3 per sphere run on one core). ``ode``: the same
sphere in a quasi-steady model (Schiller-Naumann drag, added mass, the pressure-gradient
force, weight; no history force, no walls), the comparison the text says does not decide the
sign (a/delta ~ 2, where the history force is as large as the steady drag).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import swimhpc  # noqa: E402
from swimhpc.physics import shaking  # noqa: E402

CAPSULE = ROOT / "campaigns" / "scenes" / "capsule.toml"
REDUCED = {"numerics.dx": 2.5e-6, "numerics.tau": 0.57197, "numerics.box_cells": 46,
           "numerics.periods": 10, "numerics.transient_periods": 4,
           "shaking.amplitude": 0.19}          # SI: the scene file's units (docs/campaigns.md)
STIFF = {"particle.shear_modulus": 1.578e-2, "particle.bending_modulus": 3.02e-13}

#: the rigid twin: capsule.toml's particle, fluid, shaking, gravity and box as one
#: bounce-back sphere (SI, the same unit scales)
SPHERE = {
    "solver": "lbm", "name": "capsule_sphere_twin",
    "units": {"system": "SI", "length": 7.57e-7, "mass": 4.348e-16, "time": 4.54e-8},
    "particle": {"shape": "bead", "bead_radius": 10e-6, "density": 2000.0},
    "fluid": {"density": 1000.0, "viscosity": 1.0e-3},
    "shaking": {"amplitude": 0.19, "asymmetry": -1.0, "period": 90e-6},
    "gravity": {"g": 9.81},
    "effects": {"gravity": True, "walls": True, "body_force": True},
    "numerics": {"radius_cells": 5.0, "tau": 0.7, "box_cells": 58, "periods": 10,
                 "transient_periods": 4},
}


def run(label, scene):
    """(v_n in mm/s, mean Taylor deformation) of one run; the model velocity unit is
    length / time of the scene's [units]."""
    ds = swimhpc.simulate(scene)
    if ds.attrs["status"] != "ok":
        raise SystemExit(f"{label}: {ds.attrs['status']}: {ds.attrs['diagnostic']}")
    d = float(ds["deformation_mean"]) if "deformation_mean" in ds else float("nan")
    return float(ds["v_n"]) * scene.units["length"] / scene.units["time"] * 1e3, d


def quasi_steady_drift(eps: float, U: float = 0.19, periods: int = 60, n: int = 200_000) -> float:
    """Mean velocity (m/s) of the twin sphere (the SI values of SPHERE, U in m/s) from
    (m + m_a) dv/dt = (m_f + m_a) du0/dt - zeta (1 + 0.15 Re^0.687) (v - u0) - (m - m_f) g,
    explicit Euler, slope of y over periods 20..``periods``."""
    a, rp = SPHERE["particle"]["bead_radius"], SPHERE["particle"]["density"]
    rf, eta = SPHERE["fluid"]["density"], SPHERE["fluid"]["viscosity"]
    T, g = SPHERE["shaking"]["period"], SPHERE["gravity"]["g"]
    vol = 4.0 / 3.0 * math.pi * a ** 3
    m, mf, ma, zeta, w = rp * vol, rf * vol, 0.5 * rf * vol, 6.0 * math.pi * eta * a, 2.0 * math.pi / T
    dt, v, y = periods * T / n, 0.0, 0.0
    sx = sy = sxx = sxy = 0.0
    k = 0
    for i in range(n):
        t = i * dt
        slip = v - shaking.velocity(t, U, w, eps)
        re = rf * abs(slip) * 2.0 * a / eta
        v += ((mf + ma) * shaking.acceleration(t, U, w, eps)
              - zeta * (1.0 + 0.15 * re ** 0.687) * slip - (m - mf) * g) / (m + ma) * dt
        y += v * dt
        if t > 20 * T:
            k += 1
            sx += t
            sy += y
            sxx += t * t
            sxy += t * y
    return (k * sxy - sx * sy) / (k * sxx - sx * sx)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument("--only", choices=("capsule", "sphere", "ode"))
    args = ap.parse_args(argv)
    rows = []
    if args.only in (None, "capsule"):
        v_s, _ = run("capsule U = 0", swimhpc.load_scene(CAPSULE, {**REDUCED, "shaking.amplitude": 0.0}))
        for label, over in (("capsule, eps = -1", {"shaking.asymmetry": -1.0}),
                            ("capsule, eps = +1", {"shaking.asymmetry": 1.0}),
                            ("capsule, eps = -1, membrane 20x stiffer",
                             {"shaking.asymmetry": -1.0, **STIFF})):
            v, d = run(label, swimhpc.load_scene(CAPSULE, {**REDUCED, **over}))
            rows.append((label, v, v - v_s, d))
    if args.only in (None, "sphere"):
        v_s, _ = run("sphere U = 0", swimhpc.load_scene(SPHERE, {"shaking.amplitude": 0.0}))
        for eps in (-1.0, 1.0):
            v, d = run(f"sphere, eps = {eps:+g}", swimhpc.load_scene(SPHERE, {"shaking.asymmetry": eps}))
            rows.append((f"rigid bounce-back sphere, eps = {eps:+g}", v, v - v_s, d))
    if args.only in (None, "ode"):
        v_s = quasi_steady_drift(0.0, U=0.0) * 1e3
        for eps in (-1.0, 1.0):
            v = quasi_steady_drift(eps) * 1e3
            rows.append((f"quasi-steady sphere model, eps = {eps:+g}", v, v - v_s, float("nan")))
    print("| run | v_n (mm/s) | v_n - v_s (mm/s) | mean D |")
    print("|---|---|---|---|")
    for label, v, dv, d in rows:
        print(f"| {label} | {v:+.4g} | {dv:+.4g} | {d:.2g} |")


if __name__ == "__main__":
    main()
