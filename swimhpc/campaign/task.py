"""Tasks: one run of a scene, content-addressed.

``task_id`` is the first 16 hex digits of the SHA-256 of the canonical JSON of
(stage, canonical scene JSON, coordinates, solver version) — after signac's job ids. Planning
is therefore idempotent, resume is a set difference, and a solver version bump or a scene
change gives new ids, which marks old results stale instead of reusing them.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from typing import Any

STAGES = ("sedimentation", "shaking")


def task_id(stage: str, scene_json: str, coords: dict[str, Any], solver_version: str) -> str:
    text = json.dumps({"stage": stage, "scene": scene_json, "coords": coords,
                       "solver_version": solver_version}, sort_keys=True,
                      separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Task:
    """What a worker needs to run one task (plain data, picklable, JSON-able).

    ``scene_json`` is the scene with every axis applied except the run-time ones
    (``runtime_axes``: ``(axis, derived name, value)`` that need v_s from ``depends``).
    """

    id: str
    stage: str
    coords: tuple[tuple[str, Any], ...]
    scene_json: str
    runtime_axes: tuple[tuple[str, str, float], ...] = ()
    depends: tuple[str, ...] = ()
    predicted_s: float = 0.0
    key: str = ""

    def payload(self, v_s: float | None = None) -> dict[str, Any]:
        return {"id": self.id, "stage": self.stage, "coords": dict(self.coords),
                "scene_json": self.scene_json, "runtime_axes": list(self.runtime_axes),
                "v_s": v_s}

    def to_json(self) -> dict[str, Any]:
        return {"id": self.id, "stage": self.stage, "coords": dict(self.coords),
                "depends": list(self.depends), "predicted_s": self.predicted_s,
                "key": self.key}
