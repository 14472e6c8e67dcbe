"""The GPU throughput benchmark runs end to end on Warp's CPU device (tiny sizes, no timing claims)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

pytest.importorskip("mujoco_warp")
pytest.importorskip("torch")

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "warp_throughput.py"
TINY = ["--robots", "bez1", "--worlds", "4", "--steps", "2", "--warmup", "1", "--device", "cpu"]


@pytest.fixture
def bench():
    spec = importlib.util.spec_from_file_location("warp_throughput", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_warp_throughput_writes_a_row_per_world_count(bench, tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert bench.main([*TINY, "--cpu-envs", "4", "--cpu-steps", "2", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["meta"]["device"] == "cpu" and data["meta"]["steps"] == 2
    (row,) = data["rows"]
    assert (row["robot"], row["worlds"]) == ("bez1", 4)
    assert row["env_steps_per_s"] > 0 and row["raw_steps_per_s"] > 0 and row["cpu_steps_per_s"] > 0
    assert row["env_device_mem_gib"] is None  # measured on CUDA only
    assert row["raw_overflow"] == 0
    assert "| bez1 | 4 |" in capsys.readouterr().out


def test_a_failing_raw_arm_keeps_the_env_figures(bench, tmp_path, monkeypatch, capsys):
    """An arm that fails (e.g. out of device memory) is recorded, and the env's result is kept."""

    def out_of_memory(*args, **kwargs):
        raise RuntimeError("Failed to allocate 15942549504 bytes on device 'cuda:0'")

    monkeypatch.setattr(bench, "bench_raw", out_of_memory)
    out = tmp_path / "bench.json"
    assert bench.main([*TINY, "--cpu-envs", "0", "--out", str(out)]) == 0
    (row,) = json.loads(out.read_text())["rows"]
    assert row["error"].startswith("raw: RuntimeError") and "Failed to allocate" in row["error"]
    assert row["env"]["steps_per_s"] > 0 and row["nconmax"] > 0
    assert "error: raw: RuntimeError" in capsys.readouterr().out
