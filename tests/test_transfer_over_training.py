"""tools/transfer_over_training.py: every kept model of a seed on its zero-shot robots, one-line errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from getup_bench.agents import get_agent
from getup_bench.agents.baselines import OnnxPolicy, ZeroPolicy
from getup_bench.tasks import get_spec

TASK = "GetUp-LOO-Sigmaban-v2"  # zero-shot robot: sigmaban


@pytest.fixture(scope="module")
def tool(load_script):
    return load_script("tools/transfer_over_training.py")


def _seed_dir(path, train: dict | list):
    path.mkdir(parents=True)
    (path / "train.json").write_text(json.dumps(train))
    return path


def test_each_check_is_evaluated_on_the_zero_shot_robots(tool, tmp_path, capsys):
    checks = [{"steps": 60, "stood": 1, "episodes": 3, "mean_return": 0.5}, {"steps": 120, "stood": 3, "episodes": 3}]
    seed = _seed_dir(tmp_path / "seed-1", {"env_steps": 120, "selection": {"selected_steps": 120, "checks": checks}})
    for steps in (120, 60):
        ZeroPolicy().export_onnx(seed / "checks" / f"policy-{steps}.onnx")
    (seed / "checks" / "notes.onnx").write_bytes(b"not a check")  # not policy-<steps>.onnx: ignored
    (tmp_path / "run.json").write_text(json.dumps({"hyperparameters": {"lift_end": 60}}))
    out, png = tmp_path / "transfer.json", tmp_path / "transfer.png"
    assert tool.main(["--task", TASK, "--out", str(out), "--figure", str(png), f"s1={seed}"]) == 0
    assert png.read_bytes().startswith(b"\x89PNG")
    data = json.loads(out.read_text())
    assert data["robots"] == data["zero_shot_robots"] == ["sigmaban"] and data["spec_hash"] == get_spec(TASK).hash
    row = data["rows"]["s1"]
    assert row["selected_steps"] == 120 and [m["steps"] for m in row["models"]] == [60, 120]
    assert row["training_checks"] == [{"steps": 60, "stood": 1, "episodes": 3}, {"steps": 120, "stood": 3, "episodes": 3}]
    assert all(m["kind"] == "check" and list(m["per_robot"]) == ["sigmaban"] for m in row["models"])
    assert all(m["per_robot"]["sigmaban"]["episodes"] == 100 for m in row["models"])
    assert all(m["per_robot"]["sigmaban"]["successes"] == 0 for m in row["models"])  # the zero policy
    table = capsys.readouterr().out
    assert "| s1 | 60 | check | 0 |  |" in table and "| s1 | 120 | check | 0 | yes |" in table
    assert row["lift_end"] == 60 and "| s1 | ≥ 60 | mean of 2 | 0 |  |" in table


def test_robot_names_may_have_spaces_around_the_commas(tool, tmp_path):
    seed = _seed_dir(tmp_path / "seed-1", {"env_steps": 60, "selection": {"selected_steps": 60}})
    ZeroPolicy().export_onnx(seed / "checks" / "policy-60.onnx")
    out = tmp_path / "transfer.json"
    assert tool.main(["--task", TASK, "--robots", " sigmaban , ", "--out", str(out), f"s1={seed}"]) == 0
    assert json.loads(out.read_text())["robots"] == ["sigmaban"]
    # any order names the robots in the task's order, so that rows added later line up with the header
    assert tool.main(["--task", TASK, "--robots", "wolfgang,bez1", "--out", str(out), f"s1={seed}"]) == 0
    assert json.loads(out.read_text())["robots"] == ["bez1", "wolfgang"]


def test_add_keeps_the_seeds_of_an_earlier_out(tool, tmp_path, capsys):
    for k in (1, 2):
        seed = _seed_dir(tmp_path / f"seed-{k}", {"env_steps": 60, "selection": {"selected_steps": 60}})
        ZeroPolicy().export_onnx(seed / "checks" / "policy-60.onnx")
    out, png = tmp_path / "transfer.json", tmp_path / "transfer.png"
    assert tool.main(["--task", TASK, "--out", str(out), "--add", f"s1={tmp_path / 'seed-1'}"]) == 0  # a first --out
    assert tool.main(["--task", TASK, "--out", str(out), "--add", "--figure", str(png), f"s2={tmp_path / 'seed-2'}"]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert list(rows) == ["s1", "s2"] and rows["s1"]["seed_dir"] == str(tmp_path / "seed-1")
    written = out.read_text()
    capsys.readouterr()
    for args, message in [
        (["--add", "s2=SEED"], "it already holds s2 (give the new seeds other labels)"),
        (["--add", "--robots", "all", "s3=SEED"], "not GetUp-LOO-Sigmaban-v2 on ['bez1', "),
        (["--add", "--task", "GetUp-LOO-Wolfgang-v2", "s3=SEED"], "it holds GetUp-LOO-Sigmaban-v2 on ['sigmaban'], not"),
    ]:
        argv = ["--task", TASK, "--out", str(out), *[a.replace("SEED", str(tmp_path / "seed-2")) for a in args]]
        if argv.count("--task") == 2:
            argv = argv[2:]
        assert tool.main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and "\n" not in err, err
    assert out.read_text() == written
    assert tool.main(["--task", TASK, "--add", f"s3={tmp_path / 'seed-2'}"]) == 2
    assert "--add keeps the seeds of an earlier --out: give --out too" in capsys.readouterr().err


def test_a_selected_model_from_before_the_kept_checks_is_added(tool, tmp_path):
    seed = _seed_dir(tmp_path / "seed-1", {"env_steps": 120, "selection": {"selected_steps": 40}})
    ZeroPolicy().export_onnx(seed / "checks" / "policy-120.onnx")  # resumed at 100 onto checks being kept
    ZeroPolicy().export_onnx(seed / "policy.onnx")
    (seed / "checkpoint.zip").write_bytes(b"the last check is this model")
    models, selection = tool.seed_models(seed)
    assert selection["selected_steps"] == 40 and [(m.steps, m.kind) for m in models] == [(40, "selected"), (120, "check")]


def test_a_folder_without_checks_gives_its_selected_policy_and_last_checkpoint(tool, tmp_path):
    seed = tmp_path / "seed-1"
    trained = get_agent("crossq").train(
        get_spec("GetUp-Sigmaban-v2"), 96, 0, seed, preset="fast", progress=False, train_bank_size=32
    )
    (seed / "train.json").write_text(json.dumps({"env_steps": 96, "selection": {"selected_steps": 48}}))
    ZeroPolicy().export_onnx(seed / "policy.onnx")
    out, export = tmp_path / "transfer.json", tmp_path / "exported"
    argv = ["--task", "GetUp-Sigmaban-v2", "--robots", "all", "--out", str(out), "--export", str(export), f"s1={seed}"]
    assert tool.main(argv) == 0
    data = json.loads(out.read_text())
    assert data["robots"] == ["sigmaban"] and data["zero_shot_robots"] == []
    models = data["rows"]["s1"]["models"]
    assert [(m["steps"], m["kind"], m["file"]) for m in models] == [
        (48, "selected", "policy.onnx"), (96, "final", "checkpoint.zip")
    ]
    obs = np.zeros((3, 27), dtype=np.float32)
    np.testing.assert_allclose(OnnxPolicy.load(export / "s1-96.onnx")(obs), trained(obs), atol=1e-5, rtol=0)


@pytest.mark.parametrize(
    "args, message",
    [
        (["s1=MISSING"], "MISSING: not a folder (give a run's seed-K folder)"),
        (["MISSING"], "MISSING: give each seed folder as LABEL=SEED_DIR"),
        (["--robots", "nao", "s1=EMPTY"], "--robots nao: not evaluation robots of GetUp-LOO-Sigmaban-v2"),
        (["s1=EMPTY"], "EMPTY: no models to evaluate"),
        (["--task", "GetUp-Sigmaban-v2", "s1=EMPTY"], "GetUp-Sigmaban-v2 has no zero-shot robots: name the robots"),
        (["s1=BAD"], "not an ONNX model"),
        (["s1=EMPTY", "s1=BAD"], "a LABEL is given twice"),
        (["s1=LIST"], "train.json is not a JSON object; give a finished or running seed folder"),
        (["--figure", "NOWHERE/f.png", "s1=CHECKS"], "--figure NOWHERE/f.png: its folder does not exist"),
    ],
)
def test_bad_input_is_one_line_before_any_evaluation(tool, tmp_path, capsys, args, message):
    _seed_dir(tmp_path / "EMPTY", {})
    (_seed_dir(tmp_path / "BAD", {}) / "checks").mkdir()
    (tmp_path / "BAD" / "checks" / "policy-60.onnx").write_bytes(b"garbage")
    ZeroPolicy().export_onnx(_seed_dir(tmp_path / "CHECKS", {}) / "checks" / "policy-60.onnx")
    _seed_dir(tmp_path / "LIST", [])
    out = tmp_path / "transfer.json"
    argv = [a.replace("MISSING", str(tmp_path / "MISSING")).replace("EMPTY", str(tmp_path / "EMPTY"))
            .replace("BAD", str(tmp_path / "BAD")).replace("CHECKS", str(tmp_path / "CHECKS")).replace("LIST", str(tmp_path / "LIST")) for a in args]  # fmt: skip
    assert tool.main(["--task", TASK, "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("transfer_over_training: ") and message in err and "\n" not in err
    assert not out.exists()


def test_the_mean_after_the_lift_counts_the_models_from_its_end_on(tool):
    models = [{"steps": s, "per_robot": {"wolfgang": {"success_rate": r}}} for s, r in ((50, 0.9), (100, 0.2), (150, 0.6))]
    n, mean = tool.after_lift({"lift_end": 100, "models": models}, ["wolfgang"])
    assert n == 2 and mean["wolfgang"] == pytest.approx(0.4)
    assert tool.after_lift({"lift_end": None, "models": models}, ["wolfgang"]) is None
    assert tool.after_lift({"models": models}, ["wolfgang"]) is None  # a row written before lift_end was kept
