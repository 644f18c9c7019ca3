"""Cost model: predicted wall time of a task.

The a-priori estimate is ``overhead + rate * steps * cost_per_step`` where ``steps`` and
``cost_per_step`` (the sum of the active effects' work units) come from the assembled model.
Measured runtimes found in existing results refine it: per kernel key, the prediction is
scaled by the median ratio measured / a-priori of the tasks of that key already run.
"""

from __future__ import annotations

import statistics
from collections import defaultdict
from dataclasses import dataclass
from typing import Iterable

#: seconds per task that do not depend on the work (scene load, result write)
OVERHEAD_S = 5e-3
#: seconds per work unit (one step of one unit-cost effect) of a numba kernel
RATE_S = 1e-7


def a_priori(steps: int, cost_per_step: float) -> float:
    return OVERHEAD_S + RATE_S * max(int(steps), 1) * max(float(cost_per_step), 1.0)


@dataclass(frozen=True)
class Calibration:
    """Per kernel key: measured / a-priori ratio and how many runs it rests on."""

    ratios: dict[str, tuple[float, int]]

    def scale(self, key: str) -> float:
        return self.ratios.get(key, (1.0, 0))[0]

    @property
    def measured(self) -> int:
        return sum(n for _, n in self.ratios.values())


def calibrate(samples: Iterable[tuple[str, float, float]]) -> Calibration:
    """``samples``: (kernel key, a-priori seconds, measured seconds)."""
    by_key: dict[str, list[float]] = defaultdict(list)
    for key, predicted, measured in samples:
        if predicted > 0 and measured == measured and measured > 0:
            by_key[key].append(measured / predicted)
    return Calibration({k: (statistics.median(v), len(v)) for k, v in by_key.items()})
