"""The planner: campaign spec -> stages of tasks, the cube schema and the predicted cost.

For every grid point the planner applies the direct axes and the derived axes that do not
need v_s, validates the scene, and makes a ``shaking`` task. When an axis needs v_s
(``U/v_s``) — or ``campaign.sedimentation = "always"`` — it adds a ``sedimentation`` stage:
the U = 0 run (amplitude 0, asymmetry 0) of each distinct scene, on which the shaking tasks
of that scene depend. No I/O, no MPI.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from swimhpc.campaign import cost as cost_model
from swimhpc.campaign.axes import REGISTRY, DerivedAxisError, apply
from swimhpc.campaign.spec import CampaignSpec
from swimhpc.campaign.task import STAGES, Task, task_id
from swimhpc.errors import CampaignError, SceneError


@dataclass(frozen=True)
class PlannedScene:
    """A distinct scene of the plan: its canonical JSON, kernel key and a-priori cost."""

    json: str
    key: str
    predicted_s: float


@dataclass(frozen=True, eq=False)
class Plan:
    """The planned tasks, by column (one row per task: sedimentation first, then shaking in
    grid order). ``ids`` are the task ids as 64-bit integers (the 16 hex digits of
    :func:`~swimhpc.campaign.task.task_id`); ``stage_of`` indexes :data:`STAGES`; ``scene``
    indexes ``scenes``; ``dep`` is the row of the task's sedimentation run (or -1); ``cell``
    the cube index of a shaking task (-1 for sedimentation); ``point`` the grid point (for
    a sedimentation task: the first point that needs it); ``predicted`` the cost in s.
    :meth:`task` builds one :class:`Task`; :attr:`tasks` builds them all (small plans)."""

    spec: CampaignSpec
    ids: np.ndarray
    stage_of: np.ndarray
    scene: np.ndarray
    dep: np.ndarray
    cell: np.ndarray
    point: np.ndarray
    scenes: tuple[PlannedScene, ...]
    predicted: np.ndarray
    calibration: cost_model.Calibration
    runtime_axes: frozenset[str] = frozenset()

    def __len__(self) -> int:
        return len(self.ids)

    def hex(self, row: int) -> str:
        return f"{int(self.ids[row]):016x}"

    def coords(self, row: int) -> tuple[tuple[str, Any], ...]:
        point = self.spec.grid.point(int(self.point[row]))
        if self.stage_of[row] == SHAKING:
            return point
        return tuple((a, v) for a, v in point if a not in self.runtime_axes)

    def runtime(self, row: int, coords: tuple[tuple[str, Any], ...] | None = None
                ) -> tuple[tuple[str, str, float], ...]:
        """The run-time axes of ``row`` (``coords``: its :meth:`coords`, if at hand)."""
        if self.stage_of[row] != SHAKING:
            return ()
        return tuple((a, self.spec.axis(a).derived, v)
                     for a, v in (coords if coords is not None else self.coords(row))
                     if a in self.runtime_axes)

    def task(self, row: int) -> Task:
        row = int(row)
        sc = self.scenes[self.scene[row]]
        dep = int(self.dep[row])
        return Task(self.hex(row), STAGES[self.stage_of[row]], self.coords(row), sc.json,
                    self.runtime(row), (self.hex(dep),) if dep >= 0 else (),
                    float(self.predicted[row]), sc.key)

    def payload(self, row: int, v_s: float | None = None) -> dict[str, Any]:
        """What a worker needs to run the task of ``row`` (see :meth:`Task.payload`)."""
        row = int(row)
        coords = self.coords(row)
        return {"id": self.hex(row), "stage": STAGES[self.stage_of[row]],
                "coords": dict(coords), "scene_json": self.scenes[self.scene[row]].json,
                "runtime_axes": list(self.runtime(row, coords)), "v_s": v_s}

    @cached_property
    def tasks(self) -> tuple[Task, ...]:
        return tuple(self.task(i) for i in range(len(self)))

    @cached_property
    def cells(self) -> dict[str, tuple[int, ...]]:
        """shaking task id -> cube index"""
        rows = np.flatnonzero(self.stage_of == SHAKING)
        return {self.hex(i): tuple(int(c) for c in self.cell[i]) for i in rows}

    @property
    def by_id(self) -> dict[str, Task]:
        return {t.id: t for t in self.tasks}

    def stage_rows(self, name: str) -> np.ndarray:
        return np.flatnonzero(self.stage_of == STAGES.index(name))

    def stage(self, name: str) -> list[Task]:
        return [self.task(i) for i in self.stage_rows(name)]

    @cached_property
    def _sorted(self) -> tuple[np.ndarray, np.ndarray]:
        order = np.argsort(self.ids, kind="stable")
        return self.ids[order], order

    def rows_of(self, ids: np.ndarray) -> np.ndarray:
        """Plan row of each id (uint64), -1 where the id is not planned."""
        ids = np.asarray(ids, dtype=np.uint64)
        sorted_ids, order = self._sorted
        pos = np.searchsorted(sorted_ids, ids)
        pos = np.minimum(pos, max(len(sorted_ids) - 1, 0))
        hit = (sorted_ids[pos] == ids) if len(sorted_ids) else np.zeros(len(ids), bool)
        return np.where(hit, order[pos] if len(order) else -1, -1)

    def key_rank(self) -> np.ndarray:
        """Per row, the rank of its kernel key among the plan's sorted keys."""
        keys = sorted({s.key for s in self.scenes})
        rank = np.array([keys.index(s.key) for s in self.scenes], dtype=np.int64)
        return rank[self.scene] if len(self.scene) else np.zeros(0, np.int64)

    @property
    def dims(self) -> tuple[str, ...]:
        return tuple(group[0] for group in self.spec.grid.dims)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(v) for v in self.spec.grid.coords().values())

    def schema(self) -> dict[str, Any]:
        coords = {}
        for group, values in zip(self.spec.grid.dims, self.spec.grid.coords().values()):
            for i, a in enumerate(group):
                spec = self.spec.axis(a)
                coords[a] = {"dim": group[0], "values": [v[i] for v in values],
                             "sets": spec.key or f"{REGISTRY[spec.derived].target} "
                                                 f"(derived {spec.derived})"}
        return {"dims": dict(zip(self.dims, self.shape)), "coords": coords}

    def summary(self) -> dict[str, Any]:
        stages = {}
        for k, name in enumerate(STAGES):
            rows = self.stage_of == k
            if rows.any():
                stages[name] = {"tasks": int(rows.sum()),
                                "predicted_s": round(float(self.predicted[rows].sum()), 6),
                                "kernels": sorted({self.scenes[s].key
                                                   for s in np.unique(self.scene[rows])})}
        total = float(self.predicted.sum())
        return {"campaign": self.spec.name, "file": str(self.spec.path or ""),
                "output_dir": str(self.spec.outdir), "tasks": len(self),
                "stages": stages, "cube": self.schema(),
                "predicted_cpu_s": round(total, 6),
                "cost_model": ("a priori (steps x cost per step of the active effects)"
                               if not self.calibration.measured else
                               f"refined from {self.calibration.measured} measured runtimes")}


