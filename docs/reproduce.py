#!/usr/bin/env python
"""Reproduce the paper's bead-model figures from the reduced (CI) campaigns (issue 6).

    .venv/bin/python docs/reproduce.py --run        # run + merge the reduced campaigns, then analyse
    .venv/bin/python docs/reproduce.py              # analyse what is there (missing: "not run")
    .venv/bin/python docs/reproduce.py --run --only fig3b_separation_ci sedimentation_ci

Writes PNGs to docs/figures/paper/, every number to docs/figures/paper/results.json (merged: the
keys of campaigns not run here are kept as written earlier; `_computed` dates each key) and the
tables (markdown) to stdout. docs/REPRODUCTION.md quotes these numbers; each table row names
the results.json key it comes from. The paper's values are written here only to compare.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from swimhpc.analysis import paper  # noqa: E402
from swimhpc.scene.derived import derived  # noqa: E402
from swimhpc.scene.load import load_scene  # noqa: E402

CAMPAIGNS = ROOT / "campaigns" / "paper"
RUNS = ROOT / "runs" / "paper"
FIG = ROOT / "docs" / "figures" / "paper"

SPRINGS = (("written", "as-written"), ("pair", "pair"), ("hooke", "hooke"))
GRADED_FIG3B = [f"fig3b_graded_up{rho}_{tag}_ci" for rho in (15, 5) for tag, _ in SPRINGS]

# The order is the compute priority of issue 6 (cheap first within a priority).
REDUCED = [
    "sedimentation_ci", "sedimentation_ring_ci", "fig2_ci",
    "fig3b_separation_ci", "fig3b_convergence_ci", "fig3b_ci", "fig3b_pair_ci",
    "fig9_ci", "fig10a_ci", "fig8_ci", "fig9_separation_ci",
    "fig4d_ci", "fig4d_U10_ci", "fig4d_separation_ci", "fig5_k15000_ci", "fig5_k30000_ci", "fig5_k60000_ci", "fig5_k30000_retarded_ci",
    "appB_ci", "fig3b_basset_ci", "fig3b_hydro_ci", "fig3b_springs_ci",
    "phase_ring_U_eps_ci", "phase_tetra_U_rho_ci", "phase_tetra_U_T_ci",
    "fig10b_k2000_ci", "fig10b_k8000_ci",
    # issue 12: the reference model with the graded whole history at the paper's dt = 2.5e-4,
    # 40 periods (each file brackets one rise threshold)
    *GRADED_FIG3B, "fig3b_hydro_graded_ci", "fig3b_basset_graded_ci",
    "fig3b_separation_graded_ci", "fig9_graded_ci", "fig9_graded_dt_ci", "fig10a_graded_ci", "phase_tetra_U_rho_graded_ci",
    "phase_ring_U_eps_graded_ci", "phase_tetra_U_T_graded_ci", "fig8_graded_ci",
    "fig4d_U10_graded_ci", "appB_graded_ci",
    "fig5_k15000_graded_ci", "fig5_k30000_graded_ci", "fig5_k60000_graded_ci",
    "fig10b_k8000_graded_ci", "fig10b_k2000_graded_ci",
    # appendix B, Fig. B1: the bead curve, then the lattice Boltzmann ones (~1 and ~2 core-hours)
    "appB_lbm_beads_ci", "appB_lbm_beads_graded_ci", "appB_lbm_ci", "appB_lbm_resolution_ci",
]

PAPER = {  # the paper's values, for the side-by-side columns only
    "v_s15": 3.1e-2, "v_s5": 8.9e-3, "v_s_ring": 0.031,
    "rise_up15": 160.0, "rise_up5": 210.0, "ring_eps": 0.05, "ring_U": 225.0,
    "fig4d_changes": [5.7, 27.0], "fig5_min": 2.0, "fig5_max": 3.0, "ring_T_max": 5.0,
}

SWIMHPC = str(Path(sys.executable).with_name("swimhpc"))


def run_campaigns(names, workers):
    for n in names:
        f = CAMPAIGNS / f"{n}.toml"
        print(f"== run {n}", flush=True)
        subprocess.run([SWIMHPC, "run", str(f), "--workers", str(workers)], check=False)
        subprocess.run([SWIMHPC, "merge", str(f)], check=False)


def _num(x):
    if isinstance(x, (float, np.floating)):
        return None if not math.isfinite(float(x)) else float(x)
    if isinstance(x, (list, tuple)):
        return [_num(v) for v in x]
    if isinstance(x, dict):
        return {k: _num(v) for k, v in x.items()}
    return x


def _finite(x) -> bool:
    """A number that is not NaN or infinite (results.json stores NaN as null)."""
    return x is not None and math.isfinite(x)


def rows(name, stage="shaking"):
    d = RUNS / name
    return paper.task_table(d, stage=stage) if (d / "plan.npz").exists() else []


def cost(name):
    d = RUNS / name
    return paper.core_hours(d) if (d / "plan.npz").exists() else {"tasks": 0}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument("--run", action="store_true", help="run and merge the reduced campaigns first")
    ap.add_argument("--only", nargs="*", help="campaign names (default: all reduced ones)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--refit-costs", action="store_true",
                    help="refit the cost rates to the runs present (default: keep the stored rates)")
    args = ap.parse_args(argv)
    if args.run:
        run_campaigns(args.only or REDUCED, args.workers)
    FIG.mkdir(parents=True, exist_ok=True)
    R: dict = {"paper": PAPER}
    stored = json.loads((FIG / "results.json").read_text()) if (FIG / "results.json").exists() else {}

    def known(key):
        """Key ``key`` as computed in this call, else as stored in results.json (a campaign
        whose runs are on another machine): the graded blocks below normalise by the graded v_s."""
        return R.get(key) or stored.get(key) or {}

    def not_ok(rs, axis):
        """The ``axis`` values of the tasks that did not end ok, with their status."""
        return {f"{r[axis]:g}": r.get("status") for r in sorted(rs, key=lambda r: r[axis]) if r.get("status") != "ok"}

    # ---- sedimentation ---------------------------------------------------------------
    sed = rows("sedimentation_ci")
    a, nu = 0.1, 100.0 / 240.0
    for r in sed:
        t1, t2 = r["protocol"].get("fit_window", [math.nan, math.nan])
        key = f"sed_{r['orientation']}{int(r['rho_over_rho_f'])}_{r['hydrodynamics']}"
        R[key] = {"v_s": abs(r["v_n"]), "fit_window": [t1, t2],
                  "v_s_basset_corrected": abs(paper.basset_terminal(r["v_n"], a, nu, t1, t2))}
    for r in rows("sedimentation_ring_ci"):
        t1, t2 = r["protocol"].get("fit_window", [math.nan, math.nan])
        R[f"sed_ring_{r['hydrodynamics']}"] = {
            "v_s": abs(r["v_n"]), "fit_window": [t1, t2],
            "v_s_basset_corrected": abs(paper.basset_terminal(r["v_n"], a, nu, t1, t2))}

    # ---- Fig. 2 ------------------------------------------------------------------------
    cube = paper.open_cube(RUNS / "fig2_ci")
    if cube is not None:
        curves = [{"x": cube.series_t.values, "y": cube.v.sel(zeta2=z).values,
                   "label": f"v(t), zeta1 = 12, zeta2 = {z:g} (v_n = {float(cube.v_n.sel(zeta2=z)):.3g})",
                   "style": "-"} for z in cube.zeta2.values]
        t = cube.series_t.values
        curves.append({"x": t, "y": np.sin(2 * np.pi * t), "label": "u0(t)", "style": "k--"})
        paper.line_figure(FIG / "fig2_two_drag.png", curves, "t / T", "v / U",
                          "Fig. 2: two-drag model, U = T = M_f = 1, M = 2")
        R["fig2_v_n"] = {f"{z:g}": float(cube.v_n.sel(zeta2=z)) for z in cube.zeta2.values}

    # ---- Fig. 3b: separation variants --------------------------------------------------
    cube = paper.open_cube(RUNS / "fig3b_separation_ci")
    if cube is not None:
        x = cube.U_over_v_s.values
        curves, R["fig3b_rise_up15"] = [], {}
        for s in cube.separation.values:
            y = cube.v_n_over_v_s.sel(separation=s).values
            thr = paper.rise_threshold(x, y, log=True)
            R["fig3b_rise_up15"][str(s)] = {"threshold": thr, "bracket": paper.bracket(x, y),
                                             "v_n_over_v_s": dict(zip(map(str, x), y.tolist()))}
            lab = f"rise {thr:.0f}" if math.isfinite(thr) else f"no rise up to {x.max():g}"
            curves.append({"x": x, "y": y, "label": f"up, 15, {s} ({lab})", "marks": [thr]})
        R["fig3b_v_s_12periods"] = float(abs(cube.v_s.values.flat[0]))
        paper.line_figure(FIG / "fig3b_separation.png", curves, "U / v_s", "v_n / v_s",
                          "Fig. 3b: corner-up tetrahedron, rho/rho_f = 15, Oseen separation",
                          logx=True, vlines=[(PAPER["rise_up15"], "paper 160")])
        R["cost_fig3b_separation_ci"] = cost("fig3b_separation_ci")

    # ---- Fig. 3b: all curves -----------------------------------------------------------
    cube = paper.open_cube(RUNS / "fig3b_ci")
    sep = paper.open_cube(RUNS / "fig3b_separation_ci")
    if cube is not None:
        x = cube.U_over_v_s.values
        curves = []
        if sep is not None:
            y = sep.v_n_over_v_s.sel(separation="retarded").values
            curves.append({"x": sep.U_over_v_s.values, "y": y, "label": "up, rho/rho_f = 15"})
        for i, rho in enumerate(cube.rho_over_rho_f.values):
            o = str(cube.orientation.values[i])
            y = cube.v_n_over_v_s.isel(rho_over_rho_f=i).values
            thr = paper.rise_threshold(x, y, log=True)
            vs = float(abs(cube.v_s.isel(rho_over_rho_f=i).values[0]))
            R[f"fig3b_rise_{o}{int(rho)}"] = {"threshold": thr, "bracket": paper.bracket(x, y),
                                              "v_s_12periods": vs,
                                              "v_n_over_v_s": dict(zip(map(str, x), y.tolist()))}
            curves.append({"x": x, "y": y, "label": f"{o}, rho/rho_f = {rho:g}", "marks": [thr]})
        if "fig3b_rise_up5" in R and sep is not None:
            vs15 = float(abs(sep.v_s.values.flat[0]))
            thr5 = R["fig3b_rise_up5"]["threshold"]
            R["fig3b_rise_up5"]["threshold_in_v_s15"] = thr5 * R["fig3b_rise_up5"]["v_s_12periods"] / vs15
        paper.line_figure(FIG / "fig3b.png", curves, "U / v_s (own v_s)", "v_n / v_s",
                          "Fig. 3b: tetrahedron, retarded separation (reduced accuracy)", logx=True,
                          vlines=[(160, "paper up/15"), (210, "paper up/5")])
        R["cost_fig3b_ci"] = cost("fig3b_ci")

    cube = paper.open_cube(RUNS / "fig3b_pair_ci")
    if cube is not None:
        x = cube.U_over_v_s.values
        curves = []
        for rho in cube.rho_over_rho_f.values:
            y = cube.v_n_over_v_s.sel(rho_over_rho_f=rho).values
            thr = paper.rise_threshold(x, y, log=True)
            R[f"fig3b_pair_rise_up{int(rho)}"] = {
                "threshold": thr, "bracket": paper.bracket(x, y),
                "v_s_12periods": float(abs(cube.v_s.sel(rho_over_rho_f=rho).values[0])),
                "v_n_over_v_s": dict(zip(map(str, x), y.tolist()))}
            curves.append({"x": x, "y": y, "label": f"up, rho/rho_f = {rho:g}, pair springs", "marks": [thr]})
        paper.line_figure(FIG / "fig3b_pair.png", curves, "U / v_s (own v_s)", "v_n / v_s",
                          "Fig. 3b, spring convention pair, retarded (reduced accuracy)", logx=True,
                          vlines=[(160, "paper up/15"), (210, "paper up/5")])
        R["cost_fig3b_pair_ci"] = cost("fig3b_pair_ci")

    # ---- Fig. 3b: convergence ----------------------------------------------------------
    rs = rows("fig3b_convergence_ci")
    if rs:
        vs = known("fig3b_v_s_12periods") or PAPER["v_s15"]
        R["fig3b_convergence"] = [{"history_window": r["history_window"], "dt": r["dt"],
                                   "v_n_over_v_s": r["v_n"] / vs, "runtime_s": r["runtime"]}
                                  for r in sorted(rs, key=lambda r: (r["dt"], r["history_window"]))
                                  if r["status"] == "ok"]

    # ---- Fig. 3b: effect variants ------------------------------------------------------
    vs = known("fig3b_v_s_12periods") or PAPER["v_s15"]
    for tag, ax in (("basset", "basset"), ("hydro", "hydrodynamics"), ("springs", "spring_convention")):
        rs = rows(f"fig3b_{tag}_ci")
        if rs:
            R[f"fig3b_variant_{tag}"] = {f"{r[ax]}@U/v_s={r['U'] / 0.031:.0f}": r["v_n"] / vs
                                         for r in rs if r["status"] == "ok"}
            R[f"cost_fig3b_{tag}_ci"] = cost(f"fig3b_{tag}_ci")

    # ---- Fig. 3b with the graded whole-history reference model (issue 12) ----------------
    # One campaign per (rho/rho_f, spring convention), its U/v_s values bracketing the rise
    # threshold; U/v_s is in the v_s of the campaign's own sedimentation stage (same numerics).
    curves = []
    for rho in (15, 5):
        for tag, spring in SPRINGS:
            name = f"fig3b_graded_up{rho}_{tag}_ci"
            cube = paper.open_cube(RUNS / name)
            if cube is None:
                continue
            x = cube.U_over_v_s.values
            y = cube.v_n_over_v_s.isel(rho_over_rho_f=0).values
            thr, (lo, hi) = paper.rise_threshold(x, y, log=True), paper.bracket(x, y)
            vs = float(abs(cube.v_s.values.flat[0]))
            R[f"fig3b_graded_up{rho}_{tag}"] = {
                "spring_convention": spring, "threshold": thr, "bracket": [lo, hi],
                "bracket_halfwidth_percent": 100.0 * (hi - lo) / (hi + lo),
                "v_s_40periods": vs, "threshold_U": thr * vs,
                "v_n_over_v_s": dict(zip(map(str, x), y.tolist()))}
            R[f"cost_{name}"] = cost(name)
            curves.append({"x": x, "y": y, "label": f"up, {rho}, {spring}", "marks": [thr],
                           "style": "o-" if rho == 15 else "s--"})
    for tag, _ in SPRINGS:  # the rho/rho_f = 5 threshold in units of v_s,15 (same springs)
        e5, e15 = R.get(f"fig3b_graded_up5_{tag}"), R.get(f"fig3b_graded_up15_{tag}")
        if e5 and e15:
            e5["threshold_in_v_s15"] = e5["threshold_U"] / e15["v_s_40periods"]
    if curves:
        paper.line_figure(FIG / "fig3b_graded.png", curves, "U / v_s (own v_s)", "v_n / v_s",
                          "Fig. 3b near the rise: graded whole history, dt 2.5e-4, 40 periods",
                          logx=True, vlines=[(160, "paper up/15"), (210, "paper up/5")])

    # ---- Fig. 3b: effect variants with the graded whole history (issue 12) --------------
    # v_n/v_s with the v_s of fig3b_graded_up15_written_ci (the same numerics); keyed as the
    # reduced ones, value@U/v_s with U/v_s in the paper's 0.031
    vs_g = known("fig3b_graded_up15_written").get("v_s_40periods")
    for tag, ax in (("basset", "basset"), ("hydro", "hydrodynamics"),
                    ("separation", "separation")):
        rs = rows(f"fig3b_{tag}_graded_ci")
        if rs and vs_g:
            R[f"fig3b_graded_variant_{tag}"] = {
                f"{r[ax]}@U/v_s={r['U'] / 0.031:.0f}": r["v_n"] / vs_g
                for r in rs if r["status"] == "ok"}
            R[f"cost_fig3b_{tag}_graded_ci"] = cost(f"fig3b_{tag}_graded_ci")

    # ---- Fig. 4d ------------------------------------------------------------------------
    vs15 = known("sed_up15_dynamic-oseen").get("v_s", PAPER["v_s15"])
    def fig4(name, png, label, title_d, title_c):
        """v_n/v_s (Fig. 4d) and the deformation fit (Fig. 4c) of campaign ``name`` over
        T/tau_k: draws both figures, records the cost, returns (x, y, sign changes, A, Theta)."""
        rs = rows(name)
        if not rs:
            return None
        x, y = paper.series_of(rs, "T_over_tau_k")
        y = y / vs15
        ch = paper.sign_changes(x, y, log=True)
        _, A = paper.series_of(rs, "T_over_tau_k", "area_amplitude")
        _, Th = paper.series_of(rs, "T_over_tau_k", "area_phase")
        paper.line_figure(FIG / f"fig4d{png}.png", [{"x": x, "y": y, "label": label,
                                                     "marks": [c for c, _ in ch]}],
                          "T / tau_k", "v_n / v_s", title_d,
                          logx=True, vlines=[(5.7, "paper 5.7"), (27, "paper 27")])
        paper.line_figure(FIG / f"fig4c{png}.png", [{"x": x, "y": A / np.nanmax(A), "label": "A-bar / max"},
                                                    {"x": x, "y": Th / np.pi, "label": "Theta / pi"}],
                          "T / tau_k", "", title_c, logx=True)
        R[f"cost_{name}"] = cost(name)
        return x, y, ch, A, Th

    got = fig4("fig4d_ci", "", "current separation (CI)", "Fig. 4d: k = 30000, U = 0.992 (32 v_s)",
               "Fig. 4c: deformation amplitude and phase")
    if got:
        x, y, ch, A, Th = got
        R["fig4d_sign_changes"] = ch
        R["fig4d_v_n_over_v_s"] = dict(zip(map(str, x), y.tolist()))
        R["fig4c_area_amplitude"] = dict(zip(map(str, x), A.tolist()))
        R["fig4c_area_phase_over_pi"] = dict(zip(map(str, x), (Th / np.pi).tolist()))
    got = fig4("fig4d_U10_ci", "_U10", "reference (retarded), U = 10",
               "Fig. 4d read as U = 10 (U/v_s ~ 320), k = 30000",
               "Fig. 4c (U = 10, retarded): deformation amplitude, phase")
    if got:
        x, y, ch, A, Th = got
        R["fig4d_U10"] = {"sign_changes": ch, "extrema": paper.extrema(x, y, log=True),
                          "v_n_over_v_s": dict(zip(map(str, x), y.tolist())),
                          "area_amplitude": dict(zip(map(str, x), A.tolist())),
                          "area_phase_over_pi": dict(zip(map(str, x), (Th / np.pi).tolist()))}
    rs = rows("fig4d_separation_ci")
    if rs:
        R["fig4d_separation"] = {f"{r['separation']}@{r['T_over_tau_k']:g}": r["v_n"] / vs15
                                 for r in rs if r["status"] == "ok"}

    # graded whole-history reference model near the two sign changes (issue 12); v_n/v_s with
    # the 40-period v_s of the same numerics (fig3b_graded_up15_written; k = 15000 there, the
    # near-rigid tetrahedron's v_s does not depend on k at this precision)
    rs = rows("fig4d_U10_graded_ci")
    if rs:
        vsg = known("fig3b_graded_up15_written").get("v_s_40periods", vs15)
        x, y = paper.series_of(rs, "T_over_tau_k")
        y = y / vsg
        ch = paper.sign_changes(x, y, log=True)
        R["fig4d_U10_graded"] = {"sign_changes": ch, "v_s": vsg,
                                 "v_n_over_v_s": dict(zip(map(str, x), y.tolist()))}
        R["cost_fig4d_U10_graded_ci"] = cost("fig4d_U10_graded_ci")
        # Fig. 4c with the graded model: the deformation fit over T/tau_k = 1-60 at U = 10,
        # k = 30000, from this campaign and Fig. 5's (same model and numerics)
        both = rs + rows("fig5_k30000_graded_ci")
        xc, A = paper.series_of(both, "T_over_tau_k", "area_amplitude")
        _, Th = paper.series_of(both, "T_over_tau_k", "area_phase")
        R["fig4c_U10_graded"] = {"area_amplitude": dict(zip(map(str, xc), A.tolist())),
                                 "area_phase_over_pi": dict(zip(map(str, xc), (Th / np.pi).tolist()))}
        paper.line_figure(FIG / "fig4c_U10_graded.png",
                          [{"x": xc, "y": A / np.nanmax(A), "label": "A-bar / max"},
                           {"x": xc, "y": Th / np.pi, "label": "Theta / pi"}],
                          "T / tau_k", "", "Fig. 4c (U = 10, k = 30000): deformation, graded",
                          logx=True)
        paper.line_figure(FIG / "fig4d_U10_graded.png", [{"x": x, "y": y, "label": "graded whole history",
                                                           "marks": [c for c, _ in ch]}],
                          "T / tau_k", "v_n / v_s", "Fig. 4d (U = 10, k = 30000) near the sign changes, graded",
                          logx=True, vlines=[(5.7, "paper 5.7"), (27, "paper 27")])

    # ---- Fig. 5 -------------------------------------------------------------------------
    def t_sweep(name, key, vs, graded=False):
        """v_n/v_s of a T/tau_k sweep into R[key] (extrema, sign changes, values; a graded
        campaign also its v_s and the points not ok) and its cost; returns (x, y, extrema),
        or None when the campaign has not run here."""
        rs = rows(name)
        if not rs:
            return None
        x, y = paper.series_of(rs, "T_over_tau_k")
        y = y / vs
        ex = paper.extrema(x, y, log=False)
        R[key] = {"extrema": ex, "sign_changes": paper.sign_changes(x, y, log=False),
                  "v_n_over_v_s": dict(zip(map(str, x), y.tolist()))}
        if graded:
            R[key].update(v_s=vs, not_ok=not_ok(rs, "T_over_tau_k"))
        R[f"cost_{name}"] = cost(name)
        return x, y, ex

    curves = []
    for k in (15000, 30000, 60000, "30000_retarded"):
        got = t_sweep(f"fig5_k{k}_ci", f"fig5_k{k}", vs15)
        if got:
            x, y, ex = got
            curves.append({"x": x, "y": y, "label": f"k = {k}".replace("_retarded", " (reference, retarded)"),
                           "marks": ex["min"] + ex["max"]})
    if curves:
        paper.line_figure(FIG / "fig5.png", curves, "T / tau_k", "v_n / v_s",
                          "Fig. 5: tetrahedron up, U = 10 (current separation unless marked)",
                          vlines=[(2, "paper min"), (3, "paper max")])
    # graded whole-history reference model (issue 12), v_n/v_s with the 40-period v_s of the same
    # numerics (fig3b_graded_up15_written, k = 15000; as for fig4d_U10_graded)
    curves = []
    vsg = known("fig3b_graded_up15_written").get("v_s_40periods", vs15)
    for k in (15000, 30000, 60000):
        got = t_sweep(f"fig5_k{k}_graded_ci", f"fig5_k{k}_graded", vsg, graded=True)
        if got:
            x, y, ex = got
            curves.append({"x": x, "y": y, "label": f"k = {k}", "marks": ex["min"] + ex["max"]})
    if curves:
        paper.line_figure(FIG / "fig5_graded.png", curves, "T / tau_k", "v_n / v_s",
                          "Fig. 5: tetrahedron up, U = 10, graded whole history, dt 2.5e-4",
                          vlines=[(2, "paper min"), (3, "paper max")])

    # ---- ring: Fig. 8, 9, 10 -------------------------------------------------------------
    vs_ring = known("sed_ring_dynamic-oseen").get("v_s", PAPER["v_s_ring"])
    ring = load_scene(ROOT / "campaigns" / "scenes" / "ring.toml")
    zeta_b, T = derived(ring)["zeta_b"], ring.shaking["period"]
    for name, tag, what in (("fig8_ci", "", "current separation"),
                            ("fig8_graded_ci", "_graded", "reference, graded whole history")):
        cube = paper.open_cube(RUNS / name)
        if cube is None or "zeta_tot" not in cube:
            continue
        t = cube.series_t.values
        last = t >= t[-1] - T - 1e-9
        curves = [{"x": (t[last] - t[last][0]) / T, "y": cube.zeta_tot.sel(eps=e).values[last] / zeta_b,
                   "label": f"eps = {e:g}", "style": "-"} for e in cube.eps.values]
        paper.line_figure(FIG / f"fig8c_zeta{tag}.png", curves, "t / T (last period)", "zeta_tot / zeta_b",
                          f"Fig. 8c: ring drag coefficient over a period ({what})", hlines=())
        for e in cube.eps.values:
            z = cube.zeta_tot.sel(eps=e).values[last]
            n = len(z) // 2
            R[f"fig8{tag}_zeta_halves_eps{e:g}"] = [float(np.nanmax(z[:n]) / zeta_b), float(np.nanmax(z[n:]) / zeta_b)]
        if tag:
            vs_g = known("fig9_graded").get("v_s_40periods") or vs_ring
            R[f"fig8{tag}_v_n_over_v_s"] = {f"{e:g}": float(cube.v_n.sel(eps=e)) / vs_g
                                            for e in cube.eps.values}
            R[f"cost_{name}"] = cost(name)
    def by_separation(name, axis, entry, curve):
        """One curve per separation of campaign ``name`` along ``axis``: ``entry(x, y)`` is
        what goes into results.json, ``curve(x, y)`` the (x, y, marks) of the plot."""
        rs, curves = rows(name), []
        for s in ("current", "retarded") if rs else ():
            x, y = paper.series_of(rs, axis, where={"separation": s})
            if len(x):
                R[f"{name.removesuffix('_ci')}_{s}"] = entry(x, y)
                cx, cy, marks = curve(x, y)
                curves.append({"x": cx, "y": cy, "label": f"{s} separation", "marks": marks})
        if rs:
            R[f"cost_{name}"] = cost(name)
        return curves

    def fig9_entry(x, y):
        zero, _, slope = paper.linear_zero(x, y)
        return {"eps_threshold_interp": paper.rise_threshold(x, y, log=False),
                "eps_threshold_linear": zero, "slope": slope,
                "v_n": dict(zip(map(str, x), y.tolist())),
                "v_n_over_v_s": dict(zip(map(str, x), (y / vs_ring).tolist()))}

    def fig10a_entry(x, y):
        thr = paper.rise_threshold(x, y, log=False)
        return {"U": thr, "U_over_paper_v_s": thr / PAPER["v_s_ring"],
                "U_over_our_v_s": thr / vs_ring, "bracket": paper.bracket(x, y),
                "v_n": dict(zip(map(str, x), y.tolist()))}

    curves = by_separation("fig9_ci", "eps", fig9_entry, lambda x, y: (
        x, y / vs_ring, [paper.rise_threshold(x, y, log=False)]))
    if curves:
        paper.line_figure(FIG / "fig9.png", curves, "eps", "v_n / v_s (ring, own v_s)",
                          "Fig. 9: ring, U = 20 (reduced accuracy)", vlines=[(0.05, "paper 0.05")])
    curves = by_separation("fig10a_ci", "U", fig10a_entry, lambda x, y: (
        x / PAPER["v_s_ring"], y / vs_ring,
        [paper.rise_threshold(x, y, log=False) / PAPER["v_s_ring"]]))
    if curves:
        paper.line_figure(FIG / "fig10a.png", curves, "U / 0.031", "v_n / v_s (ring, own v_s)",
                          "Fig. 10a: ring, eps = 1 (reduced accuracy)", vlines=[(225, "paper 225")])
    # graded whole-history reference model near the ring's two thresholds (issue 12)
    for name, axis, key in (("fig9_graded_ci", "eps", "fig9_graded"),
                            ("fig10a_graded_ci", "U", "fig10a_graded")):
        rs = rows(name)
        if not rs:
            continue
        x, y = paper.series_of(rs, axis)
        sed_rs = [r for r in rows(name, "sedimentation") if r["status"] == "ok"]
        vs = abs(sed_rs[0]["v_n"]) if sed_rs else vs_ring  # the stage of the same numerics
        thr, (lo, hi) = paper.rise_threshold(x, y, log=False), paper.bracket(x, y)
        R[key] = {"threshold": thr, "bracket": [lo, hi], "v_s_40periods": vs,
                  "v_n": dict(zip(map(str, x), y.tolist())),
                  "v_n_over_v_s": dict(zip(map(str, x), (y / vs).tolist()))}
        if axis == "U":
            R[key].update({"U_over_paper_v_s": thr / PAPER["v_s_ring"], "U_over_our_v_s": thr / vs})
        R[f"cost_{name}"] = cost(name)
        paper.line_figure(FIG / f"{key}.png", [{"x": x, "y": y / vs, "label": "graded whole history",
                                                "marks": [thr]}],
                          axis, "v_n / v_s (ring, own v_s)",
                          f"{'Fig. 9 (U = 20)' if axis == 'eps' else 'Fig. 10a (eps = 1)'}: ring near the rise, "
                          "graded, dt 2.5e-4, 40 periods")
    rs = rows("fig9_graded_dt_ci")  # the time-step check of fig9_graded_ci (dt 1.25e-4)
    if rs:
        vs = known("fig9_graded").get("v_s_40periods", vs_ring)
        x, y = paper.series_of(rs, "eps")
        R["fig9_graded_dt"] = {"dt": 1.25e-4, "v_n": dict(zip(map(str, x), y.tolist())),
                               "v_n_over_v_s": dict(zip(map(str, x), (y / vs).tolist()))}
        R["cost_fig9_graded_dt_ci"] = cost("fig9_graded_dt_ci")
    rs = rows("fig9_separation_ci")
    if rs:
        R["ring_separation"] = {f"{r['separation']}@U={r['U']:g},eps={r['eps']:g}": r["v_n"]
                                for r in rs if r["status"] == "ok"}
        R["cost_fig9_separation_ci"] = cost("fig9_separation_ci")
    curves = []
    for k in (2000, 8000):
        rs = rows(f"fig10b_k{k}_ci")
        if rs:
            x, y = paper.series_of(rs, "T_over_tau_k")
            R[f"fig10b_k{k}"] = {"sign_changes": paper.sign_changes(x, y, log=True),
                                 "extrema": paper.extrema(x, y, log=True),
                                 "v_n": dict(zip(map(str, x), y.tolist()))}
            curves.append({"x": x, "y": y / vs_ring, "label": f"k = {k}"})
    if curves:
        paper.line_figure(FIG / "fig10b.png", curves, "T / tau_k", "v_n / v_s (ring)",
                          "Fig. 10b: ring, U = 20, eps = 0.8", logx=True, vlines=[(5, "paper max")])
    # graded whole-history reference model (issue 12), v_n/v_s with the ring's graded v_s (the
    # sedimentation stage of fig9_graded_ci: same numerics, k = 2000)
    curves = []
    vsg = known("fig9_graded").get("v_s_40periods", vs_ring)
    for k in (2000, 8000):
        name = f"fig10b_k{k}_graded_ci"
        rs = rows(name)
        if not rs:
            continue
        x, y = paper.series_of(rs, "T_over_tau_k")
        ex = paper.extrema(x, y, log=True)
        R[f"fig10b_k{k}_graded"] = {"sign_changes": paper.sign_changes(x, y, log=True), "extrema": ex,
                                    "v_s": vsg, "v_n": dict(zip(map(str, x), y.tolist())),
                                    "v_n_over_v_s": dict(zip(map(str, x), (y / vsg).tolist())),
                                    "not_ok": not_ok(rs, "T_over_tau_k")}
        R[f"cost_{name}"] = cost(name)
        curves.append({"x": x, "y": y / vsg, "label": f"k = {k}", "marks": ex["max"]})
    if curves:
        paper.line_figure(FIG / "fig10b_graded.png", curves, "T / tau_k", "v_n / v_s (ring)",
                          "Fig. 10b: ring, U = 20, eps = 0.8, graded whole history, dt 2.5e-4",
                          logx=True, vlines=[(5, "paper max")])

    # ---- appendix B ---------------------------------------------------------------------
    rs = rows("appB_ci")
    if rs:
        c1, c2 = [], []
        for rho in sorted({r["rho_over_rho_f"] for r in rs}):
            x, y = paper.series_of(rs, "alpha", where={"rho_over_rho_f": rho})
            _, A = paper.series_of(rs, "alpha", "area_amplitude", where={"rho_over_rho_f": rho})
            R[f"appB_rho{rho:g}"] = {"v_n": dict(zip(map(str, x), y.tolist())),
                                     "area_amplitude": dict(zip(map(str, x), A.tolist()))}
            c1.append({"x": x, "y": y, "label": f"rho-bar/rho_f = {rho:g}"})
            c2.append({"x": x, "y": A, "label": f"rho-bar/rho_f = {rho:g}"})
        paper.line_figure(FIG / "appB_v_n.png", c1, "alpha", "v_n", "App. B: v_n vs alpha (U = 10)")
        paper.line_figure(FIG / "appB_area.png", c2, "alpha", "A-bar", "App. B: A-bar vs alpha", hlines=())
        R["cost_appB_ci"] = cost("appB_ci")

    # appendix B with the graded whole-history reference model (issue 12): v_s per alpha from
    # the campaign's own sedimentation stage
    cube = paper.open_cube(RUNS / "appB_graded_ci")
    rs = rows("appB_graded_ci")
    if cube is not None and rs:
        c1, c2 = [], []
        for rho in cube.rho_over_rho_f.values:
            x = cube.alpha.values
            y = cube.v_n.sel(rho_over_rho_f=rho).values
            vs = np.abs(cube.v_s.sel(rho_over_rho_f=rho).values)
            xa, A = paper.series_of(rs, "alpha", "area_amplitude", where={"rho_over_rho_f": float(rho)})
            R[f"appB_graded_rho{rho:g}"] = {"v_n": dict(zip(map(str, x), y.tolist())),
                                            "v_s": dict(zip(map(str, x), vs.tolist())),
                                            "v_n_over_v_s": dict(zip(map(str, x), (y / vs).tolist())),
                                            "area_amplitude": dict(zip(map(str, xa), A.tolist()))}
            c1.append({"x": x, "y": y / vs, "label": f"rho-bar/rho_f = {rho:g}"})
            c2.append({"x": xa, "y": A, "label": f"rho-bar/rho_f = {rho:g}"})
        paper.line_figure(FIG / "appB_graded_v_n.png", c1, "alpha", "v_n / v_s",
                          "App. B: v_n/v_s vs alpha (U = 10), graded whole history")
        paper.line_figure(FIG / "appB_graded_area.png", c2, "alpha", "A-bar",
                          "App. B: A-bar vs alpha, graded whole history", hlines=())
        R["cost_appB_graded_ci"] = cost("appB_graded_ci")

    # ---- appendix B, Fig. B1: lattice Boltzmann next to the bead model (alpha = 0.6) -----
    rb, rl, rr = rows("appB_lbm_beads_ci"), rows("appB_lbm_ci"), rows("appB_lbm_resolution_ci")
    rg = rows("appB_lbm_beads_graded_ci")
    curves = []
    for key, name, rs, label in (
            ("appB_lbm_beads", "appB_lbm_beads_ci", rb, "bead model (reference, window 0.5 T)"),
            ("appB_lbm_beads_graded", "appB_lbm_beads_graded_ci", rg,
             "bead model (reference, graded whole history, dt 2.5e-4)"),
            ("appB_lbm", "appB_lbm_ci", rl, "lattice Boltzmann, radius 3 cells"),
            ("appB_lbm_r4", "appB_lbm_resolution_ci", rr, "lattice Boltzmann, radius 4 cells")):
        if not rs:
            continue
        R[key] = paper.crossing_summary(rs, "U", rows(name, "sedimentation"))
        R[f"cost_{name}"] = cost(name)
        x, y = paper.series_of(rs, "U")
        curves.append({"x": x, "y": y, "label": label, "style": "s" if key.endswith("r4") else "o-",
                       "marks": [R[key]["crossing"]]})
    if rl and rr:
        R["appB_lbm_resolution"] = paper.resolution_table(rl, rr, "U")
    if curves:
        paper.line_figure(FIG / "appB_lbm_v_n.png", curves, "U", "v_n",
                          "App. B, Fig. B1: tetrahedron, alpha = 0.6, rho/rho_f = 15")

    # ---- phase diagrams -----------------------------------------------------------------
    cube = paper.open_cube(RUNS / "phase_ring_U_eps_ci")
    if cube is not None:
        z = (cube.v_n / vs_ring).transpose("eps", "U").values
        paper.phase_figure(FIG / "phase_ring_U_eps.png", cube.U.values / PAPER["v_s_ring"], cube.eps.values, z,
                           "U / 0.031", "eps", "Ring: v_n / v_s over U x eps (zero contour: rises above)",
                           zlabel="v_n / v_s (ring)")
        R["phase_ring_eps_threshold_per_U"] = {f"{u:g}": paper.rise_threshold(cube.eps.values, cube.v_n.sel(U=u).values, log=False)
                                               for u in cube.U.values}
        R["cost_phase_ring_U_eps_ci"] = cost("phase_ring_U_eps_ci")
    # the ring over U x eps with the graded whole history (issue 12), v_n/v_s with the ring's
    # graded v_s (the sedimentation stage of fig9_graded_ci, same numerics)
    cube = paper.open_cube(RUNS / "phase_ring_U_eps_graded_ci")
    vs_ring_g = known("fig9_graded").get("v_s_40periods")
    if cube is not None and vs_ring_g:
        z = (cube.v_n / vs_ring_g).transpose("eps", "U").values
        paper.phase_figure(FIG / "phase_ring_U_eps_graded.png", cube.U.values / PAPER["v_s_ring"],
                           cube.eps.values, z, "U / 0.031", "eps",
                           "Ring: v_n / v_s over U x eps (graded, dt 2.5e-4, 40 T; zero contour)",
                           zlabel="v_n / v_s (ring, graded)", logx=True)
        R["phase_ring_U_eps_graded_rise"] = {
            f"{u:g}": paper.rise_threshold(cube.eps.values, cube.v_n.sel(U=u).values, log=False)
            for u in cube.U.values}
        R["phase_ring_U_eps_graded_v_n_over_v_s"] = {
            f"U={u:g}": dict(zip(map(str, cube.eps.values.tolist()),
                                 (cube.v_n.sel(U=u).values / vs_ring_g).tolist()))
            for u in cube.U.values}
        R["cost_phase_ring_U_eps_graded_ci"] = cost("phase_ring_U_eps_graded_ci")
    for name, ydim, ylab in (("phase_tetra_U_rho", "rho_over_rho_f", "rho / rho_f"),
                             ("phase_tetra_U_rho_graded", "rho_over_rho_f", "rho / rho_f"),
                             ("phase_tetra_U_T", "T_over_tau_k", "T / tau_k"),
                             ("phase_tetra_U_T_graded", "T_over_tau_k", "T / tau_k")):
        cube = paper.open_cube(RUNS / f"{name}_ci")
        if cube is None:
            continue
        z = cube.v_n_over_v_s.transpose(ydim, "U_over_v_s").values
        paper.phase_figure(FIG / f"{name}.png", cube.U_over_v_s.values, cube[ydim].values, z,
                           "U / v_s", ylab, f"Tetrahedron up: v_n / v_s over U/v_s x {ylab}"
                           + (" (graded, dt 2.5e-4, >= 40 T)" if name.endswith("graded") else ""),
                           logx=True, logy=True)
        R[f"{name}_rise"] = {f"{v:g}": paper.rise_threshold(cube.U_over_v_s.values,
                                                            cube.v_n_over_v_s.sel({ydim: v}).values, log=True)
                             for v in cube[ydim].values}
        R[f"cost_{name}_ci"] = cost(f"{name}_ci")

    # ---- costs of everything that ran -----------------------------------------------------
    out = FIG / "results.json"
    old = json.loads(out.read_text()) if out.exists() else {}
    ran = [n for n in REDUCED if (RUNS / n / "plan.npz").exists()]
    R["cost"] = {**old.get("cost", {}), **{n: cost(n) for n in ran}}
    if args.refit_costs or "cost_rates" not in old:
        rates = paper.cost_rates([RUNS / n for n in ran])
    else:
        rates = old["cost_rates"]  # fitted to all reduced runs; a partial rerun does not refit
    R["cost_rates"] = rates
    est = {}
    if _finite(rates.get("r0_s")) and _finite(rates.get("r1_s")):
        for f in sorted(CAMPAIGNS.glob("*.toml")):
            try:
                est[f.stem] = paper.estimate_campaign_cost(f, rates)
            except Exception as exc:  # a campaign of another solver, or one that does not plan
                est[f.stem] = {"error": str(exc)}
    R["cost_estimate"] = est or old.get("cost_estimate", {})
    est = R["cost_estimate"]
    lines = ["| campaign (reduced / full) | tasks | measured core-h (reduced) | est. core-h (reduced) | est. core-h (full) |",
             "|---|---|---|---|---|"]
    for n in REDUCED:
        full = n[:-3] if n.endswith("_ci") else n
        m = R["cost"].get(n, {})
        e_ci, e_full = est.get(n, {}), est.get(full, {})
        meas = f"{m['core_hours']:.3f}" if m.get("tasks") else "not run"
        lines.append(f"| `{n}` / `{full if (CAMPAIGNS / (full + '.toml')).exists() else '-'}` | "
                     f"{e_ci.get('tasks', '-')} / {e_full.get('tasks', '-')} | {meas} | "
                     f"{e_ci.get('core_hours', float('nan')):.3f} | {e_full.get('core_hours', float('nan')):.1f} |")
    (FIG / "cost_table.md").write_text("\n".join(lines) + "\n")
    # Keys of campaigns whose runs are not here (an earlier machine's runs/) are kept as they
    # were written, so a partial rerun updates its own keys and loses nothing; "_computed"
    # records when each key was last computed from runs.
    fresh = [k for k in R if k != "paper"]
    computed = {**old.get("_computed", {}), **dict.fromkeys(fresh, datetime.date.today().isoformat())}
    R = {**old, **R, "_computed": computed}
    out.write_text(json.dumps(_num(R), indent=1, sort_keys=True, default=str) + "\n")
    print(json.dumps(_num({k: R[k] for k in fresh if not k.startswith("cost")}), indent=1, default=str))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
