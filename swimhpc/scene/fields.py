"""Typed fields of scene sections: type checks, ranges and physical dimensions.

A :class:`Field` is pure data. ``dim`` holds the exponents of (mass, length, time) so that
:mod:`swimhpc.scene.units` can convert SI input into model units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from swimhpc.errors import SceneError


class _Required:
    def __repr__(self) -> str:  # pragma: no cover - repr only
        return "REQUIRED"


REQUIRED: Any = _Required()

_TYPE_NAMES = {float: "a number", int: "an integer", str: "a string", bool: "true or false",
               list: "a list of strings"}


@dataclass(frozen=True)
class Field:
    """One key of a scene section.

    ``default`` is :data:`REQUIRED` for a key that must be given and ``None`` for a key that
    is absent unless given. ``minimum``/``maximum`` are inclusive bounds; ``positive`` asks
    for a strictly positive value.
    """

    name: str
    type: type
    doc: str
    default: Any = None
    dim: tuple[int, int, int] = (0, 0, 0)
    positive: bool = False
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[Any, ...] | None = None

    def coerce(self, value: Any, path: str) -> Any:
        """Check ``value`` against the field; return it in canonical Python type."""
        kind = self.type
        if kind is float:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise SceneError(path, f"must be {_TYPE_NAMES[float]}, got {_show(value)}")
            value = float(value)
            if not math.isfinite(value):
                raise SceneError(path, f"must be finite, got {value!r}")
        elif kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise SceneError(path, f"must be {_TYPE_NAMES[int]}, got {_show(value)}")
        elif kind is bool:
            if not isinstance(value, bool):
                raise SceneError(path, f"must be {_TYPE_NAMES[bool]}, got {_show(value)}")
        elif kind is str:
            if not isinstance(value, str):
                raise SceneError(path, f"must be {_TYPE_NAMES[str]}, got {_show(value)}")
        elif kind is list:
            if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
                raise SceneError(path, f"must be {_TYPE_NAMES[list]}, got {_show(value)}")
            value = tuple(value)
        if self.choices is not None:
            items = value if kind is list else (value,)
            for item in items:
                if item not in self.choices:
                    allowed = ", ".join(repr(c) for c in self.choices)
                    raise SceneError(path, f"must be one of {allowed}, got {item!r}")
        if kind in (float, int):
            if self.positive and not value > 0:
                raise SceneError(path, f"must be > 0, got {value!r}")
            if self.minimum is not None and value < self.minimum:
                raise SceneError(path, f"must be >= {self.minimum!r}, got {value!r}")
            if self.maximum is not None and value > self.maximum:
                raise SceneError(path, f"must be <= {self.maximum!r}, got {value!r}")
        return value


def _show(value: Any) -> str:
    if isinstance(value, dict):
        return "a table"
    return f"{type(value).__name__} {value!r}"
