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


def _load_script(name):
    spec = importlib.util.spec_from_file_location(name, SCRIPT.parent / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def bench():
    return _load_script("warp_throughput")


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


def test_warp_precompile_writes_the_cubin_a_cuda_launch_would_look_up(tmp_path):
    """Launched modules are recorded with CUDA's block size and compiled where Warp's cache looks."""
    import warp as wp

    precompile = _load_script("warp_precompile")

    @wp.kernel(module="unique")
    def double(a: wp.array(dtype=float)):
        a[wp.tid()] = a[wp.tid()] * 2.0

    @wp.kernel(module="unique")
    def never_loaded(a: wp.array(dtype=float)):
        a[wp.tid()] = 0.0

    a = wp.ones(4, dtype=float, device="cpu")

    def run():
        wp.launch(double, dim=4, inputs=[a], block_dim=64, device="cpu")
        wp.launch(never_loaded, dim=0, inputs=[a], device="cpu")  # an empty grid loads nothing

    launched = precompile.record_launches(run)
    assert [(m, b) for m, b in launched.values()] == [(double.module, {64})]
    assert a.numpy().tolist() == [2.0] * 4  # the wrapped launch still ran
    assert wp.launch is not None and wp.launch.__name__ == "launch"  # restored

    cache = tmp_path / "cache"
    (cubin,) = precompile.compile_modules(launched, cache, arch=90)
    # the folder and file name Warp's Module.load uses for a 64-thread launch on an sm_90 device
    ident = double.module.get_module_identifier(64)
    expected = (
        cache / wp.config.version / ident / double.module._get_compile_output_name(None, 90, block_dim=64)
    )
    assert Path(cubin) == expected and expected.stat().st_size > 0
    assert list(expected.parent.glob("*.meta"))


def test_train_throughput_reports_training_beside_raw(tmp_path, capsys):
    bench = _load_script("train_throughput")
    out = tmp_path / "t.json"
    argv = ["--agents", "fastsac:cpu", "ppo:fast", "--envs", "4", "--steps", "64", "--raw-steps", "2", "--json", str(out)]
    assert bench.main(argv) == 0
    rows = json.loads(out.read_text())["rows"]
    assert [r["agent"] for r in rows] == ["fastsac:cpu", "ppo:fast"]
    assert all(r["raw_steps_per_s"] > 0 and r["train_steps_per_s"] > 0 for r in rows)
    assert "| fastsac:cpu |" in capsys.readouterr().out


def test_train_throughput_sums_runs_side_by_side(tmp_path, capsys):
    """--parallel N: N processes, one seed each, their env steps/s summed (the study's recipe)."""
    bench = _load_script("train_throughput")
    out = tmp_path / "p.json"
    argv = ["--agents", "crossq:cpu-rise", "--envs", "4", "--steps", "64", "--parallel", "2", "--json", str(out)]
    assert bench.main(argv) == 0
    (row,) = json.loads(out.read_text())["rows"]
    assert row["parallel"] == 2 and row["env_steps"] >= 128 and len(row["per_run_steps_per_s"]) == 2
    assert row["train_steps_per_s"] == sum(row["per_run_steps_per_s"])
    assert "| crossq:cpu-rise | 2 |" in capsys.readouterr().out
    from getup_bench.agents import get_agent

    assert bench.updates_of(get_agent("crossq"), "cpu-rise", 4, 2_000 + 400) == 100  # UTD 0.25 after the start
