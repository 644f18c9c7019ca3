"""Zero crossings of v_n / |v_s|: where the shaking outweighs gravity.

Along one axis the crossing is interpolated linearly between the two grid points where the
sign changes (in log of the axis when its values are all positive and geometrically spaced).
"""

from __future__ import annotations

import numpy as np


def is_log_axis(x: np.ndarray) -> bool:
    x = np.asarray(x, dtype=float)
    if len(x) < 3 or np.any(x <= 0):
        return False
    r = x[1:] / x[:-1]
    return bool(np.allclose(r, r[0], rtol=1e-6) and not np.isclose(r[0], 1.0))


def crossings(x: np.ndarray, y: np.ndarray) -> list[float]:
    """All interpolated zeros of y(x) (NaN points skipped; exact zeros included once)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    u = np.log(x) if is_log_axis(x) else x
    out = []
    for i in range(len(x) - 1):
        a, b = y[i], y[i + 1]
        if a == 0.0:
            out.append(float(x[i]))
        elif a * b < 0:
            t = u[i] - a * (u[i + 1] - u[i]) / (b - a)
            out.append(float(np.exp(t) if u is not x else t))
    if len(y) and y[-1] == 0.0:
        out.append(float(x[-1]))
    return out


def crossing_table(cube, along: str, var: str = "v_n_over_v_s") -> list[dict]:
    """One row per crossing along ``along`` for every combination of the other dims."""
    da = cube[var]
    others = [d for d in da.dims if d != along]
    rows = []
    if not others:
        for c in crossings(cube[along].values, da.values):
            rows.append({along: c})
        return rows
    stacked = da.stack(_cell=others)
    for i in range(stacked.sizes["_cell"]):
        line = stacked.isel(_cell=i)
        labels = {d: line[d].item() for d in others}
        for c in crossings(cube[along].values, line.transpose(along).values):
            rows.append({**labels, along: c})
    return rows
