"""The frozen, pure-data Scene and its canonical JSON form and hash.

A :class:`Scene` holds every value in model units (SI input is converted on load by
:mod:`swimhpc.scene.units`); its ``units`` section keeps the SI scales of the model units so
that results can be reported in SI at the edges. The canonical JSON is sorted-key JSON of the
fully defaulted scene; :attr:`Scene.hash` is the first 16 hex digits of its SHA-256 (after
signac's job ids).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from typing import Any, Iterator, Mapping

SECTION_ORDER = ("units", "particle", "fluid", "shaking", "shear", "gravity", "effects", "model",
                 "numerics", "output", "two_drag")


@dataclass(frozen=True)
class Section(Mapping[str, Any]):
    """An immutable table of a scene: ``section["key"]`` or ``section.key``.

    ``items_`` is the table; a dict of it (built once, not part of equality or the hash)
    makes a lookup O(1): campaign workers read a few dozen values per task."""

    items_: tuple[tuple[str, Any], ...]
    _index: dict[str, Any] = field(init=False, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_index", dict(self.items_))

    @classmethod
    def of(cls, mapping: Mapping[str, Any]) -> "Section":
        return cls(tuple(sorted(mapping.items())))

    def __getitem__(self, key: str) -> Any:
        return self._index[key]

    def __contains__(self, key: object) -> bool:
        return key in self._index

    def get(self, key: str, default: Any = None) -> Any:
        return self._index.get(key, default)

    def __getattr__(self, key: str) -> Any:
        if key.startswith("__") or key in ("items_", "_index"):
            raise AttributeError(key)
        try:
            return self[key]
        except KeyError:
            raise AttributeError(key) from None

    def __iter__(self) -> Iterator[str]:
        return (k for k, _ in self.items_)

    def __len__(self) -> int:
        return len(self.items_)

    def to_dict(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.items_}


@dataclass(frozen=True)
class Scene:
    """One physical set-up, validated, in model units. Build it with :func:`swimhpc.load_scene`."""

    solver: str
    name: str
    description: str
    sections: tuple[tuple[str, Section], ...]
    _index: dict[str, Section] = field(init=False, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_index", dict(self.sections))
        for key, sec in self.sections:  # scene.particle: a plain attribute, not __getattr__
            if not hasattr(type(self), key):
                object.__setattr__(self, key, sec)

    def section(self, name: str) -> Section:
        return self._index[name]

    def __getattr__(self, key: str) -> Section:
        if key.startswith("__") or key in ("solver", "name", "description", "sections",
                                           "_index"):
            raise AttributeError(key)
        try:
            return self._index[key]
        except KeyError:
            raise AttributeError(key) from None

    def has(self, name: str) -> bool:
        return name in self._index

    def get(self, path: str, default: Any = None) -> Any:
        """Value at a dotted key path such as ``"particle.density"`` (``default`` if absent)."""
        head, _, tail = path.partition(".")
        if not tail:
            return getattr(self, head) if head in ("solver", "name", "description") else default
        if not self.has(head):
            return default
        return self.section(head).get(tail, default)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"solver": self.solver}
        if self.name:
            out["name"] = self.name
        if self.description:
            out["description"] = self.description
        for key, sec in self.sections:
            values = {k: v for k, v in sec.to_dict().items() if v is not None}
            if values:  # a left-out optional section (gravity with the effect off) stays out
                out[key] = values
        return out

    def canonical_json(self) -> str:
        """Sorted-key JSON of the physics (name and description excluded)."""
        data = self.to_dict()
        data.pop("name", None)
        data.pop("description", None)
        return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)

    @property
    def hash(self) -> str:
        return hashlib.sha256(self.canonical_json().encode()).hexdigest()[:16]

    def replace(self, overrides: Mapping[str, Any]) -> "Scene":
        """A new scene with dotted-key overrides applied (validated again)."""
        from swimhpc.scene.load import load_scene

        return load_scene(self.to_dict(), overrides)
