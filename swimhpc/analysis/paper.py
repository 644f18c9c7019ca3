"""Paper-figure analysis (issue 6): thresholds, sign changes, extrema, costs and the figures.

Reads the results folders of the campaigns in ``campaigns/paper/`` (the merged ``cube.nc`` and,
for what the cube does not carry such as the fit protocols, the store's results with the
cached plan, :func:`task_table`). Nothing here knows the paper's numbers: they are compared in
``docs/reproduce.py`` and ``docs/REPRODUCTION.md``.

Threshold conventions (all interpolations linear between the two grid points that bracket a sign
change, in log of the axis when the axis is geometric or ``log=True``):

* :func:`rise_threshold`: the first x where y turns from negative to positive (the shaking
  outweighs gravity); NaN when y never does (or is never negative).
* :func:`sign_changes`: every crossing, with its direction.
* :func:`extrema`: interior local minima and maxima, refined by the vertex of the parabola
  through the extremum and its neighbours (in the interpolation variable).
* :func:`linear_zero`: the zero of a least-squares line (Fig. 9: v_n is linear in eps).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from swimhpc.analysis.phase import crossings, is_log_axis


# --------------------------------------------------------------------------- thresholds

def _u(x: np.ndarray, log: bool | None) -> tuple[np.ndarray, bool]:
    use_log = is_log_axis(x) if log is None else bool(log)
    if use_log and np.any(x <= 0):
        raise ValueError("log interpolation needs x > 0")
    return (np.log(x) if use_log else x), use_log


def _clean(x, y) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.shape != y.shape:
        raise ValueError(f"x and y differ in shape: {x.shape} vs {y.shape}")
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    order = np.argsort(x)
    return x[order], y[order]


def sign_changes(x, y, log: bool | None = None) -> list[tuple[float, str]]:
    """All zero crossings of y(x) as (x0, "up" | "down"), in increasing x."""
    x, y = _clean(x, y)
    u, use_log = _u(x, log)
    out = []
    for i in range(len(x) - 1):
        a, b = y[i], y[i + 1]
        if a * b < 0 or (a == 0.0 and b != 0.0 and i == 0):
            t = u[i] - a * (u[i + 1] - u[i]) / (b - a) if a != b else u[i]
            out.append((float(np.exp(t) if use_log else t), "up" if b > a else "down"))
        elif b == 0.0 and i + 2 < len(x) and y[i] * y[i + 2] < 0:
            out.append((float(x[i + 1]), "up" if y[i + 2] > y[i] else "down"))
    return out


def rise_threshold(x, y, log: bool | None = None) -> float:
    """The first x at which y changes from negative to positive; NaN if it never does."""
    for x0, d in sign_changes(x, y, log):
        if d == "up":
            return x0
    return math.nan


def bracket(x, y) -> tuple[float, float]:
    """The grid points (x_lo, x_hi) around the first negative-to-positive change (NaN, NaN if none)."""
    x, y = _clean(x, y)
    for i in range(len(x) - 1):
        if y[i] < 0 <= y[i + 1] and y[i + 1] > 0:
            return float(x[i]), float(x[i + 1])
    return math.nan, math.nan


def extrema(x, y, log: bool | None = None) -> dict[str, list[float]]:
    """Interior local minima and maxima of y(x), each refined by a three-point parabola."""
    x, y = _clean(x, y)
    u, use_log = _u(x, log) if len(x) else (x, False)
    out: dict[str, list[float]] = {"min": [], "max": []}
    for i in range(1, len(x) - 1):
        kind = ("min" if y[i] < y[i - 1] and y[i] <= y[i + 1] else
                "max" if y[i] > y[i - 1] and y[i] >= y[i + 1] else None)
        if kind is None:
            continue
        u0, u1, u2 = u[i - 1], u[i], u[i + 1]
        y0, y1, y2 = y[i - 1], y[i], y[i + 1]
        den = (u0 - u1) * (u0 - u2) * (u1 - u2)
        A = (u2 * (y1 - y0) + u1 * (y0 - y2) + u0 * (y2 - y1)) / den
        B = (u2 ** 2 * (y0 - y1) + u1 ** 2 * (y2 - y0) + u0 ** 2 * (y1 - y2)) / den
        v = -B / (2 * A) if A != 0 else u1
        v = min(max(v, u0), u2)
        out[kind].append(float(np.exp(v) if use_log else v))
    return out


def linear_zero(x, y) -> tuple[float, float, float]:
    """Least-squares line y = a + b x: returns (zero -a/b, intercept a, slope b)."""
    x, y = _clean(x, y)
    if len(x) < 2:
        return math.nan, math.nan, math.nan
    b, a = np.polyfit(x, y, 1)
    return (float(-a / b) if b != 0 else math.nan), float(a), float(b)


def basset_terminal(v_fit: float, a: float, nu: float, t1: float, t2: float) -> float:
    """Terminal velocity from a slope fitted over [t1, t2] of v(t) = v_inf (1 - a/sqrt(pi nu t)).

    The mean of 1 - c t^(-1/2) over [t1, t2] is 1 - 2c (sqrt(t2) - sqrt(t1))/(t2 - t1),
    c = a/sqrt(pi nu) (one sphere; for a bead cluster it is only an estimate of the deficit).
    """
    c = a / math.sqrt(math.pi * nu)
    return v_fit / (1.0 - 2.0 * c * (math.sqrt(t2) - math.sqrt(t1)) / (t2 - t1))


# --------------------------------------------------------------------------- reading results

def task_table(outdir: str | Path, stage: str | None = "shaking") -> list[dict]:
    """One dict per task with a result in the folder's store: its coords, scalars, status,
    runtime and protocol (the tasks of the plan its last ``run`` cached)."""
    from swimhpc.campaign.task import STAGES
    from swimhpc.storage import plan_cache, store
    from swimhpc.storage import shard as sh

    cols = plan_cache.read_cached(Path(outdir))
    if cols is None or cols["grid"] is None:
        return []
    res = store.read(Path(outdir), verify=False)
    index = res.lookup(cols["ids"], cols["order"])
    rows = np.flatnonzero((index >= 0) & (True if stage is None else
                                          cols["stage"] == STAGES.index(stage)))
    metas = res.meta(index[rows])
    out = []
    for r, coords, meta in zip(rows.tolist(), plan_cache.coords_of(cols, rows), metas):
        i = int(index[r])
        row = dict(coords)
        for j, k in enumerate(sh.SCALARS):
            v = float(res.cols["scalars"][i, j])
            if k == "v_n" or math.isfinite(v):
                row[k] = v
        row.update(meta.get("scalars", {}))
        row["status"] = sh.STATUSES[res.cols["status"][i]]
        row["runtime"] = float(res.cols["runtime"][i])
        row["protocol"] = meta.get("protocol", {})
        row["scene_json"] = cols["scenes"][cols["scene"][r]]
        out.append(row)
    return out


def open_cube(outdir: str | Path):
    import xarray as xr

    p = Path(outdir, "cube.nc")
    return xr.open_dataset(p) if p.exists() else None


def core_hours(outdir: str | Path, stage: str | None = None) -> dict:
    """Measured cost of a results folder: tasks, core-hours, mean and max task wall time (s)."""
    rows = task_table(outdir, stage=stage)
    rt = np.array([r["runtime"] for r in rows if np.isfinite(r["runtime"])])
    if not len(rt):
        return {"tasks": 0, "core_hours": math.nan, "mean_s": math.nan, "max_s": math.nan}
    return {"tasks": int(len(rt)), "core_hours": float(rt.sum() / 3600.0),
            "mean_s": float(rt.mean()), "median_s": float(np.median(rt)), "max_s": float(rt.max())}


def series_of(rows: list[dict], x: str, y: str = "v_n", where: dict | None = None):
    """(x, y) arrays from task rows, sorted by x, keeping rows whose coords match ``where``."""
    sel = [r for r in rows if r.get("status") == "ok"
           and all(r.get(k) == v for k, v in (where or {}).items())]
    sel.sort(key=lambda r: r[x])
    return np.array([r[x] for r in sel], float), np.array([r.get(y, math.nan) for r in sel], float)


# --------------------------------------------------------------------------- figures

def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def line_figure(path: str | Path, curves: list[dict], xlabel: str, ylabel: str, title: str,
                logx: bool = False, hlines: tuple[float, ...] = (0.0,),
                vlines: list[tuple[float, str]] | None = None) -> Path:
    """One panel of curves: each dict has x, y, label and optional style, marks (x positions)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.6, 4.0), constrained_layout=True)
    for c in curves:
        ax.plot(c["x"], c["y"], c.get("style", "o-"), label=c["label"], ms=4)
        for m in c.get("marks", []):
            if np.isfinite(m):
                ax.axvline(m, ls=":", lw=1, color=ax.lines[-1].get_color())
    for h in hlines:
        ax.axhline(h, color="k", lw=0.6)
    for v, lab in vlines or []:
        ax.axvline(v, color="grey", ls="--", lw=1)
        ax.text(v, ax.get_ylim()[1], " " + lab, va="top", ha="left", fontsize=7, color="grey")
    if logx:
        ax.set_xscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


