"""Property tests of the grid algebra (swimhpc.campaign.grid)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swimhpc.campaign import grid as g

values = st.lists(st.integers(-50, 50), min_size=1, max_size=6, unique=True)


@given(values, values, values)
def test_product_size_order_and_dims(a, b, c):
    p = g.product(g.axis("a", a), g.axis("b", b), g.axis("c", c))
    assert len(p) == len(a) * len(b) * len(c)
    assert p.dims == (("a",), ("b",), ("c",))
    # first factor varies slowest
    assert [dict(x)["a"] for x in p.points[: len(b) * len(c)]] == [a[0]] * (len(b) * len(c))
    assert len(set(p.points)) == len(p)
    coords = p.coords()
    assert [v[0] for v in coords["a"]] == sorted(a)


@given(values, values)
def test_product_is_associative(a, b):
    x = g.product(g.product(g.axis("a", a), g.axis("b", b)), g.axis("c", [1, 2]))
    y = g.product(g.axis("a", a), g.product(g.axis("b", b), g.axis("c", [1, 2])))
    assert x == y


@given(st.integers(1, 8), st.data())
def test_zip_pairs_elements(n, data):
    a = data.draw(st.lists(st.integers(), min_size=n, max_size=n, unique=True))
    b = data.draw(st.lists(st.integers(), min_size=n, max_size=n, unique=True))
    z = g.zipped(g.axis("a", a), g.axis("b", b))
    assert z.dims == (("a", "b"),)
    assert [(dict(p)["a"], dict(p)["b"]) for p in z.points] == list(zip(a, b))


def test_zip_rejects_unequal_lengths_and_reused_axes():
    with pytest.raises(g.GridError, match="equal lengths"):
        g.zipped(g.axis("a", [1, 2]), g.axis("b", [1]))
    with pytest.raises(g.GridError, match="used twice"):
        g.product(g.axis("a", [1]), g.axis("a", [2]))


@given(values, values, st.integers(-60, 60))
def test_filter_keeps_exactly_the_points_that_hold(a, b, threshold):
    p = g.product(g.axis("a", a), g.axis("b", b))
    f = g.filtered(p, [g.Filter("a", "<=", value=threshold)])
    assert set(f.points) == {q for q in p.points if dict(q)["a"] <= threshold}
    assert list(f.points) == [q for q in p.points if q in set(f.points)]  # order kept
    both = g.filtered(p, [g.Filter("a", "<", other="b", factor=2.0)])
    assert all(dict(q)["a"] < 2 * dict(q)["b"] for q in both.points)
    assert len(both) == sum(dict(q)["a"] < 2 * dict(q)["b"] for q in p.points)


@given(values, values, st.lists(st.tuples(st.integers(-60, 60), st.integers(-60, 60)),
                                max_size=5))
def test_extra_points_union_without_duplicates(a, b, extra):
    p = g.product(g.axis("a", a), g.axis("b", b))
    e = g.with_points(p, [{"a": x, "b": y} for x, y in extra])
    assert e.points[: len(p)] == p.points
    want = set(p.points) | {(("a", x), ("b", y)) for x, y in extra}
    assert set(e.points) == want and len(e) == len(want)


@given(st.floats(1e-3, 1e3), st.floats(1e-3, 1e3), st.integers(2, 30))
@settings(max_examples=50)
def test_logspace_and_linspace_endpoints(start, stop, num):
    if math.isclose(start, stop, rel_tol=1e-9):
        return
    lg = g.logspace(start, stop, num)
    assert len(lg) == num
    assert math.isclose(lg[0], start, rel_tol=1e-12) and math.isclose(lg[-1], stop,
                                                                      rel_tol=1e-12)
    ratios = [lg[i + 1] / lg[i] for i in range(num - 1)]
    assert max(ratios) == pytest.approx(min(ratios), rel=1e-9)
    ln = g.linspace(start, stop, num)
    assert math.isclose(ln[0], start) and math.isclose(ln[-1], stop, rel_tol=1e-12)


def test_values_of_rejects_bad_specs():
    with pytest.raises(g.GridError, match="exactly one"):
        g.values_of({"values": [1], "linspace": {"start": 0, "stop": 1, "num": 2}})
    with pytest.raises(g.GridError, match="start > 0"):
        g.values_of({"logspace": {"start": 0, "stop": 1, "num": 3}})
    with pytest.raises(g.GridError, match="repeat"):
        g.values_of({"values": [1, 1]})
    with pytest.raises(g.GridError, match="mixes types"):
        g.values_of({"values": [1, "a"]})
    with pytest.raises(g.GridError, match=r"\{start, stop, num\}"):
        g.values_of({"linspace": {"start": 0, "stop": 1}})


def test_filter_is_data_not_code():
    with pytest.raises(g.GridError, match="unknown op"):
        g.Filter("a", "__import__('os')", value=1)
    with pytest.raises(g.GridError, match="exactly one"):
        g.Filter("a", "<", value=1, other="b")
