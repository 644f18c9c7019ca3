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
