"""Grid algebra: axes of values, products, zipped axes, extra points and filters.

Everything here is pure data. A :class:`Grid` is an ordered tuple of points (each a tuple of
``(axis, value)`` pairs) together with its *dims*: the groups of axes that become the
dimensions of the merged cube (a zipped group is one dimension carrying several coordinates).

* :func:`values_of` builds the values of one axis from ``values``, ``linspace`` or
  ``logspace`` specifications;
* :func:`axis` makes a one-axis grid, :func:`zipped` zips axes of equal length into one dim,
  :func:`product` is the Cartesian product (first factor varies slowest);
* :func:`with_points` adds extra points (duplicates dropped), :func:`filtered` keeps the
  points for which every filter holds. Filters are data (:class:`Filter`), never code.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

OPS = {"<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge,
       "==": operator.eq, "!=": operator.ne}

Point = tuple[tuple[str, Any], ...]


class GridError(ValueError):
    """A grid specification is inconsistent (the campaign loader adds the key path)."""


def _plain(value: Any) -> Any:
    """numpy scalars -> Python scalars, floats rounded to 15 significant digits (stable ids)."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        value = float(value)
        return float(f"{value:.15g}") if math.isfinite(value) else value
    return value


def linspace(start: float, stop: float, num: int) -> tuple[float, ...]:
    if num < 1:
        raise GridError(f"num must be >= 1, got {num}")
    return tuple(_plain(v) for v in np.linspace(float(start), float(stop), int(num)))


def logspace(start: float, stop: float, num: int) -> tuple[float, ...]:
    """``num`` values from ``start`` to ``stop`` (the values, not their exponents), both > 0."""
    if num < 1:
        raise GridError(f"num must be >= 1, got {num}")
    if not (start > 0 and stop > 0):
        raise GridError(f"logspace needs start > 0 and stop > 0, got {start}, {stop}")
    return tuple(_plain(v) for v in np.geomspace(float(start), float(stop), int(num)))


def values_of(spec: Mapping[str, Any]) -> tuple[Any, ...]:
    """Values of an axis from exactly one of ``values = [...]``, ``linspace`` or ``logspace``
    (each ``{start, stop, num}``)."""
    kinds = [k for k in ("values", "linspace", "logspace") if k in spec]
    if len(kinds) != 1:
        raise GridError("give exactly one of 'values', 'linspace', 'logspace'"
                        + (f" (got {', '.join(kinds)})" if kinds else ""))
    kind = kinds[0]
    if kind == "values":
        vals = spec["values"]
        if not isinstance(vals, (list, tuple)) or not vals:
            raise GridError("'values' must be a non-empty list")
        types = {type(_plain(v)) for v in vals}
        if types - {int, float} and len(types) > 1:
            raise GridError(f"'values' mixes types {sorted(t.__name__ for t in types)}")
        out = tuple(_plain(v) for v in vals)
    else:
        rng = spec[kind]
        if not isinstance(rng, Mapping) or set(rng) != {"start", "stop", "num"}:
            raise GridError(f"'{kind}' must be a table {{start, stop, num}}")
        if not isinstance(rng["num"], int) or isinstance(rng["num"], bool):
            raise GridError(f"'{kind}.num' must be an integer")
        for k in ("start", "stop"):
            if not isinstance(rng[k], (int, float)) or isinstance(rng[k], bool):
                raise GridError(f"'{kind}.{k}' must be a number")
        out = (linspace if kind == "linspace" else logspace)(rng["start"], rng["stop"],
                                                             rng["num"])
    if len(set(out)) != len(out):
        raise GridError(f"values repeat: {list(out)}")
    return out