LABELLED_COLUMNS = 8   # phase_figure labels every cell up to this many columns


def phase_figure(path: str | Path, x, y, z, xlabel: str, ylabel: str, title: str,
                 logx: bool = False, logy: bool = False, zlabel: str = "v_n / |v_s|",
                 clip: float = 3.0) -> Path:
    """Colour map of z[y, x] (colours clipped at +-clip) with its zero contour (the "outweighs
    gravity" boundary). Up to LABELLED_COLUMNS columns every cell is labelled with its value
    (NaN cells "unstable"); on finer grids the labels would overlap, so only the NaN cells
    are marked (x) and the colour bar gives the values."""
    plt = _plt()
    x, y, z = np.asarray(x, float), np.asarray(y, float), np.asarray(z, float)
    fig, ax = plt.subplots(figsize=(5.6, 4.2), constrained_layout=True)
    lim = min(np.nanmax(np.abs(z)), clip) if np.isfinite(z).any() else 1.0
    m = ax.pcolormesh(x, y, z, cmap="RdBu_r", vmin=-lim, vmax=lim, shading="nearest")
    labelled = len(x) <= LABELLED_COLUMNS
    for j, yv in enumerate(y):
        for i, xv in enumerate(x):
            if labelled:
                txt = "unstable" if not np.isfinite(z[j, i]) else f"{z[j, i]:+.2f}"
                ax.text(xv, yv, txt, ha="center", va="center", fontsize=6)
            elif not np.isfinite(z[j, i]):
                ax.text(xv, yv, "x", ha="center", va="center", fontsize=8)
    if not labelled and not np.isfinite(z).all():
        ax.text(0.01, 0.01, "x: unstable (stopped with a diagnostic)", transform=ax.transAxes,
                fontsize=7, va="bottom")
    fig.colorbar(m, ax=ax, label=zlabel)
    if np.isfinite(z).sum() >= 4 and np.nanmin(z) < 0 < np.nanmax(z):
        cs = ax.contour(x, y, np.where(np.isfinite(z), z, np.nan), levels=[0.0], colors="k")
        ax.clabel(cs, fmt={0.0: "v_n = 0"}, fontsize=7)
    ax.set_xscale("log" if logx else "linear")
    ax.set_yscale("log" if logy else "linear")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# --------------------------------------------------------------------------- cost model