def plan_key(spec: CampaignSpec) -> str:
    """A hash of what a plan depends on: the campaign file, its scene, the package version
    and every registered solver's version (the key of the cached plan in the results folder)."""
    from swimhpc.scene.registry import SOLVERS
    from swimhpc.version import __version__

    text = json.dumps({"raw": spec.raw, "scene": spec.scene, "version": __version__,
                       "solvers": {k: v.version for k, v in SOLVERS.items()}},
                      sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


SEDIMENTATION, SHAKING = STAGES.index("sedimentation"), STAGES.index("shaking")
#: rows per block when the task ids are computed (bounds the memory of the id texts)
ID_BLOCK = 1 << 16


def build_plan(spec: CampaignSpec, measured: Any = None) -> Plan:
    """Expand the grid into tasks; ``measured`` (task id -> runtime s, or a pair of arrays
    (ids as uint64, runtimes)) refines the costs.

    Each distinct scene is built and validated once (one per combination of the values of
    the dims that change the scene; a run-time axis such as ``U/v_s`` does not); the task ids
    of all grid points are then computed by column, in blocks, with the same text and hash
    as :func:`~swimhpc.campaign.task.task_id`.
    """
    from swimhpc.effects import assemble
    from swimhpc.scene.load import load_scene
    from swimhpc.scene.registry import solver_spec

    base = dict(spec.scene)
    if not spec.series:
        base.setdefault("output", {})
        base["output"] = dict(base["output"], series=[])
    base_scene = load_scene(base)
    version = solver_spec(base_scene.solver).version
    grid = spec.grid
    needs_v_s = spec.sedimentation == "always" or any(
        a.derived and REGISTRY[a.derived].needs_v_s for a in spec.axes)
    runtime_axes = frozenset(a.name for a in spec.axes
                             if a.derived and REGISTRY[a.derived].needs_v_s)
    memo, first = _distinct_scenes(grid, runtime_axes)

    models: dict[str, tuple[str, float]] = {}

    def cost_of(scene) -> tuple[str, float]:
        h = scene.hash
        if h not in models:
            m = assemble(scene)
            models[h] = ("|".join(map(str, m.key)),
                         cost_model.a_priori(m.steps, m.cost_per_step))
        return models[h]

    scenes: dict[str, int] = {}  # canonical json -> index into the scene table
    table: list[PlannedScene] = []

    def scene_index(scene) -> int:
        js = scene.canonical_json()
        if js not in scenes:
            scenes[js] = len(table)
            table.append(PlannedScene(js, *cost_of(scene)))
        return scenes[js]

    shaking_scene = np.empty(len(first), dtype=np.int64)
    sed_of_memo = np.full(len(first), -1, dtype=np.int64)
    sed_ids: dict[str, int] = {}  # sedimentation id -> its row
    sed_rows: list[tuple[int, int, int]] = []  # (id, scene index, first grid point)
    for m, row in enumerate(first.tolist()):
        point = grid.point(row)
        direct = {spec.axis(a).key: v for a, v in point if spec.axis(a).key}
        derived = {a: (spec.axis(a).derived, v) for a, v in point if spec.axis(a).derived}
        scene = _scene_for(base_scene, direct, derived, point, spec)
        shaking_scene[m] = scene_index(scene)
        if needs_v_s:
            s0 = _checked(lambda: scene.replace({"shaking.amplitude": 0.0,
                                                 "shaking.asymmetry": 0.0}), point, spec)
            sid = task_id("sedimentation", s0.canonical_json(), {}, version)
            if sid not in sed_ids:
                sed_ids[sid] = len(sed_rows)
                sed_rows.append((int(sid, 16), scene_index(s0), row))
            sed_of_memo[m] = sed_ids[sid]
    n_sed, n = len(sed_rows), len(grid)
    ids = np.empty(n_sed + n, dtype=np.uint64)
    scene_col = np.empty(n_sed + n, dtype=np.int64)
    point = np.empty(n_sed + n, dtype=np.int64)
    if n_sed:
        ids[:n_sed], scene_col[:n_sed], point[:n_sed] = (np.array(c, dtype=t) for c, t in zip(
            zip(*sed_rows), (np.uint64, np.int64, np.int64)))
    scene_col[n_sed:] = shaking_scene[memo]
    point[n_sed:] = np.arange(n)
    ids[n_sed:] = _shaking_ids(grid, memo, [table[i].json for i in shaking_scene], version)
    stage = np.full(n_sed + n, SHAKING, dtype=np.int8)
    stage[:n_sed] = SEDIMENTATION
    dep = np.full(n_sed + n, -1, dtype=np.int64)
    if needs_v_s:
        dep[n_sed:] = sed_of_memo[memo]
    cell = np.full((n_sed + n, len(grid.dims)), -1, dtype=np.int64)
    cell[n_sed:] = grid.cells()
    apriori = np.array([s.predicted_s for s in table], dtype=float)[scene_col]
    plan = Plan(spec, ids, stage, scene_col, dep, cell, point, tuple(table), apriori,
                cost_model.Calibration({}), runtime_axes)
    calibration = _calibrate(plan, measured)
    if not calibration.measured:
        return plan
    keys = [s.key for s in table]
    scale = np.array([calibration.scale(k) for k in keys], dtype=float)[scene_col]
    return Plan(spec, ids, stage, scene_col, dep, cell, point, tuple(table), apriori * scale,
                calibration, runtime_axes)


def _distinct_scenes(grid, runtime_axes: frozenset[str]) -> tuple[np.ndarray, np.ndarray]:
    """(memo per grid point, first point of each memo), memos numbered in order of first
    appearance. Points that differ only in run-time axes share a memo (one scene)."""
    from swimhpc.campaign.grid import _row_keys

    cols = [d for d, group in enumerate(grid.dims) if any(a not in runtime_axes
                                                          for a in group)]
    n = len(grid)
    if not cols or not n:
        return np.zeros(n, dtype=np.int64), np.zeros(min(n, 1), dtype=np.int64)
    sizes = [len(grid.values[d]) for d in cols]
    sub = grid.index[:, cols]
    if math.prod(sizes) < 2**62:
        _, first, inverse = np.unique(_row_keys(sub, sizes), return_index=True,
                                      return_inverse=True)
    else:
        _, first, inverse = np.unique(sub, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return rank[inverse.reshape(-1)], first[order]


def _shaking_ids(grid, memo: np.ndarray, scene_jsons: list[str], version: str) -> np.ndarray:
    """The ids of the shaking tasks: :func:`task_id` of every point, computed by column."""
    names = sorted(grid.axes)
    encoded = []  # per axis (sorted), the '"axis":value' text of each value of its dim
    for a in names:
        d, k = grid.dim_of(a)
        encoded.append((d, np.array([json.dumps({a: v[k]}, sort_keys=True,
                                                separators=(",", ":"), allow_nan=False)[1:-1]
                                     for v in grid.values[d]], dtype=object)))
    tails = np.array(['},"scene":' + json.dumps(js) + ',"solver_version":'
                      + json.dumps(version) + ',"stage":"shaking"}' for js in scene_jsons],
                     dtype=object)
    out = np.empty(len(grid), dtype=np.uint64)
    sha = hashlib.sha256
    for lo in range(0, len(grid), ID_BLOCK):
        hi = min(lo + ID_BLOCK, len(grid))
        idx = grid.index[lo:hi]
        cols = [enc[idx[:, d]] for d, enc in encoded]
        tail = tails[memo[lo:hi]]
        out[lo:hi] = [int.from_bytes(sha(('{"coords":{' + ",".join(parts) + t).encode())
                                     .digest()[:8], "big")
                      for *parts, t in zip(*cols, tail)]
    return out


def _calibrate(plan: Plan, measured: Any) -> cost_model.Calibration:
    """Per kernel key, the median measured / a-priori ratio of the planned tasks measured."""
    if measured is None or not len(measured):
        return cost_model.Calibration({})
    if isinstance(measured, dict):
        ids = np.array([int(t, 16) for t in measured], dtype=np.uint64)
        runtime = np.array(list(measured.values()), dtype=float)
    else:
        ids, runtime = (np.asarray(measured[0], dtype=np.uint64),
                        np.asarray(measured[1], dtype=float))
    rows = plan.rows_of(ids)
    ok = (rows >= 0) & np.isfinite(runtime) & (runtime > 0)
    rows, runtime = rows[ok], runtime[ok]
    keys = [s.key for s in plan.scenes]
    ratios: dict[str, tuple[float, int]] = {}
    scene = plan.scene[rows]
    predicted = plan.predicted[rows]
    for key in sorted(set(keys)):
        members = [i for i, k in enumerate(keys) if k == key]
        sel = np.isin(scene, members) & (predicted > 0)
        if sel.any():
            ratios[key] = (float(np.median(runtime[sel] / predicted[sel])), int(sel.sum()))
    return cost_model.Calibration(ratios)


def _checked(make, point, spec: CampaignSpec):
    try:
        return make()
    except (SceneError, DerivedAxisError) as exc:
        where = ", ".join(f"{a} = {v!r}" for a, v in point)
        path = getattr(exc, "path", None)
        axes = [a for a, _ in point]
        raise CampaignError(f"axes.{axes[0]}" if len(axes) == 1 else "axes",
                            f"at {where}: " + (f"{path}: {exc.reason}" if path else str(exc)),
                            str(spec.path or "<campaign>")) from None


def _scene_for(base_scene, direct, derived, point, spec):
    return _checked(lambda: apply(base_scene.replace(direct) if direct else base_scene,
                                  derived, runtime=False), point, spec)


def to_json(plan: Plan) -> str:
    return json.dumps(plan.summary(), indent=2, default=str)


def resolve_scene(payload: dict[str, Any], planned=None):
    """The scene a worker runs: the planned scene (``planned``, else parsed from the
    payload's ``scene_json``) plus the run-time (v_s) axes."""
    from swimhpc.scene.load import load_scene

    scene = planned if planned is not None else load_scene(json.loads(payload["scene_json"]))
    runtime = {a: (d, v) for a, d, v in payload.get("runtime_axes", ())}
    return apply(scene, runtime, payload.get("v_s"), runtime=True) if runtime else scene


def ordered(plan: Plan, rows: np.ndarray) -> np.ndarray:
    """``rows`` in run order: longest predicted first, at the granularity of factor-2 cost
    bins; within a bin, tasks of the same kernel key back to back (numba specializations stay
    hot), then the tasks of one scene together (a worker loads it once), then by id."""
    rows = np.asarray(rows, dtype=np.int64)
    pred = plan.predicted[rows]
    cost_bin = -np.floor(np.log2(np.maximum(pred, 1e-9)))
    return rows[np.lexsort((plan.ids[rows], plan.scene[rows], -pred, plan.key_rank()[rows],
                            cost_bin))]
