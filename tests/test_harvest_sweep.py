"""tools/harvest_sweep.py: a sweep's finished seeds copied into the repository, once, never lost."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest


@pytest.fixture(scope="module")
def tool(load_script):
    return load_script("tools/harvest_sweep.py")


def _sweep(out: Path, seeds: str) -> None:
    f = out.parent / "one.toml"
    f.write_text('[[grid]]\ntasks = ["GetUp-Bez1-v0"]\n')
    argv = [sys.executable, "-m", "getup_bench", "sweep", str(f), "--agent", "zero", "--seeds", seeds,
            "--out", str(out), "--run-args=--eval-episodes 2 --no-progress", "--no-progress"]  # fmt: skip
    subprocess.run(argv, check=True, capture_output=True, timeout=300)


def test_copies_finished_seeds_once_and_suggests_the_submission(tool, tmp_path, capsys, monkeypatch):
    sweep, dest = tmp_path / "sweep", tmp_path / "dest"
    _sweep(sweep, "0")
    monkeypatch.setattr(tool.store, "all_entries", lambda d: [])
    assert tool.main([str(sweep), "--dest", str(dest)]) == 0
    group = dest / "GetUp-Bez1-v0" / "zero-default"
    assert sorted(p.name for p in (group / "seed-0").iterdir()) == ["eval.json", "policy.onnx", "train.json"]
    assert json.loads((group / "result.json").read_text())["summary"]["bez1"]["n_seeds"] == 1
    assert f"getup-bench submit {group / 'result.json'} --policies {group}" in capsys.readouterr().out
    # nothing new: nothing rewritten, no submission suggested
    stamp = (group / "result.json").stat().st_mtime_ns
    assert tool.main([str(sweep), "--dest", str(dest)]) == 0
    assert "0 file(s) new or changed" in capsys.readouterr().out and (group / "result.json").stat().st_mtime_ns == stamp
    # a second seed: the merged result grows, and the entry holding seed 0 alone is to be replaced
    _sweep(sweep, "0-1")
    entry = {"task": {"id": "GetUp-Bez1-v0"}, "agent": {"preset": "default"}, "seeds": [{"seed": 0}], "entry_id": "ab12cd34"}
    monkeypatch.setattr(tool.store, "all_entries", lambda d: [entry])
    assert tool.main([str(sweep), "--dest", str(dest)]) == 0
    assert "--replaces ab12cd34" in capsys.readouterr().out
    assert json.loads((group / "result.json").read_text())["summary"]["bez1"]["n_seeds"] == 2


def test_no_sweep_is_a_one_line_error(tool, tmp_path, capsys):
    assert tool.main([str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("harvest_sweep: no sweep in") and "\n" not in err


def test_submit_replaces_the_earlier_entry_and_verifies(tool, tmp_path, capsys, monkeypatch):
    from getup_bench.results import wiring

    sweep, dest, boards = tmp_path / "sweep", tmp_path / "dest", tmp_path / "lb"
    for family in tool.store.FAMILY_FILES:
        tool.store.save_board(boards, tool.store.empty_board(family))
    _sweep(sweep, "0")
    argv = [str(sweep), "--dest", str(dest), "--leaderboards", str(boards), "--submit", "me"]
    assert tool.main(argv) == 0
    first = capsys.readouterr().out
    assert "submitted " in first and "replaces" not in first and (boards / "README.md").exists()
    first_id = first.split("submitted ")[1].split()[0]
    _sweep(sweep, "0-1")
    seen = []

    def evaluate(policy, spec, robots, episodes):  # what the zero policy scored: nothing
        seen.append(robots)
        return {r: {"successes": 0, "episodes": 2} for r in robots}

    monkeypatch.setattr(wiring, "evaluate_policy", evaluate)
    assert tool.main([*argv, "--verify"]) == 0
    out = capsys.readouterr().out
    assert f"replaces {first_id}" in out and out.rstrip().endswith(": verified") and seen == [["bez1"], ["bez1"]]
    entries = tool.store.all_entries(boards)
    assert [(e["status"], len(e["seeds"])) for e in entries] == [("verified", 2)]  # the one-seed entry left
    assert tool.main([str(sweep), "--verify"]) == 2
    assert "--verify needs --submit NAME" in capsys.readouterr().err


def test_figure_draws_the_harvested_seeds_selection_checks(tool, tmp_path, capsys, monkeypatch):
    sweep, dest, png = tmp_path / "sweep", tmp_path / "dest", tmp_path / "img" / "checks.png"
    _sweep(sweep, "0")
    monkeypatch.setattr(tool.store, "all_entries", lambda d: [])
    assert tool.main([str(sweep), "--dest", str(dest), "--figure", str(png)]) == 0
    assert not png.exists()  # the zero agent's train.json has no selection checks
    train = sweep / "GetUp-Bez1-v0" / "zero-default" / "seed-0" / "train.json"
    checks = [{"steps": 10, "stood": 1, "episodes": 20}, {"steps": 20, "stood": 4, "episodes": 20}]
    train.write_text(json.dumps({**json.loads(train.read_text()), "selection": {"selected_steps": 20, "checks": checks}}))
    assert tool.main([str(sweep), "--dest", str(dest), "--figure", str(png)]) == 0
    assert f"wrote {png} (1 seeds)" in capsys.readouterr().out and png.read_bytes().startswith(b"\x89PNG")
