from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
UHG_DIR = SHARED / "robots" / "uhg"
FIGURES = SHARED / "reference" / "robot-figures.json"
PAPER_RESULTS = SHARED / "reference" / "paper-results.json"


def load_repo_script(relative: str):
    """A script of the repository (``tools/x.py``, ``benchmarks/y.py``) imported as a module."""
    path = REPO / relative
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def load_script():
    """:func:`load_repo_script`, for fixtures that load a tool."""
    return load_repo_script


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
