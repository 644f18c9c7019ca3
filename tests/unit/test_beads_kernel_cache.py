"""The disk-cacheable kernel modules generated per structure (kernels.cached_module)."""

from __future__ import annotations

from pathlib import Path

import numba

from swimhpc.beads import kernels

STRUCTURES = [
    kernels.Structure(3, True, 2, 0, True, False, True, True, True, True),
    kernels.Structure(0, False, 0, 0, False, False, False, False, False, True),
    kernels.Structure(1, True, 1, 2, True, True, True, True, True, True),
]


def test_generated_source_is_a_module_of_cached_kernels():
    for st in STRUCTURES:
        text = kernels.generated_source(st)
        compile(text, "<generated>", "exec")
        assert "@numba.njit(cache=True)\ndef run(" in text
        assert "@numba.njit\n" not in text
        assert repr(st) in text.splitlines()[0]


def test_cached_module_flags_are_module_constants(tmp_path, monkeypatch):
    monkeypatch.setenv(kernels.CACHE_ENV, str(tmp_path))
    st = kernels.Structure(2, False, 2, 0, True, False, True, True, True, True)
    mod = kernels.cached_module(st)          # importing compiles nothing (numba is lazy)
    assert mod.HYD == 2 and mod.BASSET is False and mod.EXPO
    assert isinstance(mod.run, numba.core.registry.CPUDispatcher)
    path = Path(mod.__file__)                # tmp_path, unless imported earlier in the session
    assert path.name.startswith("swimhpc_beads_kernel_") and path.read_text() == (
        kernels.generated_source(st))
    assert kernels.cached_module(st) is mod


def test_cache_can_be_switched_off(monkeypatch):
    monkeypatch.setenv(kernels.CACHE_ENV, "off")
    assert kernels.cache_dir() is None
    monkeypatch.delenv(kernels.CACHE_ENV)
    assert kernels.cache_dir() is not None