def _work(scene: dict) -> tuple[float, float, int]:
    """(steps, history lags per step, bead pairs) of a bead scene given as a dict."""
    num, shk, part = scene.get("numerics", {}), scene.get("shaking", {}), scene.get("particle", {})
    T, dt = float(shk.get("period", 0.4)), float(num.get("dt", 2.5e-4))
    steps = float(num.get("periods", 60)) * T / dt
    hist = num.get("history", "exponential")
    lags = (float(num.get("history_window", 1.0)) * T / dt if hist == "window" else
            steps / 2.0 if hist == "full" else 0.0)
    n = int(part.get("n_beads", 4))
    return steps, lags, n * (n - 1)


def cost_rates(outdirs) -> dict:
    """Fitted cost per step: runtime ~ steps * pairs * (r0 + r1 * lags), medians over tasks.

    Runtimes of the first task of a worker include the numba compile (~15-30 s); the medians
    keep that out as long as most tasks are not first ones. Measured on a shared machine, so an
    upper estimate of the cost on an idle core.
    """
    base, lagged = [], []
    for d in outdirs:
        for row in task_table(d, stage=None):
            scene = json.loads(row["scene_json"])
            if row["status"] != "ok" or scene.get("solver") != "beads":
                continue
            rt = row["runtime"]
            steps, lags, pairs = _work(scene)
            (lagged if lags else base).append((rt / (steps * pairs), lags))
    r0 = float(np.median([a for a, _ in base])) if base else math.nan
    r1 = (float(np.median([max(a - r0, 0.0) / l for a, l in lagged])) if lagged and
          math.isfinite(r0) else math.nan)
    return {"r0_s": r0, "r1_s": r1, "n_base": len(base), "n_lagged": len(lagged)}


