"""Training curves from the seeds' selection checks (getup_bench.sweep.curves)."""

from __future__ import annotations

import json

import pytest

from getup_bench.sweep.curves import plot_selection_checks, selection_checks


def _seed(root, task, group, seed, checks, selected, lift_end=1200):
    group_dir = root / task / group
    (group_dir / f"seed-{seed}").mkdir(parents=True, exist_ok=True)
    hp = {"lift_share": 0.6, "lift_end": lift_end} if lift_end else {"lift_share": 0.0, "lift_end": 0}
    (group_dir / "run.json").write_text(json.dumps({"hyperparameters": hp}))
    selection = {"selected_steps": selected, "checks": [{"steps": s, "stood": n, "episodes": e} for s, n, e in checks]}
    (group_dir / f"seed-{seed}" / "train.json").write_text(json.dumps({"env_steps": checks[-1][0], "selection": selection}))


def test_checks_are_read_per_training_robot_and_filtered_by_group(tmp_path):
    loo = [(600, 30, 120), (1200, 60, 120), (1800, 90, 120)]
    _seed(tmp_path, "GetUp-LOO-Wolfgang-v2", "crossq-cpu-rise+x", 1, loo, 1800)
    # a resumed seed checks at other steps
    _seed(tmp_path, "GetUp-LOO-Wolfgang-v2", "crossq-cpu-rise+x", 2, [(600, 12, 120), (1300, 24, 120), (1800, 120, 120)], 1800)
    _seed(tmp_path, "GetUp-Bez1-v2", "crossq-cpu-rise", 1, [(100, 5, 20), (300, 20, 20)], 300, lift_end=0)
    _seed(tmp_path, "GetUp-Bez1-v2", "crossq-other", 1, [(100, 1, 20)], 100)
    (tmp_path / "GetUp-Nope-v2" / "g" / "seed-1").mkdir(parents=True)
    (tmp_path / "GetUp-Nope-v2" / "g" / "seed-1" / "train.json").write_text("{}")  # unknown task: skipped
    (tmp_path / "GetUp-Bez2-v2" / "g" / "seed-1").mkdir(parents=True)
    (tmp_path / "GetUp-Bez2-v2" / "g" / "seed-1" / "train.json").write_text(json.dumps({"env_steps": 5}))  # no checks

    every = selection_checks(tmp_path)
    assert sorted((c.task, c.group, c.seed) for c in every) == [
        ("GetUp-Bez1-v2", "crossq-cpu-rise", 1), ("GetUp-Bez1-v2", "crossq-other", 1),
        ("GetUp-LOO-Wolfgang-v2", "crossq-cpu-rise+x", 1), ("GetUp-LOO-Wolfgang-v2", "crossq-cpu-rise+x", 2),
    ]  # fmt: skip
    wanted = {("GetUp-LOO-Wolfgang-v2", "crossq", "cpu-rise+x"), ("GetUp-Bez1-v2", "crossq", "cpu-rise")}
    chosen = {(c.task, c.seed): c for c in selection_checks(tmp_path, wanted)}
    assert len(chosen) == 3
    loo1 = chosen[("GetUp-LOO-Wolfgang-v2", 1)]
    assert loo1.family == "loo" and loo1.k == 6 and loo1.per_robot == (100, 200, 300)
    assert loo1.stood == (0.25, 0.5, 0.75) and loo1.selected == 1800 and loo1.lift_end == 1200
    bez1 = chosen[("GetUp-Bez1-v2", 1)]
    assert bez1.family == "specialist" and bez1.k == 1 and bez1.per_robot == (100, 300) and bez1.lift_end is None

    png = plot_selection_checks(list(chosen.values()), "test")
    assert png.startswith(b"\x89PNG")


def test_nothing_to_plot_is_an_error(tmp_path):
    with pytest.raises(ValueError, match="no seed with selection checks"):
        plot_selection_checks(selection_checks(tmp_path), "empty")
