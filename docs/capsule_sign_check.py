#!/usr/bin/env python
"""The sign of the symmetric capsule's shaking drift (docs/REPRODUCTION.md, "The sign of the
capsule's shaking drift"): the capsule of campaigns/scenes/capsule.toml at the reduced
resolution of campaigns/paper/fig12_ci.toml (R = 4 cells) for eps = -1 and +1, with a 20x
stiffer membrane, and its rigid twin on the independent bounce-back sphere solver (a sphere
of the same radius, density, box, fluid and shaking; radius 5 cells and tau = 0.7, the
calibrated range of the bounce-back radius), each at U = 0.19 m/s.

    .venv/bin/python docs/capsule_sign_check.py [--only capsule|sphere|ode]

Prints v_n, the shaking part v_n - v_s and the mean Taylor deformation of each run in mm/s
(about 15 minutes per capsule run and 10 per sphere run on one core, estimated from the
10-period runs of the earlier protocol). ``ode``: the same
sphere in the Maxey-Riley equation with the Schiller-Naumann drag (added mass, the
pressure-gradient force, weight; no walls), without and with the Basset history force, and
the amplitude of its slip: the reduced models the text says do not decide the sign (the slip
displacement is 0.14-0.21 of the radius, so no wake forms for a drag law to describe; about a
minute).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import swimhpc  # noqa: E402
from swimhpc.compiled import njit  # noqa: E402  (the project's kernel cache)

CAPSULE = ROOT / "campaigns" / "scenes" / "capsule.toml"
#: fig12_ci's numerics: 162 nodes, the scene's momentum start, 40 periods, fit over 20-40
#: (docs/REPRODUCTION.md, "The mesh on the lattice and the start"; the table there of
#: 2026-12-23/25 is the earlier protocol: 642 nodes, the shaken start, 10 periods, fit 4-10)
REDUCED = {"numerics.dx": 2.5e-6, "numerics.tau": 0.57197, "numerics.box_cells": 46,
           "particle.mesh_subdivisions": 2,
           "numerics.periods": 40, "numerics.transient_periods": 20,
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
    "numerics": {"radius_cells": 5.0, "tau": 0.7, "box_cells": 58, "periods": 40,
                 "transient_periods": 20},
    "model": {"initial_flow": "momentum"},
}


def run(label, scene):
    """(v_n in mm/s, mean Taylor deformation) of one run; the model velocity unit is
    length / time of the scene's [units]."""
    ds = swimhpc.simulate(scene)
    if ds.attrs["status"] != "ok":
        raise SystemExit(f"{label}: {ds.attrs['status']}: {ds.attrs['diagnostic']}")
    d = float(ds["deformation_mean"]) if "deformation_mean" in ds else float("nan")
    return float(ds["v_n"]) * scene.units["length"] / scene.units["time"] * 1e3, d


