"""Borrowing kernels (swimhpc.compiled, "Borrowing kernels"; docs/beads.md, "Reference
counting"): ``njit(borrowing=True)`` compiles a kernel without numba's reference counting.

What is checked: the option reaches numba (a named tuple of arrays is passed in and out of a
call without a single incref or decref in the compiled code, where the default emits one pair
per array), a borrowing kernel that allocates is refused at compile time, and every kernel of
the bead solver's step is borrowing."""

from __future__ import annotations

import inspect
import re
from typing import NamedTuple

import numpy as np
import pytest

from swimhpc import compiled


class Pair(NamedTuple):
    a: np.ndarray
    b: np.ndarray


def _kernels(monkeypatch, borrowing: bool):
    """A callee taking a named tuple of arrays and its caller, compiled in memory (no disk
    cache: the LLVM IR of a cache-loaded function is not kept)."""
    monkeypatch.setattr(compiled, "FOLDER", None)

    @compiled.njit(borrowing=borrowing)
    def callee(p, i):
        p.a[i] += p.b[i]

    @compiled.njit(borrowing=borrowing)
    def caller(p, n):
        for i in range(n):
            callee(p, i)

    return caller


def _refcount_calls(dispatcher) -> int:
    ir = "\n".join(dispatcher.inspect_llvm().values())
    return len(re.findall(r"call[^\n]*@NRT_(?:incref|decref)", ir))


@pytest.mark.parametrize("borrowing", [False, True])
def test_borrowing_removes_the_reference_counts_of_tuple_arguments(monkeypatch, borrowing):
    caller = _kernels(monkeypatch, borrowing)
    p = Pair(np.zeros(4), np.arange(4.0))
    caller(p, 4)
    caller(p, 4)
    assert p.a.tolist() == [0.0, 2.0, 4.0, 6.0]          # same result either way
    calls = _refcount_calls(caller)
    if borrowing:
        assert calls == 0
    else:
        # numba's default: the arrays of the tuple argument are counted (if a numba version
        # ever prunes them itself, this test says the option is no longer needed)
        assert calls >= 4


def test_a_borrowing_kernel_that_allocates_is_refused(monkeypatch):
    monkeypatch.setattr(compiled, "FOLDER", None)

    @compiled.njit(borrowing=True)
    def allocates(n):
        return np.zeros(n).sum()

    with pytest.raises(Exception, match="NRT|Only accept returning"):
        allocates(3)


def test_njit_refuses_the_options_it_sets_itself():
    with pytest.raises(TypeError, match="cache and _nrt"):
        compiled.njit(_nrt=False)
    with pytest.raises(TypeError, match="cache and _nrt"):
        compiled.njit(cache=False)


def test_every_kernel_of_the_bead_step_is_borrowing():
    import numba

    from swimhpc.beads import graded_blocks, graded_history, kernels, memory

    seen = 0
    for module in (graded_blocks, graded_history, kernels, memory):
        for name, obj in vars(module).items():
            if not isinstance(obj, numba.core.registry.CPUDispatcher):
                continue
            if obj.py_func.__module__ != module.__name__:
                continue                        # imported from elsewhere
            opts = obj.targetoptions
            if opts.get("inline") == "always":
                continue                        # inlined into its caller: the caller's flags
            seen += 1
            where = f"{module.__name__}.{name} ({inspect.getsourcefile(obj.py_func)})"
            assert opts.get("_nrt", True) is False, where
    assert seen > 40