@dataclass(frozen=True)
class Grid:
    """Points (ordered, unique) and the dims (groups of axis names) of the cube."""

    dims: tuple[tuple[str, ...], ...]
    points: tuple[Point, ...]

    @property
    def axes(self) -> tuple[str, ...]:
        return tuple(a for group in self.dims for a in group)

    def __len__(self) -> int:
        return len(self.points)

    def dicts(self) -> list[dict[str, Any]]:
        return [dict(p) for p in self.points]

    def coords(self) -> dict[str, tuple[tuple[Any, ...], ...]]:
        """Sorted unique value tuples of each dim (named by its first axis)."""
        return dict(self._coords)

    @cached_property
    def _coords(self) -> dict[str, tuple[tuple[Any, ...], ...]]:
        out = {}
        for group in self.dims:
            keys = {tuple(dict(p)[a] for a in group) for p in self.points}
            out[group[0]] = tuple(sorted(keys))
        return out


def axis(name: str, values: Sequence[Any]) -> Grid:
    values = tuple(_plain(v) for v in values)
    if len(set(values)) != len(values):
        raise GridError(f"axis {name!r}: values repeat")
    return Grid(((name,),), tuple(((name, v),) for v in values))


def zipped(*grids: Grid) -> Grid:
    """Zip one-dim grids of equal length into one dim (the first axis names it)."""
    if not grids:
        raise GridError("zip needs at least one axis")
    n = {len(g) for g in grids}
    if len(n) != 1:
        raise GridError("zipped axes must have equal lengths, got "
                        + ", ".join(f"{g.axes[0]}: {len(g)}" for g in grids))
    names = tuple(a for g in grids for a in g.axes)
    _check_disjoint(names)
    points = tuple(tuple(pair for g in grids for pair in g.points[i])
                   for i in range(len(grids[0])))
    return Grid((names,), _unique(points))


def product(*grids: Grid) -> Grid:
    """Cartesian product; the first factor varies slowest."""
    dims = tuple(d for g in grids for d in g.dims)
    _check_disjoint(tuple(a for d in dims for a in d))
    points: list[Point] = [()]
    for g in grids:
        points = [p + q for p in points for q in g.points]
    return Grid(dims, tuple(points))


def with_points(grid: Grid, extra: Iterable[Mapping[str, Any]]) -> Grid:
    """Add points given as ``{axis: value}`` for every axis of the grid."""
    axes = grid.axes
    points = list(grid.points)
    for i, pt in enumerate(extra):
        missing = [a for a in axes if a not in pt]
        unknown = [a for a in pt if a not in axes]
        if missing or unknown:
            raise GridError(f"extra point {i}: " + "; ".join(
                ([f"missing axes {missing}"] if missing else [])
                + ([f"unknown axes {unknown}"] if unknown else [])))
        points.append(tuple((a, _plain(pt[a])) for a in axes))
    return Grid(grid.dims, _unique(points))


@dataclass(frozen=True)
class Filter:
    """Keep a point when ``point[axis] op value`` (or ``op factor * point[other]``)."""

    axis: str
    op: str
    value: Any = None
    other: str | None = None
    factor: float = 1.0

    def __post_init__(self):
        if self.op not in OPS:
            raise GridError(f"unknown op {self.op!r}; one of {', '.join(OPS)}")
        if (self.value is None) == (self.other is None):
            raise GridError("a filter compares with exactly one of 'value' or 'other'")

    def holds(self, point: Mapping[str, Any]) -> bool:
        rhs = self.value if self.other is None else self.factor * point[self.other]
        return bool(OPS[self.op](point[self.axis], rhs))


def filtered(grid: Grid, filters: Sequence[Filter]) -> Grid:
    axes = set(grid.axes)
    for f in filters:
        for name in (f.axis, f.other):
            if name is not None and name not in axes:
                raise GridError(f"filter on unknown axis {name!r}")
    keep = tuple(p for p in grid.points if all(f.holds(dict(p)) for f in filters))
    return Grid(grid.dims, keep)


def _unique(points: Iterable[Point]) -> tuple[Point, ...]:
    return tuple(dict.fromkeys(points))


def _check_disjoint(names: tuple[str, ...]) -> None:
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise GridError(f"axes used twice: {dup}")
