"""Shared helpers of the bead benchmarks: load a scene, time the kernel after a warm-up."""

from __future__ import annotations

import datetime
import platform
from pathlib import Path

import swimhpc
from swimhpc.beads.run import integrate

SCENES = Path(__file__).resolve().parents[1] / "campaigns" / "scenes"


def scene(name: str, **overrides):
    return swimhpc.load_scene(SCENES / f"{name}.toml",
                              {k.replace("__", "."): v for k, v in overrides.items()})


def timed(sc, repeats: int = 1):
    """(samples, best kernel seconds, steps) after one compiling warm-up of 1 period."""
    warm = sc.replace({"numerics.periods": 1, "numerics.transient_periods": 0})
    integrate(warm)
    best, out = float("inf"), None
    for _ in range(repeats):
        samples, extras = integrate(sc)
        if extras["kernel_wall_s"] < best:
            best, out = extras["kernel_wall_s"], samples
    return out, best, extras["steps"]


def machine() -> str:
    return (f"{platform.node()}, {platform.processor() or platform.machine()}, "
            f"Python {platform.python_version()}, {datetime.date.today()}")