@njit
def _reduced_drift(eps, U, history, periods, nper, fit_from, a, rp, rf, eta, T, g):
    """The loop of :func:`reduced_drift`: implicit in the slip w = v - u0 at each step (the
    drag factor of the step before), the Basset integral exact for a piecewise-linear slip
    (the kernel 1/sqrt(t - s) integrated over each interval), O(n^2)."""
    vol = 4.0 / 3.0 * math.pi * a ** 3
    m, mf = rp * vol, rf * vol
    ma, zeta, om = 0.5 * mf, 6.0 * math.pi * eta * a, 2.0 * math.pi / T
    c_b = 6.0 * a * a * math.sqrt(math.pi * rf * eta) if history else 0.0
    dt, n = T / nper, periods * nper
    slip = np.zeros(n + 1)       # v starts at u0(0): no initial slip
    root = np.sqrt(np.arange(n + 2) * dt)
    v, y, w_max = U * eps, 0.0, 0.0
    sx = sy = sxx = sxy = 0.0
    k = 0
    for i in range(n):
        t1 = (i + 1) * dt
        u1 = U * (math.sin(om * t1) + eps * math.cos(2.0 * om * t1))
        du1 = U * om * (math.cos(om * t1) - 2.0 * eps * math.sin(2.0 * om * t1))
        re = rf * abs(slip[i]) * 2.0 * a / eta
        drag = zeta * (1.0 + 0.15 * re ** 0.687)
        h = 0.0
        if history:
            for j in range(i):
                h += (slip[j + 1] - slip[j]) * 2.0 * (root[i + 1 - j] - root[i - j])
            h /= dt
        c_new = c_b * 2.0 / math.sqrt(dt)   # the newest interval, implicit
        w1 = (((m + ma) * (v - u1) / dt + (mf + ma) * du1 - (m - mf) * g - c_b * h
               + c_new * slip[i]) / ((m + ma) / dt + drag + c_new))
        slip[i + 1] = w1
        y += 0.5 * (v + w1 + u1) * dt
        v = w1 + u1
        if t1 > fit_from * T:
            k += 1
            sx += t1
            sy += y
            sxx += t1 * t1
            sxy += t1 * y
            w_max = max(w_max, abs(w1))
    return (k * sxy - sx * sy) / (k * sxx - sx * sx), w_max


def reduced_drift(eps: float, U: float = 0.19, history: bool = False, periods: int = 80,
                  nper: int = 500, fit_from: int = 40) -> tuple[float, float]:
    """(mean velocity, slip amplitude max|v - u0|), m/s, of the twin sphere (the SI values of
    SPHERE, U in m/s) in the Maxey-Riley equation with the Schiller-Naumann drag:
    (m + m_a) dv/dt = (m_f + m_a) du0/dt - zeta (1 + 0.15 Re^0.687) w - (m - m_f) g - F_B,
    w = v - u0, m_a = m_f / 2, and with ``history`` the Basset force
    F_B = 6 a^2 sqrt(pi rho_f eta) int_0^t (dw/ds) / sqrt(t - s) ds. The slope of y over
    periods ``fit_from``..``periods`` (the Basset force's transients decay as t^-1/2: 40..80
    moves the result 4 % from 10..40), ``nper`` steps per period (500 to 2000: 0.3 %)."""
    a, rp = SPHERE["particle"]["bead_radius"], SPHERE["particle"]["density"]
    rf, eta = SPHERE["fluid"]["density"], SPHERE["fluid"]["viscosity"]
    T, g = SPHERE["shaking"]["period"], SPHERE["gravity"]["g"]
    return _reduced_drift(eps, U, history, periods, nper, fit_from, a, rp, rf, eta, T, g)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument("--only", choices=("capsule", "sphere", "ode"))
    args = ap.parse_args(argv)
    rows, notes = [], []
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
        a = SPHERE["particle"]["bead_radius"]
        om = 2.0 * math.pi / SPHERE["shaking"]["period"]
        for history, name in ((False, "quasi-steady"), (True, "quasi-steady + Basset")):
            v_s = reduced_drift(0.0, U=0.0, history=history)[0] * 1e3
            for eps in (-1.0, 1.0):
                v, w = reduced_drift(eps, history=history)
                rows.append((f"{name} sphere model, eps = {eps:+g}", v * 1e3, v * 1e3 - v_s,
                             float("nan")))
                notes.append(f"{name}, eps = {eps:+g}: v_s = {v_s:+.4g} mm/s, slip amplitude "
                             f"{w * 1e3:.3g} mm/s, its displacement amplitude about "
                             f"{w / om / a:.2g} a")
    print("| run | v_n (mm/s) | v_n - v_s (mm/s) | mean D |")
    print("|---|---|---|---|")
    for label, v, dv, d in rows:
        print(f"| {label} | {v:+.4g} | {dv:+.4g} | {d:.2g} |")
    for line in notes:
        print(line)


if __name__ == "__main__":
    main()