def estimate_campaign_cost(campaign: str | Path, rates: dict) -> dict:
    """Predicted core-hours of every task of a campaign file with the fitted rates."""
    from swimhpc.campaign.plan import build_plan
    from swimhpc.campaign.spec import load_campaign

    plan = build_plan(load_campaign(campaign))
    total, n = 0.0, 0
    for t in plan.tasks:
        scene = json.loads(t.scene_json)
        if scene.get("solver") != "beads":
            continue
        steps, lags, pairs = _work(scene)
        total += steps * pairs * (rates["r0_s"] + rates["r1_s"] * lags)
        n += 1
    return {"tasks": len(plan.tasks), "bead_tasks": n, "core_hours": total / 3600.0}


# --------------------------------------------------------------------------- appendix B, Fig. B1

def crossing_summary(rows: list[dict], x: str = "U", sed_rows: list[dict] | None = None) -> dict:
    """v_n against ``x`` of one curve: the values, where it turns from sinking to rising
    (interpolated, :func:`rise_threshold`, and the bracketing grid points), its v_s, the
    Reynolds numbers (rho_f U b / eta of the task, and, where the solver gives it, the
    particle Reynolds number of the slip ``Re_slip`` of the protocol), and the wall time of
    every point."""
    xs, ys = series_of(rows, x)
    ok = sorted((r for r in rows if r.get("status") == "ok"), key=lambda r: r[x])
    out = {"v_n": dict(zip(map(str, xs), ys.tolist())),
           "crossing": rise_threshold(xs, ys, log=False), "bracket": list(bracket(xs, ys)),
           "Re": {str(r[x]): r.get("Re") for r in ok},
           "runtime_s": {str(r[x]): r.get("runtime") for r in ok},
           "status": {str(r[x]): r.get("status") for r in rows}}
    slip = {str(r[x]): r["protocol"]["Re_slip"] for r in ok if "Re_slip" in r["protocol"]}
    if slip:
        out["Re_slip"] = slip
    if sed_rows:
        out["v_s"] = float(sed_rows[0]["v_n"])
        out["v_s_runtime_s"] = float(sed_rows[0].get("runtime", math.nan))
    return out


def resolution_table(coarse: list[dict], fine: list[dict], x: str = "U") -> dict:
    """v_n of the same points at two resolutions: {x: (coarse, fine, fine - coarse)}."""
    a = {r[x]: r["v_n"] for r in coarse if r.get("status") == "ok"}
    b = {r[x]: r["v_n"] for r in fine if r.get("status") == "ok"}
    return {str(k): [a[k], b[k], b[k] - a[k]] for k in sorted(set(a) & set(b))}
