"""Result files: construction, schema, consistency checks, summary, atomic round trip."""

from __future__ import annotations

import copy
import json

import pytest

from getup_bench import results as R
from getup_bench.results import wiring
from getup_bench.results.compare import compare_results
from getup_bench.tasks.spec import TaskSpec

ROBOTS = ("bez1", "op3_rot", "bez2", "bez3", "sigmaban", "wolfgang", "nugus")
LOO_WOLFGANG = TaskSpec(
    id="GetUp-LOO-Wolfgang-v0",
    family="loo",
    train_robots=tuple(r for r in ROBOTS if r != "wolfgang"),
    eval_robots=ROBOTS,
    zero_shot_robots=("wolfgang",),
)
BANKS = {r: f"{i:016x}" for i, r in enumerate(ROBOTS)}


def _per_robot(k: int) -> dict:
    return {
        r: {"success_rate": (k + i) / 100, "successes": k + i, "episodes": 100, "time_to_stand_mean_s": 1.5}
        for i, r in enumerate(ROBOTS)
    }


def make_result(spec: TaskSpec = LOO_WOLFGANG, seeds=(0, 1, 2)) -> dict:
    res = R.new_result(
        spec,
        agent="crossq",
        preset="paper",
        hyperparameters={"lr": 1e-3, "net": (512, 512)},
        backend="mujoco",
        device="cpu",
        banks={r: BANKS[r] for r in spec.eval_robots},
        git_commit=None,
    )
    for s in seeds:
        R.add_seed(res, s, _per_robot(10 * s + 40), env_steps=1000, wall_time_s=2.0, policy_path=f"p{s}.onnx")
    return R.finalize(res)


def test_new_result_is_valid_and_summarized():
    res = make_result()
    assert res["schema_version"] == R.SCHEMA_VERSION
    assert res["task"]["spec_hash"] == LOO_WOLFGANG.hash
    assert res["agent"]["hyperparameters"] == {"lr": 1e-3, "net": [512, 512]}
    assert res["versions"]["python"] and "getup_bench" in res["versions"]
    row = res["summary"]["wolfgang"]
    assert row["zero_shot"] is True and res["summary"]["bez1"]["zero_shot"] is False
    assert row["n_seeds"] == 3
    assert row["mean"] == pytest.approx((45 + 55 + 65) / 300)
    lo, hi = row["ci95"]
    assert 0 <= lo <= row["mean"] <= hi <= 1


def test_summary_reproduces_paper_ci_in_fractions():
    # Per-seed LOO-Bez1 zero-shot values (percent) from paper-results.json: CI 12.1-34.109 %.
    pct = [58.0, 19.0, 23.0, 6.0, 12.0, 13.0, 6.0, 18.0, 3.0, 43.0]
    row = R.summary_row([p / 100 for p in pct], zero_shot=True)
    assert row["mean"] == pytest.approx(0.201)
    assert row["sd"] == pytest.approx(0.17578, abs=1e-5)
    assert row["ci95"] == pytest.approx([0.121, 0.34109], abs=1e-5)


def test_single_seed_and_degenerate():
    res = make_result(seeds=(5,))
    assert res["summary"]["bez1"]["ci95"] is None and "one seed" in res["summary"]["bez1"]["note"]
    row = R.summary_row([0.5, 0.5], zero_shot=False)
    assert row["ci95"] == [0.5, 0.5]


def test_round_trip(tmp_path):
    res = make_result()
    path = R.write_result(tmp_path / "sub" / "result.json", res)
    assert R.load_result(path) == res
    assert not [p for p in path.parent.iterdir() if p.name != "result.json"]  # no temp files left


def _errors(obj) -> str:
    with pytest.raises(R.ResultError) as exc:
        R.validate_result(obj)
    assert "\n" not in str(exc.value)  # one line; every problem is in .problems
    return "\n".join(exc.value.problems)


def test_schema_errors_name_paths():
    res = make_result()
    bad = copy.deepcopy(res)
    bad["seeds"][1]["per_robot"]["bez2"]["success_rate"] = 55.0  # percent, not a fraction
    del bad["agent"]["name"]
    msg = _errors(bad)
    assert "seeds/1/per_robot/bez2/success_rate" in msg
    assert "agent: 'name' is a required property" in msg

    bad = copy.deepcopy(res)
    bad["surprise"] = 1
    assert "surprise" in _errors(bad)

    bad = copy.deepcopy(res)
    bad["task"]["spec_hash"] = None  # only reported rows may lack a spec hash
    assert "task/spec_hash" in _errors(bad)


def test_wrong_version_is_explicit():
    res = make_result()
    res["schema_version"] = 2
    assert "unsupported result schema_version 2" in _errors(res)


def test_consistency_errors():
    res = make_result()
    bad = copy.deepcopy(res)
    bad["seeds"][0]["per_robot"]["bez1"]["successes"] = 99
    assert "successes/episodes" in _errors(bad)

    bad = copy.deepcopy(res)
    bad["seeds"][0]["per_robot"]["bez1"]["successes"] = 200
    assert "successes 200 > episodes 100" in _errors(bad)

    bad = copy.deepcopy(res)
    bad["seeds"][1]["seed"] = 0
    assert "seed 0 appears twice" in _errors(bad)

    bad = copy.deepcopy(res)
    bad["summary"]["nugus"]["mean"] = 0.99
    assert "summary/nugus/mean" in _errors(bad)

    spec = TaskSpec(id="GetUp-Bez1-v0", family="specialist", train_robots=("bez1",), eval_robots=("bez1",))
    bad = R.new_result(spec, agent="zero", banks={"bez1": BANKS["bez1"]}, git_commit=None)
    R.add_seed(bad, 0, _per_robot(1))
    with pytest.raises(R.ResultError, match="is not an evaluation robot of GetUp-Bez1-v0"):
        R.finalize(bad)


