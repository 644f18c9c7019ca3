"""Helpers of the bead validation tests."""

from __future__ import annotations

import math

import numpy as np
import pytest

import swimhpc
from swimhpc.beads.run import integrate


def sphere_of(scene) -> dict:
    p, f = scene.particle, scene.fluid
    a = p["bead_radius"]
    vol = 4.0 / 3.0 * math.pi * a ** 3
    return dict(m=p["density"] * vol, m_f=f["density"] * vol,
                zeta=6 * math.pi * f["viscosity"] * a, radius=a,
                nu=f["viscosity"] / f["density"])


def oscillation_fit(t, y, period, t0):
    """A and phi of v = A sin(wt + phi) from y(t) = -A/w cos(wt + phi) + line, t >= t0."""
    w = 2 * math.pi / period
    sel = t >= t0 - 1e-12
    X = np.stack([np.sin(w * t[sel]), np.cos(w * t[sel]), np.ones(sel.sum()), t[sel]], 1)
    a, b, *_ = np.linalg.lstsq(X, y[sel], rcond=None)[0]
    return w * math.hypot(a, b), math.atan2(w * a, -w * b)


@pytest.fixture
def bead_scene(scenes_dir):
    def make(**overrides):
        base = {"gravity.g": 0.0, "numerics.periods": 10, "numerics.transient_periods": 5,
                "output.samples_per_period": 200}
        base.update({k.replace("__", "."): v for k, v in overrides.items()})
        return swimhpc.load_scene(scenes_dir / "bead.toml", base)
    return make


@pytest.fixture
def run_samples():
    return lambda scene: integrate(scene)[0]
