from __future__ import annotations

import os
from pathlib import Path

import pytest

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
UHG_DIR = SHARED / "robots" / "uhg"
FIGURES = SHARED / "reference" / "robot-figures.json"
PAPER_RESULTS = SHARED / "reference" / "paper-results.json"


@pytest.fixture(scope="session")
def uhg_dir() -> Path:
    if not (UHG_DIR / "scene_wolfgang.xml").exists():
        pytest.skip(f"upstream robot models not found at {UHG_DIR} (../shared/robots/uhg)")
    return UHG_DIR


@pytest.fixture(scope="session")
def robot_figures() -> dict:
    import json

    if not FIGURES.exists():
        pytest.skip(f"robot figures not found at {FIGURES}")
    return json.loads(FIGURES.read_text())


@pytest.fixture(autouse=True, scope="session")
def _isolated_cache(tmp_path_factory):
    """Tests use a cache of their own unless GETUP_BENCH_CACHE is set (CI reuses one per run)."""
    if "GETUP_BENCH_CACHE" not in os.environ:
        os.environ["GETUP_BENCH_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    yield