def test_summary_must_match_the_seeds():
    res = make_result()
    bad = copy.deepcopy(res)
    bad["summary"]["bez3"]["sd"] = 0.001
    assert "summary/bez3/sd" in _errors(bad)
    bad = copy.deepcopy(res)
    del bad["summary"]["nugus"]
    assert "no row for 'nugus'" in _errors(bad)


def test_non_finite_numbers_are_refused(tmp_path):
    res = make_result()
    res["seeds"][0]["wall_time_s"] = float("inf")
    res["summary"]["bez1"]["ci95"] = [float("nan"), 0.5]
    msg = _errors(res)
    assert "seeds/0/wall_time_s: inf is not a finite number" in msg
    assert "summary/bez1/ci95/0: nan is not a finite number" in msg
    path = tmp_path / "nan.json"
    path.write_text(json.dumps(res))  # Python writes NaN/Infinity literals, which json.loads accepts
    with pytest.raises(R.ResultError, match="not a finite number"):
        R.load_result(path)


def test_compare_notes_what_differs_besides_the_method():
    a = make_result()
    b = copy.deepcopy(a)
    for s in b["seeds"]:
        del s["per_robot"]["nugus"]
        s["per_robot"]["bez1"] = dict(s["per_robot"]["bez1"], success_rate=0.1, successes=10)
    b["task"]["spec_hash"] = "0" * 16
    b["banks"]["bez2"] = "f" * 16
    b["banks"]["bez3"] = None
    R.summarize_result(b)
    c = compare_results(a, b)
    notes = "\n".join(c.notes)
    assert [r.robot for r in c.robots] == [r for r in ROBOTS if r != "nugus"]
    assert "not compared (only A evaluates them): nugus" in notes
    assert "same task id, different task definitions" in notes
    assert f"bez2: the results used different evaluation banks ({BANKS['bez2']} vs {'f' * 16})" in notes
    assert "bez3: a result records no evaluation bank hash" in notes
    # shown CIs come from the seeds, whatever the file's summary claims
    b["summary"]["bez1"]["ci95"] = [0.5, 0.6]
    assert compare_results(a, b).robots[0].ci95_b == [0.1, 0.1]
    other = copy.deepcopy(a)
    other["task"]["id"] = "GetUp-All-v0"
    assert "different tasks: A GetUp-LOO-Wolfgang-v0, B GetUp-All-v0" in "\n".join(
        compare_results(a, other).notes
    )
    v2 = copy.deepcopy(a)  # the v2-vs-v1 ablation: compared, and said to be across versions
    v2["task"].update(id="GetUp-LOO-Wolfgang-v2", semantics="v2")
    notes = "\n".join(compare_results(a, v2).notes)
    assert "different task versions: A v0, B v2" in notes and "never rank the two together" in notes


def test_load_rejects_truncated_and_oversized(tmp_path):
    text = json.dumps(make_result())
    p = tmp_path / "t.json"
    p.write_text(text[: len(text) // 2])
    with pytest.raises(R.ResultError, match="not valid JSON.*truncated"):
        R.load_result(p)
    p.write_text(text)
    with pytest.raises(R.ResultError, match="limit is 100 bytes"):
        R.load_result(p, max_bytes=100)
    p.write_text("[1, 2]")
    with pytest.raises(R.ResultError, match="JSON object"):
        R.load_result(p)
    with pytest.raises(R.ResultError, match="not found"):
        R.load_result(tmp_path / "missing.json")


def test_write_refuses_invalid(tmp_path):
    res = make_result()
    res["seeds"] = []
    with pytest.raises(R.ResultError, match="seeds"):
        R.write_result(tmp_path / "x.json", res)
    assert not list(tmp_path.iterdir())


def test_bank_hashes_go_through_wiring(monkeypatch):
    monkeypatch.setattr(wiring, "bank_hash", lambda spec, robot: f"{len(robot):016x}")
    res = R.new_result(LOO_WOLFGANG, agent="zero", git_commit=None)
    assert res["banks"]["op3_rot"] == f"{7:016x}" and set(res["banks"]) == set(ROBOTS)


def test_registry_tasks_build_valid_blocks():
    from getup_bench import tasks

    for tid in tasks.task_ids():
        spec = tasks.get_spec(tid)
        block = R.task_block(spec)
        assert block["spec_hash"] == spec.hash
        res = R.new_result(spec, agent="zero", banks={r: "0" * 16 for r in spec.eval_robots}, git_commit=None)
        R.add_seed(res, 0, {r: {"successes": 1, "episodes": 4} for r in spec.eval_robots})
        R.finalize(res)


def test_git_commit_marks_a_dirty_tree(tmp_path, monkeypatch):
    import subprocess

    from getup_bench.results import core

    calls = []

    def fake_run(cmd, **kw):
        calls.append(cmd)
        out = "a" * 40 if "rev-parse" in cmd else " M getup_bench/x.py\n"
        return subprocess.CompletedProcess(cmd, 0, stdout=out, stderr="")

    monkeypatch.setattr(core.subprocess, "run", fake_run)
    assert core.current_git_commit() == "a" * 40 + "-dirty"


def test_atomic_writes_get_the_usual_file_mode(tmp_path):
    import os

    from getup_bench._io import atomic_write_text

    mask = os.umask(0o022)
    try:
        path = atomic_write_text(tmp_path / "f.json", "{}")
    finally:
        os.umask(mask)
    assert oct(path.stat().st_mode & 0o777) == oct(0o644)
