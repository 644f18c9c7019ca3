"""Shared test set-up: a writable numba cache and the repository paths."""

from __future__ import annotations

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))

import pytest  # noqa: E402

SCENES = ROOT / "campaigns" / "scenes"


@pytest.fixture
def scenes_dir() -> Path:
    return SCENES


# ---- numba compile time by test (the suite's budget: most of its time is compiling) --------
# numba fires "numba:compile" only for a compile that missed the disk cache; the outermost
# event of a test's compiles is what it paid. `pytest --compile-report N` prints the N tests
# that compiled longest (CI asks for it next to --durations).
_COMPILES: dict[str, list] = {}
_CURRENT = {"test": None}


def pytest_addoption(parser):
    parser.addoption("--compile-report", type=int, default=0, metavar="N",
                     help="print the N tests that spent longest compiling numba kernels")


def pytest_configure(config):
    if not config.getoption("--compile-report"):
        return
    import time

    from numba.core import event

    class _Outermost(event.Listener):
        depth = 0

        def on_start(self, ev):
            self.depth += 1
            if self.depth == 1:
                self.t0 = time.perf_counter()

        def on_end(self, ev):
            self.depth -= 1
            if self.depth == 0:
                disp = ev.data["dispatcher"]
                _COMPILES.setdefault(_CURRENT["test"] or "<collection>", []).append(
                    (disp.py_func.__qualname__, time.perf_counter() - self.t0))

    event.register("numba:compile", _Outermost())


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    _CURRENT["test"] = item.nodeid
    yield
    _CURRENT["test"] = None


def pytest_terminal_summary(terminalreporter, config):
    n = config.getoption("--compile-report")
    if not n or not _COMPILES:
        return
    total = {t: sum(s for _, s in c) for t, c in _COMPILES.items()}
    tr = terminalreporter
    tr.section(f"numba compiles: {sum(len(c) for c in _COMPILES.values())} kernels, "
               f"{sum(total.values()):.0f} s in all; the {n} tests that compiled longest")
    for test in sorted(total, key=total.get, reverse=True)[:n]:
        kernels = {}
        for name, s in _COMPILES[test]:
            kernels[name] = kernels.get(name, 0.0) + s
        what = ", ".join(f"{k} {s:.1f} s" for k, s in sorted(kernels.items(),
                                                             key=lambda kv: -kv[1])[:4])
        tr.write_line(f"{total[test]:7.1f} s  {test}  ({what})")
