"""The registry of solvers. Each solver declares itself in a light module (no numba import);
its runner is imported only when a scene of that solver runs."""

from __future__ import annotations

import importlib
from typing import Callable

from swimhpc.beads.declare import BEADS
from swimhpc.effects import SolverSpec
from swimhpc.errors import SceneError
from swimhpc.lbm.declare import LBM
from swimhpc.solvers.two_drag import TWO_DRAG

SOLVERS: dict[str, SolverSpec] = {s.name: s for s in (TWO_DRAG, BEADS, LBM)}


def solver_spec(name: str) -> SolverSpec:
    try:
        return SOLVERS[name]
    except KeyError:
        raise SceneError("solver", f"must be one of {', '.join(SOLVERS)}, got {name!r}") from None


def runner(name: str) -> Callable:
    module, _, func = solver_spec(name).runner.partition(":")
    return getattr(importlib.import_module(module), func)
