"""Small campaigns for the tests of the campaign pipeline (imported by tests/unit and tests/mpi)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCENE = ROOT / "campaigns" / "scenes" / "two_drag.toml"
SWIMHPC = [sys.executable, "-m", "swimhpc.cli"]

SMALL = f"""
[campaign]
name = "small"
scene = "{SCENE}"

[set]
"effects.gravity" = true
"gravity.g" = 1.0

[axes.U]
derived = "U/v_s"
logspace = {{ start = 0.5, stop = 20.0, num = 6 }}

[axes.zeta2]
key = "two_drag.zeta2"
values = [2.0, 6.0, 10.0]

[output]
dir = "out"
"""


def write_campaign(folder: Path, text: str = SMALL, name: str = "c.toml") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text(text)
    return path


#: one toy task per value of the coordinate ``seconds`` (the shaking period, a toy task
#: function's seed), no sedimentation stage
TOY = """
[campaign]
name = "toy"
scene = "{scene}"
sedimentation = "never"
[axes.seconds]
key = "shaking.period"
values = {values}
[output]
dir = "out"
"""


def toy_plan(folder: Path, values=(1.0, 2.0, 3.0, 4.0)):
    """The plan of a toy campaign of ``len(values)`` tasks in ``folder``."""
    from swimhpc.campaign.plan import build_plan
    from swimhpc.campaign.spec import load_campaign

    path = write_campaign(folder, TOY.format(scene=SCENE, values=[float(v) for v in values]),
                          "toy.toml")
    return build_plan(load_campaign(path))


def cli(*args: str, env: dict | None = None, timeout: float = 300, cwd=None):
    full = dict(os.environ)
    full.update(env or {})
    return subprocess.run(SWIMHPC + list(args), capture_output=True, text=True, env=full,
                          timeout=timeout, cwd=cwd)


def cube_of(campaign: Path):
    import xarray as xr

    from swimhpc.campaign.spec import load_campaign
    from swimhpc.storage.cube import merge

    path = merge(load_campaign(campaign))
    with xr.open_dataset(path) as ds:
        return ds.load()


def assert_same_cube(a, b) -> None:
    import numpy as np

    for name in ("v_n", "v_s", "v_n_over_v_s", "Re", "St"):
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)
    assert (a["status"].values == b["status"].values).all()
    for d in a.dims:
        np.testing.assert_array_equal(a[d].values, b[d].values)
