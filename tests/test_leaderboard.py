"""Leaderboards: paper import, submit (checks, refusals, concurrency), verify, compare, render."""

from __future__ import annotations

import json
import multiprocessing
import shutil
from pathlib import Path

import numpy as np
import pytest

from getup_bench import results as R
from getup_bench import tasks
from getup_bench.cli import main
from getup_bench.leaderboard import render, store, tables
from getup_bench.leaderboard.onnx_policy import PolicyError, check_onnx
from getup_bench.leaderboard.paper import RELEASED_SUBMITTER, SUBMITTER, import_paper, paper_results
from getup_bench.leaderboard.submit import SubmissionError, submit
from getup_bench.results import wiring

PAPER = Path(__file__).resolve().parents[2] / "shared" / "reference" / "paper-results.json"
TASK = "GetUp-LOO-Wolfgang-v1"
FIVE = (0.5, 0.6, 0.7, 0.55, 0.65)  # rates of a rankable (five-seed) result


@pytest.fixture(scope="module")
def _imported(tmp_path_factory) -> Path:
    if not PAPER.exists():
        pytest.skip("paper-results.json not available")
    d = tmp_path_factory.mktemp("paper") / "lb"
    import_paper(d, PAPER)
    return d


@pytest.fixture
def board(_imported, tmp_path) -> Path:
    """A fresh copy of leaderboards holding only the paper's reported rows."""
    return Path(shutil.copytree(_imported, tmp_path / "lb"))


def snapshot(d: Path) -> dict[str, bytes]:
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def make_result(
    path: Path, rates=FIVE, task: str = TASK, created: str | None = None, episodes: int = 100
) -> Path:
    spec = tasks.get_spec(task)
    res = R.new_result(spec, agent="crossq", preset="test", hyperparameters={"lr": 1e-3}, backend="mujoco",
                       device="cpu", git_commit=None, created=created)  # fmt: skip
    for i, rate in enumerate(rates):
        k = round(rate * episodes)
        per = {r: {"successes": k, "episodes": episodes, "time_to_stand_mean_s": 1.0} for r in spec.eval_robots}
        R.add_seed(res, i, per, env_steps=10, wall_time_s=1.0, policy_path=f"seed{i}.onnx")
    R.write_result(path, R.finalize(res))
    return path


def tiny_onnx(
    path: Path, in_dim: int = 27, out_dim: int = 5, declared_out: int | None = None, nan: bool = False
) -> Path:
    """A linear-tanh policy; ``declared_out`` declares another output width than it computes,
    ``nan`` makes every action 0/0."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    w = numpy_helper.from_array(
        np.random.default_rng(0).normal(0, 0.1, (in_dim, out_dim)).astype(np.float32), "W"
    )
    nodes = [helper.make_node("MatMul", ["obs", "W"], ["h"]), helper.make_node("Tanh", ["h"], ["t"])]
    if nan:
        nodes += [helper.make_node("Sub", ["t", "t"], ["z"]), helper.make_node("Div", ["z", "z"], ["actions"])]
    else:
        nodes += [helper.make_node("Identity", ["t"], ["actions"])]
    graph = helper.make_graph(
        nodes,
        "policy",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["N", in_dim])],
        [helper.make_tensor_value_info("actions", TensorProto.FLOAT, ["N", declared_out or out_dim])],
        [w],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    onnx.save(model, path)
    return path


# --- paper rows -------------------------------------------------------------------------------


def test_import_paper_reproduces_paper_numbers(board):
    paper = json.loads(PAPER.read_text())
    loo = store.load_board(board, "loo")
    assert len(loo["entries"]) == 7 and all(e["status"] == "reported" for e in loo["entries"])
    e = next(e for e in loo["entries"] if e["task"]["id"] == "GetUp-LOO-Bez1-v1")
    assert e["task"]["semantics"] == "v1" and e["rank"] is None and not e["standing"]["ranked"]
    assert e["task"]["spec_hash"] is None and all(v is None for v in e["banks"].values())
    assert "upstream" in e["reported"]["note"]
    cell = paper["loo"]["bez1"]["bez1"]
    assert e["score"]["mean"] == pytest.approx(cell["mean"] / 100)
    assert e["score"]["ci95"] == pytest.approx([v / 100 for v in cell["ci95_bca"]], abs=1e-5)
    scale = store.load_board(board, "scale")
    assert len(scale["entries"]) == 14
    k4 = next(e for e in scale["entries"] if e["task"]["id"] == "GetUp-Scale-Wolfgang-k4-v1")
    assert k4["summary"]["wolfgang"]["mean"] == pytest.approx(0.858)
    assert k4["score"]["metric"] == "target" and k4["score"]["robots"] == ["wolfgang"]
    before = snapshot(board)
    import_paper(board, PAPER)  # regenerating is byte-identical
    assert snapshot(board) == before


def test_leaderboard_p_values_match_paper(board, capsys):
    paper = json.loads(PAPER.read_text())
    assert main(["leaderboard", "loo", "--leaderboards", str(board), "--format", "json"]) == 0
    rows = {r["task"]: r for r in json.loads(capsys.readouterr().out)}
    for robot, tok in (("bez1", "Bez1"), ("wolfgang", "Wolfgang"), ("nugus", "Nugus")):
        row = rows[f"GetUp-LOO-{tok}-v1"]
        assert row["p_vs_specialist"] == pytest.approx(paper["loo"][robot][robot]["welch_p_vs_specialist"])
    assert main(["leaderboard", "GetUp-LOO-Bez1-v1", "--leaderboards", str(board)]) == 0
    out = capsys.readouterr().out
    assert "20.1" in out and "12.1–34.1" in out and "0.0039*" in out
    assert main(["leaderboard", "GetUp-Nope-v0", "--leaderboards", str(board)]) == 2


def test_a_missing_leaderboard_folder_is_an_error_not_empty_boards(board, tmp_path, capsys):
    """A mistyped --leaderboards must not show empty boards (or "no entry") as if it were read."""
    missing = tmp_path / "leaderbords"
    res = make_result(tmp_path / "r.json")
    for argv in (["leaderboard", "all"], ["leaderboard", "render"], ["compare", str(res), "abcdef12"]):
        assert main([*argv, "--leaderboards", str(missing)]) == 2, argv
        err = capsys.readouterr().err
        assert f"leaderboard folder {missing} does not exist" in err and "--leaderboards" in err, err
        assert not missing.exists()
    empty = tmp_path / "new-board"
    empty.mkdir()
    assert main(["leaderboard", "all", "--leaderboards", str(empty)]) == 0  # an empty board is fine
    assert "(no entries)" in capsys.readouterr().out


# --- submit -----------------------------------------------------------------------------------


def test_submit_round_trip_and_compare(board, tmp_path, capsys):
    res = make_result(tmp_path / "r.json")
    assert (
        main(["submit", str(res), "--name", "me", "--url", "https://x.org", "--leaderboards", str(board)])
        == 0
    )
    out = capsys.readouterr().out
    eid = out.split()[1]
    _, entry = store.find_entry(board, eid)
    assert entry["status"] == "submitted" and entry["submitter"] == {"name": "me", "url": "https://x.org"}
    assert entry["task"]["spec_hash"] == tasks.get_spec(TASK).hash
    assert (board / "README.md").read_text().count(eid[:8]) == 1
    loo = store.load_board(board, "loo")
    ranks = {e["status"]: e["rank"] for e in loo["entries"] if e["task"]["id"] == TASK}
    assert ranks == {"submitted": 1, "reported": None}  # the paper's row is never ranked against it
    # compare the submission with the reported LOO-Wolfgang row (entry id) and a file
    reported = next(e for e in loo["entries"] if e["task"]["id"] == TASK and e["status"] == "reported")
    assert main(["compare", str(res), reported["entry_id"], "--leaderboards", str(board)]) == 0
    out = capsys.readouterr().out
    assert "wolfgang (zero-shot A) (zero-shot B)" in out and "reported (paper) row" in out
    assert main(["compare", str(res), str(res), "--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert len(data["robots"]) == 7 and data["robots"][0]["diff"] == 0.0


def test_compare_without_common_robots_fails(tmp_path, capsys):
    a = make_result(tmp_path / "a.json", task="GetUp-Bez1-v1")
    b = make_result(tmp_path / "b.json", task="GetUp-Nugus-v1")
    assert main(["compare", str(a), str(b)]) == 2
    assert "no robot is evaluated in both" in capsys.readouterr().err


def _refused(board: Path, argv: list[str], capsys, expect: str) -> None:
    before = snapshot(board)
    assert main(["submit", *argv, "--leaderboards", str(board)]) == 2
    err = capsys.readouterr().err
    assert "submission refused" in err and expect in err, err
    assert snapshot(board) == before


def test_refused_submissions_change_nothing(board, tmp_path, capsys):
    good = make_result(tmp_path / "good.json", created="2026-01-01T00:00:00Z")
    text = good.read_text()
    obj = json.loads(text)

    bad = tmp_path / "bad.json"
    bad.write_text("{ this is not json")
    _refused(board, [str(bad)], capsys, "not valid JSON")

    bad.write_text(text[: len(text) // 3])
    _refused(board, [str(bad)], capsys, "truncated")

    bad.write_text(json.dumps(obj | {"schema_version": 99}))
    _refused(board, [str(bad)], capsys, "unsupported result schema_version 99")

    del obj["seeds"][0]["per_robot"]["bez1"]["episodes"]
    bad.write_text(json.dumps(obj))
    _refused(board, [str(bad)], capsys, "seeds/0/per_robot/bez1: 'episodes' is a required property")

    obj = json.loads(text)
    obj["task"]["spec_hash"] = "0123456789abcdef"
    bad.write_text(json.dumps(obj))
    _refused(board, [str(bad)], capsys, "task spec hash mismatch")

    obj = json.loads(text)
    obj["banks"]["nugus"] = "f" * 16
    bad.write_text(json.dumps(obj))
    _refused(board, [str(bad)], capsys, "banks/nugus: bank hash mismatch")

    obj = json.loads(text)
    obj["task"]["id"] = "GetUp-LOO-Robby-v1"
    bad.write_text(json.dumps(obj))
    _refused(board, [str(bad)], capsys, "unknown task id")

    bad.write_text(text + " " * (R.MAX_RESULT_BYTES + 1 - len(text)))
    _refused(board, [str(bad)], capsys, f"the limit is {R.MAX_RESULT_BYTES} bytes")

    _refused(board, [str(tmp_path / "missing.json")], capsys, "not found")

    wrong = tiny_onnx(tmp_path / "seed0.onnx", in_dim=26)
    _refused(board, [str(good), "--policy", str(wrong)], capsys, "expected [N, 27]")

    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"\x80\x04not a model")
    _refused(board, [str(good), "--policy", str(junk), "--policy-seed", "0"], capsys, "not an ONNX model")

    assert main(["submit", str(good), "--leaderboards", str(board), "--no-render"]) == 0
    capsys.readouterr()
    _refused(board, [str(good)], capsys, "duplicate")


def test_oversized_onnx_refused(board, tmp_path):
    good = make_result(tmp_path / "r.json", rates=(0.4,))
    onnx_path = tiny_onnx(tmp_path / "p.onnx")
    before = snapshot(board)
    with pytest.raises(SubmissionError, match="limit is 100 bytes"):
        submit(good, board, name="x", policy_path=onnx_path, max_onnx_bytes=100, render=False)
    assert snapshot(board) == before


def test_onnx_checks(tmp_path):
    data = tiny_onnx(tmp_path / "ok.onnx").read_bytes()
    check_onnx(data)
    with pytest.raises(PolicyError, match=r"output 'actions' has shape \['N', 4\]"):
        check_onnx(tiny_onnx(tmp_path / "o.onnx", out_dim=4).read_bytes())


def _submit_one(args) -> str:
    path, directory = args
    return submit(path, directory, name="proc", render=False).entry_id


def test_concurrent_submits_lose_nothing(board, tmp_path):
    paths = [str(make_result(tmp_path / f"c{i}.json", rates=(0.1 * i, 0.2, 0.3))) for i in range(4)]
    ctx = multiprocessing.get_context("fork")
    with ctx.Pool(4) as pool:
        ids = pool.map(_submit_one, [(p, str(board)) for p in paths])
    entries = store.load_board(board, "loo")["entries"]
    assert set(ids) <= {e["entry_id"] for e in entries}
    assert len(entries) == 7 + 4 and len(set(ids)) == 4
    assert not [p for p in board.rglob("*.tmp")]


# --- the protocol: crafted submissions ---------------------------------------------------------


def test_too_few_seeds_or_states_are_provisional_never_ranked(board, tmp_path, capsys):
    one = make_result(tmp_path / "one.json", rates=(1.0,))
    assert main(["submit", str(one), "--leaderboards", str(board), "--no-render"]) == 0
    assert "provisional: 1 seed(s); ranking needs at least 5" in capsys.readouterr().out
    few = make_result(tmp_path / "few.json", rates=(1.0,) * 5, episodes=1)  # 1 of the 100 states
    assert main(["submit", str(few), "--leaderboards", str(board), "--no-render"]) == 0
    assert "a seed evaluated 1 of the 100 states" in capsys.readouterr().out
    good = make_result(tmp_path / "good.json", rates=(0.3,) * 5)
    assert main(["submit", str(good), "--leaderboards", str(board), "--no-render"]) == 0
    capsys.readouterr()
    rows = [e for e in store.load_board(board, "loo")["entries"] if e["task"]["id"] == TASK]
    assert [(e["score"]["mean"], e["rank"]) for e in rows[:3]] == [(0.3, 1), (1.0, None), (1.0, None)]
    assert rows[3]["status"] == "reported" and rows[3]["rank"] is None
    assert main(["leaderboard", TASK, "--leaderboards", str(board)]) == 0
    out = capsys.readouterr().out
    assert out.index("Measured") < out.index("Reported") and "10 steps" in out  # the budget column


def _edited(path: Path, tmp_path: Path, edit) -> Path:
    obj = json.loads(path.read_text())
    edit(obj)
    out = tmp_path / "edited.json"
    out.write_text(json.dumps(obj))
    return out


def test_crafted_submissions_are_refused_with_one_line(board, tmp_path, capsys):
    good = make_result(tmp_path / "good.json", created="2026-01-01T00:00:00Z")
    cases = [
        (lambda o: o["task"].update(zero_shot_robots=["bez1"]), "task/zero_shot_robots"),
        (lambda o: o["task"].update(eval_robots=["wolfgang"]), "is not an evaluation robot"),
        (lambda o: o["task"].update(train_robots=["wolfgang"]), "task/train_robots"),
        (lambda o: o["task"].update(family="specialist"), "task/family"),
        (lambda o: o["seeds"][0].update(seed=10**400), "seeds/0/seed"),
        (lambda o: o["seeds"][0].update(env_steps=-1), "seeds/0/env_steps"),
        (lambda o: o.update(notes=["two\nlines"]), "notes/0"),
        (lambda o: o["banks"].update(wolfgang="0" * 16), "banks/wolfgang: bank hash mismatch"),
        (lambda o: o.update(rank=1), "'rank' was unexpected"),
        (lambda o: o.update(standing={"ranked": True, "reasons": []}), "'standing' was unexpected"),
    ]
    for edit, expect in cases:
        _refused(board, [str(_edited(good, tmp_path, edit))], capsys, expect)
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    _refused(board, [str(deep)], capsys, "nested too deeply")
    for url in ("javascript:alert(1)", "https://x.org/\x1b[31m"):
        _refused(board, [str(good), "--url", url], capsys, "--url must be an http(s) URL")
    # the same seeds again, only `created` changed: a duplicate
    assert main(["submit", str(good), "--leaderboards", str(board), "--no-render"]) == 0
    capsys.readouterr()
    again = _edited(good, tmp_path, lambda o: o.update(created="2026-02-02T00:00:00Z", extra={"x": 1}))
    _refused(board, [str(again)], capsys, "duplicate")


def test_policies_are_probed_on_evaluation_states(board, tmp_path, capsys):
    good = make_result(tmp_path / "good.json", rates=(0.4,))
    lying = tiny_onnx(tmp_path / "lying.onnx", out_dim=4, declared_out=5)  # declares [N,5], returns [N,4]
    _refused(board, [str(good), "--policy", str(lying)], capsys, "to shape (2, 4); expected (2, 5)")
    nan = tiny_onnx(tmp_path / "nan.onnx", nan=True)
    _refused(board, [str(good), "--policy", str(nan)], capsys, "NaN or infinite actions")
    _refused(board, [str(good), "--policies", str(tmp_path / "nope")], capsys, "not a folder")
    five = make_result(tmp_path / "five.json")
    run = _policies(tmp_path / "run", 3)
    _refused(board, [str(five), "--policies", str(run)], capsys, "no ONNX policy for seed 3 (seed3.onnx)")


def test_hand_edited_boards_fail_to_load(board, tmp_path):
    res = make_result(tmp_path / "r.json")
    sub = submit(res, board, name="me", render=False)
    path = store.board_path(board, "loo")
    pristine = path.read_text()

    def edit(change, expect):
        obj = json.loads(pristine)
        entry = next(e for e in obj["entries"] if e["entry_id"] == sub.entry_id)
        change(entry, obj)
        path.write_text(json.dumps(obj))
        with pytest.raises(store.LeaderboardError, match=expect):
            store.load_board(board, "loo")

    edit(lambda e, o: e.update(status="verified"), "'verified' without a verification record")
    edit(lambda e, o: e["score"].update(mean=0.99), "score/mean: stored 0.99 is not the recomputed")
    edit(lambda e, o: e.update(rank=2), "rank: stored 2, but the ranking rules give 1")
    edit(lambda e, o: e.update(standing={"ranked": False, "reasons": ["x"]}), "standing: stored")
    reported = next(e for e in json.loads(pristine)["entries"] if e["status"] == "reported")
    edit(lambda e, o: next(x for x in o["entries"] if x["entry_id"] == reported["entry_id"]).update(rank=1),
         "rank: stored 1, but the ranking rules give null")  # fmt: skip
    edit(lambda e, o: e["seeds"][0]["per_robot"]["wolfgang"].update(successes=99, success_rate=0.99),
         "summary/wolfgang/mean: 0.6 is not the mean")  # fmt: skip
    edit(lambda e, o: o.update(schema_version=1), "getup-bench leaderboard migrate")
    path.write_text("[" * 10_000 + "]" * 10_000)
    with pytest.raises(store.LeaderboardError, match="nested too deeply"):
        store.load_board(board, "loo")


# --- verify -----------------------------------------------------------------------------------


def _fake_evaluator(rate_for):
    def evaluate(policy_fn, spec, robots=None, episodes=None):
        obs = np.random.default_rng(0).normal(size=(8, 27)).astype(np.float32)
        act = policy_fn(obs)
        assert act.shape == (8, 5) and act.dtype == np.float32
        out = {}
        for r in robots or spec.eval_robots:
            k = round(rate_for(r) * 100)
            out[r] = {"success_rate": k / 100, "successes": k, "episodes": 100, "time_to_stand_mean_s": 1.0}
        return out

    return evaluate


def _policies(folder: Path, seeds: int) -> Path:
    folder.mkdir(exist_ok=True)
    for i in range(seeds):
        tiny_onnx(folder / f"seed{i}.onnx")
    return folder


def test_a_replacement_adds_seeds_and_nothing_else(board, tmp_path, capsys):
    first = submit(make_result(tmp_path / "two.json", rates=(0.5, 0.62)), board, name="me",
                   policies_dir=_policies(tmp_path / "run", 2), render=False)  # fmt: skip
    _, old = store.find_entry(board, first.entry_id)
    old_files = [board / p["file"] for p in old["policies"]]
    run = _policies(tmp_path / "run", 3)
    three = make_result(tmp_path / "three.json", rates=(0.5, 0.62, 0.9))
    # a seed retrained to another outcome, a dropped seed, another task or nothing new: refused
    retrained = make_result(tmp_path / "retrained.json", rates=(0.5, 0.7, 0.9))
    _refused(board, [str(retrained), "--replaces", first.entry_id, "--policies", str(run)], capsys, "seed 1 differs")
    dropped = make_result(tmp_path / "dropped.json", rates=(0.5,))
    _refused(board, [str(dropped), "--replaces", first.entry_id[:8]], capsys, "seed 1 of that entry is missing")
    other = make_result(tmp_path / "other.json", rates=(0.5, 0.62, 0.9), task="GetUp-LOO-Bez1-v1")
    _refused(board, [str(other), "--replaces", first.entry_id], capsys, "its task is GetUp-LOO-Wolfgang-v1")
    again = make_result(tmp_path / "again.json", rates=(0.5, 0.62), created="2026-01-02T00:00:00Z")
    _refused(board, [str(again), "--replaces", first.entry_id], capsys, "duplicate")
    reported = next(e for e in store.load_board(board, "loo")["entries"] if e["status"] == "reported")
    _refused(board, [str(three), "--replaces", reported["entry_id"]], capsys, "a reported row")
    _refused(board, [str(three), "--replaces", "ffffff"], capsys, "no entry 'ffffff'")

    assert main(["submit", str(three), "--replaces", first.entry_id[:8], "--policies", str(run), "--name", "me",
                 "--leaderboards", str(board), "--no-render"]) == 0  # fmt: skip
    assert f"replaces {first.entry_id[:8]}" in capsys.readouterr().out
    ids = [e["entry_id"] for e in store.load_board(board, "loo")["entries"]]
    assert first.entry_id not in ids and store.entry_id(json.loads(three.read_text())) in ids
    assert not any(f.exists() for f in old_files)  # the replaced entry's policies left with it


def test_verify_round_trip(board, tmp_path, monkeypatch, capsys):
    res = make_result(tmp_path / "r.json", rates=(0.5, 0.62))
    sub = submit(res, board, name="me", policies_dir=_policies(tmp_path / "run", 2), render=False)
    _, entry = store.find_entry(board, sub.entry_id)
    assert [p["seed"] for p in entry["policies"]] == [0, 1]
    assert all((board / p["file"]).exists() for p in entry["policies"])

    monkeypatch.setattr(wiring, "evaluate_policy", _fake_evaluator(lambda r: 0.05))
    assert main(["verify", sub.entry_id[:10], "--leaderboards", str(board), "--no-render"]) == 1
    assert "NOT verified" in capsys.readouterr().out
    _, entry = store.find_entry(board, sub.entry_id)
    assert entry["status"] == "submitted" and entry["verification"]["passed"] is False

    monkeypatch.setattr(wiring, "evaluate_policy", _fake_evaluator(lambda r: 0.58))  # 0.5, 0.62: in the CIs
    assert main(["verify", sub.entry_id, "--leaderboards", str(board), "--no-render"]) == 0
    out = capsys.readouterr().out
    assert "seed 0" in out and "seed 1" in out
    _, entry = store.find_entry(board, sub.entry_id)
    assert entry["status"] == "verified" and [s["ok"] for s in entry["verification"]["seeds"]] == [True, True]
    assert entry["entry_id"] == store.entry_id(entry)  # verification does not change the content hash


def test_two_counts_agree_when_either_rate_is_inside_the_others_interval():
    """One turned episode at a bound reproduces (99 of 100 against a claimed 100 %, whose 95 %
    Wilson interval the re-measured count's excludes); counts 12 episodes apart do not."""
    from getup_bench.leaderboard.verify import agrees

    ok, measured_ci, claimed_ci = agrees(100, 100, 99, 100)
    assert ok and measured_ci[1] < 1.0 <= claimed_ci[1]
    assert agrees(0, 100, 1, 100)[0] and agrees(47, 100, 48, 100)[0]
    assert not agrees(50, 100, 62, 100)[0] and not agrees(62, 100, 50, 100)[0]
    assert not agrees(100, 100, 94, 100)[0]


def test_verify_passes_one_turned_episode_at_100_percent(board, tmp_path, monkeypatch, capsys):
    res = make_result(tmp_path / "r.json", rates=(1.0,))
    sub = submit(res, board, name="me", policies_dir=_policies(tmp_path / "run", 1), render=False)
    monkeypatch.setattr(wiring, "evaluate_policy", _fake_evaluator(lambda r: 0.99))
    assert main(["verify", sub.entry_id, "--leaderboards", str(board), "--no-render"]) == 0
    out = capsys.readouterr().out
    assert "measured  99.0% (99/100, 95% CI 94.6-99.8), claimed's 95% CI 96.3-100.0  ok" in out
    _, entry = store.find_entry(board, sub.entry_id)
    assert entry["status"] == "verified"


def test_verified_needs_every_seed(board, tmp_path, monkeypatch, capsys):
    res = make_result(tmp_path / "r.json", rates=(0.5, 0.62))
    sub = submit(res, board, name="me", policy_path=tiny_onnx(tmp_path / "seed1.onnx"), render=False)
    monkeypatch.setattr(wiring, "evaluate_policy", _fake_evaluator(lambda r: 0.6))
    assert main(["verify", sub.entry_id, "--leaderboards", str(board), "--no-render"]) == 1
    assert "seed 0 has no stored policy" in capsys.readouterr().out
    _, entry = store.find_entry(board, sub.entry_id)
    assert entry["status"] == "submitted" and entry["verification"]["seeds"][0]["ok"]


def test_verify_refusals(board, tmp_path, capsys):
    reported = store.load_board(board, "loo")["entries"][0]["entry_id"]
    assert main(["verify", reported, "--leaderboards", str(board)]) == 2
    assert "reported (paper) row" in capsys.readouterr().err
    res = make_result(tmp_path / "r.json", rates=(0.3,))
    sub = submit(res, board, name="me", render=False)
    assert main(["verify", sub.entry_id, "--leaderboards", str(board)]) == 2
    assert "without ONNX policies" in capsys.readouterr().err
    res = make_result(tmp_path / "r2.json", rates=(0.4,))
    sub = submit(res, board, name="me", policy_path=tiny_onnx(tmp_path / "p.onnx"), render=False)
    _, entry = store.find_entry(board, sub.entry_id)
    (board / entry["policies"][0]["file"]).write_bytes(
        tiny_onnx(tmp_path / "q.onnx", out_dim=5).read_bytes() + b"x"
    )
    assert main(["verify", sub.entry_id, "--leaderboards", str(board)]) == 2
    assert "sha256 differs" in capsys.readouterr().err


# --- render -----------------------------------------------------------------------------------


def test_render_shows_reported_rows(board, tmp_path, capsys):
    import matplotlib.image as mpimg

    out = tmp_path / "site"
    assert main(["leaderboard", "render", "--leaderboards", str(board), "--out", str(out)]) == 0
    readme = (out / "README.md").read_text()
    assert "| GetUp-LOO-Bez1-v1 | — |" in readme and "20.1" in readme and "12.1–34.1" in readme
    assert "Reported (publications" in readme[readme.index("## Leave-one-out") :]
    # the paper's scaling curves, tested: zero-shot success rises with the training morphologies
    trend = readme[readme.index("Scaling trend (reported entries, task v1)") :]
    assert "| Wolfgang | 1, 2, 3, 4, 5, 6 | 60 | +6.7 | [+3.6, +9.7] |" in trend
    assert "| Sigmaban | 1, 2, 3, 4, 5, 6 | 60 | +8.4 |" in trend
    # beside the specialists: LOO-Wolfgang (the paper's shared policy), and where an entry exists
    # the policy shared by all seven (the repository's boards hold the released one)
    series = lambda d: [t for t, *_ in render.shared_series(render.pick(store.all_entries(d)))]  # noqa: E731
    assert series(board) == ["GetUp-LOO-Wolfgang"]
    assert series(Path(__file__).resolve().parents[1] / "leaderboards") == ["GetUp-All", "GetUp-LOO-Wolfgang"]
    for name in ("loo_heatmap.png", "scaling.png", "specialist_vs_shared.png"):
        img = mpimg.imread(out / "plots" / name)
        assert img.shape[0] > 300 and img.shape[1] > 500
        assert img[..., :3].std() > 0.1  # not blank
    schema = json.loads((out / "schema" / "leaderboard.schema.json").read_text())
    assert schema == store.leaderboard_schema()
    assert "Plots (measured" not in readme and not (out / "plots" / "measured-v2").exists()
    assert "Cross-morphology study" not in readme


def test_render_draws_measured_v2_entries_beside_the_paper(board, tmp_path, capsys):
    """Submitted v2 entries get their own plots and scaling trend (the LOO entry as k = 6)."""
    for task, rates in (("GetUp-LOO-Wolfgang-v2", (0.6, 0.7, 0.8)), ("GetUp-Scale-Wolfgang-k1-v2", (0.1, 0.2))):
        res = make_result(tmp_path / f"{task}.json", rates=rates, task=task)
        assert main(["submit", str(res), "--name", "me", "--leaderboards", str(board), "--no-render"]) == 0
    out = tmp_path / "site"
    assert main(["leaderboard", "render", "--leaderboards", str(board), "--out", str(out)]) == 0
    readme = (out / "README.md").read_text()
    measured, paper = readme.index("## Plots (measured entries, task v2)"), readme.index("## Plots (reported")
    assert measured < paper and "plots/measured-v2/loo_heatmap.png" in readme
    trend = readme[readme.index("Scaling trend (measured entries, task v2)") :]
    assert "| Wolfgang | 1, 6 | 5 | +11.0 |" in trend
    assert "Scaling trend (reported entries, task v1)" in trend  # the paper's follows
    study = readme[readme.index("## Cross-morphology study (measured, task v2)") : paper]
    assert "| 6 | `GetUp-LOO-Wolfgang` | 3 | 60 / 70 / 80 |" in study
    for name in ("loo_heatmap.png", "scaling.png", "specialist_vs_shared.png"):
        assert (out / "plots" / "measured-v2" / name).stat().st_size > 10_000
    page = (out / "index.html").read_text()
    assert page.count("<img") == 6 and "Plots (measured entries, task v2)" in page
    study = page[page.index("<h2>Cross-morphology study (measured, task v2)</h2>") :]
    assert "<td>6</td><td><code>GetUp-LOO-Wolfgang</code></td><td>3</td><td>60 / 70 / 80</td>" in study
    assert "<li>Shared policy ≥ 80 % on every robot: open (no entry).</li>" in study


def test_committed_leaderboards_are_current():
    """leaderboards/ in the repository is valid and its reported rows match a fresh import."""
    repo = Path(__file__).resolve().parents[1] / "leaderboards"
    if not PAPER.exists() or not (repo / "loo.json").exists():
        pytest.skip("no committed leaderboards or paper results")
    boards = store.load_all(repo)
    fresh = {store.entry_id(r) for r in paper_results(json.loads(PAPER.read_text()))}
    reported = [e for b in boards.values() for e in b["entries"] if e["status"] == "reported"]
    have = {e["entry_id"] for e in reported if e["submitter"]["name"] == SUBMITTER["name"]}
    assert have == fresh
    released = [e for e in reported if e["submitter"]["name"] == RELEASED_SUBMITTER["name"]]
    assert [e["task"]["id"] for e in released] == ["GetUp-All-v1"]  # the released policy's reference row
    for name in ("result.schema.json", "leaderboard.schema.json"):
        assert (repo / "schema" / name).exists()


def _released_result(path: Path, sha: str, assets: str = "uhg") -> Path:
    spec = tasks.get_spec("GetUp-All-v1", assets=assets)
    hp = {"policy_file": "crossq_live.onnx", "policy_sha256": sha, "action_scale": 6.2832}
    res = R.new_result(spec, agent="onnx", hyperparameters=hp, backend="mujoco", device="cpu", git_commit=None)
    per = {r: {"successes": 50, "episodes": 100, "time_to_stand_mean_s": 1.0} for r in spec.eval_robots}
    R.add_seed(res, 0, per, env_steps=None, wall_time_s=1.0)
    R.write_result(path, R.finalize(res))
    return path


def test_import_released_policy_row(board, tmp_path, capsys, monkeypatch):
    from getup_bench.leaderboard.paper import RELEASED_SUBMITTER
    from getup_bench.robots.assets import load_manifest

    sha = load_manifest()["files"]["crossq_live.onnx"]["sha256"]
    monkeypatch.setattr(wiring, "bank_hash", lambda spec, robot: "ab" * 8)  # the official models are not installed
    before = snapshot(board)
    for bad, expect in ((_released_result(tmp_path / "other.json", "0" * 64), "not an evaluation of the released"),
                        (_released_result(tmp_path / "builtin.json", sha, "builtin"), "official models")):  # fmt: skip
        argv = ["leaderboard", "import-released", "--result", str(bad), "--leaderboards", str(board)]
        assert main(argv) == 2
        assert expect in capsys.readouterr().err
    assert snapshot(board) == before
    good = _released_result(tmp_path / "good.json", sha)
    for _ in range(2):  # importing again replaces the row
        assert main(["leaderboard", "import-released", "--result", str(good), "--leaderboards", str(board)]) == 0
    rows = [e for e in store.load_board(board, "all")["entries"] if e["submitter"]["name"] == RELEASED_SUBMITTER["name"]]
    assert len(rows) == 1 and rows[0]["status"] == "reported" and rows[0]["task"]["id"] == "GetUp-All-v1"
    assert rows[0]["reported"]["source"].startswith("uhg:crossq_live.onnx")


def test_released_policy_file_needs_the_asset_set():
    from getup_bench.agents.base import AgentError
    from getup_bench.agents.baselines import OnnxPolicy

    with pytest.raises(AgentError, match="not a file of the official asset set"):
        OnnxPolicy.load("uhg:nope.onnx")
    with pytest.raises(AgentError, match="getup-bench assets fetch uhg"):
        OnnxPolicy.load("uhg:crossq_live.onnx")  # the tests' cache has no asset set installed


def test_submitter_names_are_one_printable_line(board, tmp_path, capsys):
    res = make_result(tmp_path / "r.json")
    for name in ("lab\nrow", "lab \x1b[31mred", "tab\there"):
        _refused(board, [str(res), "--name", name], capsys, "--name must be one line of printable text")
    obj = store.load_board(board, "loo")
    obj["entries"][0]["submitter"]["name"] = "evil\nname"  # a hand-edited board fails to load
    store.board_path(board, "loo").write_text(json.dumps(obj))
    with pytest.raises(store.LeaderboardError):
        store.load_board(board, "loo")


# --- the static site ----------------------------------------------------------------------------


def _page(board: Path, tmp_path: Path, capsys) -> Path:
    for i, (name, rate) in enumerate((("<script>alert(1)</script>", 0.5), ("b", 0.8), ("c", 0.2))):
        res = make_result(tmp_path / f"r{i}.json", rates=(rate,) * (5 - i))  # ranked and provisional
        assert main(["submit", str(res), "--name", name, "--leaderboards", str(board), "--no-render"]) == 0
    assert main(["leaderboard", "render", "--leaderboards", str(board), "--out", str(tmp_path / "site")]) == 0
    capsys.readouterr()
    return tmp_path / "site" / "index.html"


def test_site_is_self_contained_escaped_and_complete(board, tmp_path, capsys):
    import base64
    import io
    from html.parser import HTMLParser

    import matplotlib.image as mpimg

    class Parse(HTMLParser):
        def __init__(self):
            super().__init__()
            self.tables, self.rows, self.imgs, self.scripts, self.refs = 0, 0, [], 0, []

        def handle_starttag(self, tag, attrs):
            a = dict(attrs)
            self.tables += tag == "table"
            self.rows += tag == "tr"
            self.scripts += tag == "script"
            if tag == "img":
                self.imgs.append(a["src"])
            self.refs += [v for k, v in attrs if k in ("href",) or (k == "src" and not v.startswith("data:"))]

    html = _page(board, tmp_path, capsys).read_text()
    p = Parse()
    p.feed(html)
    assert "<script>alert(1)</script>" not in html and "&lt;script&gt;alert(1)&lt;/script&gt;" in html
    assert p.scripts == 1 and not p.refs  # one inline script, nothing loaded from elsewhere
    boards = store.load_all(board)
    n = sum(len(b["entries"]) for b in boards.values())
    sections = sum(bool(part) for b in boards.values() for part in tables.sections(b["entries"]))
    assert p.tables == sections and p.rows == n + sections  # one header row per table
    assert len(p.imgs) == 3
    for src in p.imgs:
        img = mpimg.imread(io.BytesIO(base64.b64decode(src.split(",", 1)[1])), format="png")
        assert img[..., :3].std() > 0.1  # not blank
    assert 'data-sort="' in html and "per-seed %" in html and "provisional" in html


def _chromium():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("headless-browser test needs playwright (pip install playwright && playwright install chromium)")
    pw = sync_playwright().start()
    try:
        return pw, pw.chromium.launch()
    except Exception as exc:  # browser binary not installed
        pw.stop()
        pytest.skip(f"no headless Chromium ({str(exc).splitlines()[0]}); run `playwright install chromium`")


@pytest.mark.slow
def test_site_renders_and_sorts_in_headless_chromium(board, tmp_path, capsys):
    page_path = _page(board, tmp_path, capsys)
    pw, browser = _chromium()
    try:
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        page.goto(page_path.as_uri())
        shot = page.screenshot(full_page=True)
        import io

        import matplotlib.image as mpimg

        assert mpimg.imread(io.BytesIO(shot), format="png")[..., :3].std() > 0.05  # not blank
        table = page.locator("h2:has-text('Leave-one-out') + h3 + table")  # the measured LOO entries
        header = table.locator("th", has_text="mean %")
        header.click()
        col = [float(x) for x in table.locator("td.num:nth-child(7)").evaluate_all("t => t.map(e => e.dataset.sort)")]
        assert col == sorted(col)
        header.click()
        col = [float(x) for x in table.locator("td.num:nth-child(7)").evaluate_all("t => t.map(e => e.dataset.sort)")]
        assert col == sorted(col, reverse=True)
    finally:
        browser.close()
        pw.stop()


# --- the zoo ------------------------------------------------------------------------------------


def test_zoo_lists_and_evaluates_stored_policies(board, tmp_path, capsys):
    res = make_result(tmp_path / "r.json", rates=(0.5, 0.62))
    sub = submit(res, board, name="me", policies_dir=_policies(tmp_path / "run", 2), render=False)
    assert main(["zoo", "--leaderboards", str(board)]) == 0
    out = capsys.readouterr().out
    assert f"zoo:{sub.entry_id[:8]}" in out and "s0, s1" in out and "s1: 62" in out
    from getup_bench.leaderboard import zoo

    assert zoo.resolve(f"zoo:{sub.entry_id[:8]}", board).seed == 1  # the best stored seed
    argv = ["eval", "--policy", f"zoo:{sub.entry_id[:8]}:s0", "--leaderboards", str(board), "--eval-episodes", "1",
            "--out", str(tmp_path / "ev.json")]  # fmt: skip
    assert main(argv) == 0
    ev = json.loads((tmp_path / "ev.json").read_text())
    assert ev["task"]["id"] == TASK and ev["seeds"][0]["seed"] == 0
    for ref, expect in ((f"zoo:{sub.entry_id[:8]}:s7", "no stored policy for seed 7"), ("zoo:xyz", "zoo:<entry id>"),
                        ("zoo:ffffffff", "no entry")):  # fmt: skip
        assert main(["eval", "--policy", ref, "--leaderboards", str(board)]) == 2
        assert expect in capsys.readouterr().err


def test_render_plots_one_task_version(board, tmp_path, capsys):
    from getup_bench.leaderboard.render import pick

    res = make_result(tmp_path / "v2.json", task="GetUp-Sigmaban-v2")
    submit(res, board, name="me", render=False)
    entries = store.all_entries(board)
    assert set(pick(entries, "any", "v2")) == {"GetUp-Sigmaban"}
    assert "GetUp-Sigmaban" in pick(entries, "reported", "v1") and "GetUp-LOO-Bez1" in pick(entries, "reported", "v1")
    out = tmp_path / "site"
    argv = ["leaderboard", "render", "--leaderboards", str(board), "--out", str(out), "--source", "any", "--task-version", "v2"]
    assert main(argv) == 0
    assert "## Plots (any entries, task v2)" in (out / "README.md").read_text()


def test_scaling_k6_falls_back_to_the_loo_entry_only():
    from getup_bench.leaderboard.render import scale_entry

    loo, k6, k5 = {"id": "loo"}, {"id": "k6"}, {"id": "k5"}
    chosen = {"GetUp-LOO-Wolfgang": loo, "GetUp-Scale-Wolfgang-k5": k5}
    assert scale_entry(chosen, "wolfgang", "k6") is loo  # the same six training robots
    assert scale_entry(chosen, "wolfgang", "k5") is k5 and scale_entry(chosen, "sigmaban", "k6") is None
    assert scale_entry({**chosen, "GetUp-Scale-Wolfgang-k6": k6}, "wolfgang", "k6") is k6
    assert scale_entry({"GetUp-LOO-Wolfgang": loo}, "wolfgang", "k4") is None


# --- the cross-morphology study view ----------------------------------------------------------


def _submit_rates(board: Path, tmp_path: Path, task: str, rates) -> str:
    sub = submit(make_result(tmp_path / f"{task}.json", rates=rates, task=task), board, name="me", render=False)
    return sub.entry_id


def test_study_view_tables_and_goals(board, tmp_path):
    """Measured v2 entries beside the paper's rows: Welch against the specialist and the paper,
    the goals' verdicts, the scaling trend with the LOO entry at k = 6 and the v1 bridge."""
    from scipy import stats

    from getup_bench.leaderboard import study

    _submit_rates(board, tmp_path, "GetUp-Wolfgang-v2", (0.9, 0.95, 1.0))
    _submit_rates(board, tmp_path, "GetUp-LOO-Wolfgang-v2", (0.6, 0.7, 0.8))  # paper 72.5: below
    _submit_rates(board, tmp_path, "GetUp-LOO-Sigmaban-v2", (0.5, 0.6, 0.7))  # paper 41.9: above
    _submit_rates(board, tmp_path, "GetUp-Scale-Wolfgang-k1-v2", (0.1, 0.2))
    _submit_rates(board, tmp_path, "GetUp-LOO-Wolfgang-v1", (0.6, 0.7))
    shared = _submit_rates(board, tmp_path, "GetUp-All-v2", (0.85, 0.9, 0.95))
    text = study.study_markdown(store.all_entries(board), "v2")

    p_spec = stats.ttest_ind([0.6, 0.7, 0.8], [0.9, 0.95, 1.0], equal_var=False).pvalue
    paper_row = next(e for e in store.load_board(board, "loo")["entries"] if e["task"]["id"] == "GetUp-LOO-Sigmaban-v1")
    paper_rates = tables.seed_rates(paper_row, "sigmaban")
    p_paper = stats.ttest_ind([0.5, 0.6, 0.7], paper_rates, equal_var=False).pvalue
    loo = text[text.index("### Leave-one-out") : text.index("### Scaling")]
    assert "| Wolfgang | 3 | 60 / 70 / 80 | **70.0** [" in loo and f"| -25.0 (p = {p_spec:.2g}) |" in loo
    assert f"| {100 * (0.6 - np.mean(paper_rates)):+.1f} (p = {p_paper:.2g}) |" in loo and len(paper_rates) == 10
    assert "| Bez1 | — | — | — |" in loo  # not measured yet: shown, never zero
    assert "| Wolfgang | 3 | 90 / 95 / 100 | **95.0** [" in text  # the specialist
    assert "- Shared policy ≥ 80 % on every robot: met." in text and f"`{shared[:8]}` (provisional" in text
    assert "robots: 1 of 2 measured; open (5 not measured yet)." in text
    scaling = text[text.index("### Scaling") :]
    assert "| 6 | `GetUp-LOO-Wolfgang` | 3 | 60 / 70 / 80 |" in scaling  # the LOO entry stands in at k = 6
    assert "Trend, measured: +11.0 pp per morphology [" in scaling and "(k = 1, 6; 5 seeds)" in scaling
    assert "Trend, paper: +6.7 pp per morphology [+3.6, +9.7]" in scaling
    bridge = text[text.index("### The bridge") :]
    assert "| Wolfgang | 60 / 70 | **65.0**" in bridge and "| 70.0 [" in bridge  # v1 beside v2

    # a shared policy below the goal on some robot, and a failing LOO majority
    _submit_rates(board, tmp_path, "GetUp-All-v1", (0.5,))  # another version: ignored
    low = _submit_rates(board, tmp_path, "GetUp-All-v2", (0.7, 0.75, 0.8, 0.7, 0.75))  # ranked: preferred
    for robot in ("Bez1", "OP3Rot", "Bez2"):
        _submit_rates(board, tmp_path, f"GetUp-LOO-{robot}-v2", (0.01, 0.02, 0.03))
    text = study.study_markdown(store.all_entries(board), "v2")
    assert f"`{low[:8]}` (#1" in text
    assert "every robot: not met (below on Bez1, OP3Rot, Bez2, Bez3, Sigmaban, Wolfgang, Nugus)." in text
    assert "robots: 1 of 5 measured; not met." in text


def test_study_scaling_takes_k1_from_the_specialist_until_it_has_its_own_entry(board, tmp_path):
    """k = 1 trains one robot, as its specialist does: without a scaling entry, the specialist's
    cross-evaluated seeds on the target stand in, in the table, the trend, the goal and the plot;
    the goal stays open until every k is measured."""
    from getup_bench.eval.stats import summarize, trend
    from getup_bench.leaderboard import cross_eval, study

    _submit_rates(board, tmp_path, "GetUp-LOO-Wolfgang-v2", (0.6, 0.7, 0.8))
    rates = {"bez1": [0.2, 0.4], "op3_rot": [1.0, 0.99], "wolfgang": [0.3, 0.5], "nugus": [0.0, 0.2]}
    rows = {"op3_rot": cross_eval.Row("op3_rot", "0123456789abcdef", rates)}
    view = study.StudyView.from_entries(store.all_entries(board), "v2")
    view.cross = rows
    points = render.scale_points(view.measured, "wolfgang", rows)
    assert sorted(points) == [1, 6] and points[1].source == "GetUp-OP3Rot" and points[1].entry is None
    mean, lo, hi = points[1].stat("wolfgang")
    assert (mean, [lo, hi]) == (40.0, [100 * x for x in summarize([0.3, 0.5]).ci95])
    expected = trend({1: [30.0, 50.0], 6: [60.0, 70.0, 80.0]})
    table = study.scaling_table(view)
    assert table.rows[0][:5] == ["1", "`GetUp-OP3Rot` specialists", "2", "30 / 50", f"**40.0** [{lo:.1f}, {hi:.1f}]"]
    assert table.rows[1][1:5] == ["—"] * 4 and table.rows[5][1] == "`GetUp-LOO-Wolfgang`"
    # each seed's mean over its training robots and over the other zero-shot robots, seed by seed
    assert table.rows[0][5:7] == ["100 / 99", "10 / 30"] and table.rows[5][5:7] == ["60 / 70 / 80", "—"]
    assert "specialist's entry `01234567` on Wolfgang stand in" in table.after[0]
    assert f"Trend, measured: {render.trend_text(expected)} (k = 1, 6; 5 seeds)." in table.after
    goal = study.goals(view).before[0].splitlines()[-1]
    assert goal == f"- A positive scaling trend on Wolfgang, tested: open (k = 1, 6 measured, 4 k to go; so far {render.trend_text(expected)})."
    assert render.plot_scaling(view.measured, "t", rows)[:4] == b"\x89PNG"
    # the Sigmaban curve's k = 1 is Bez3's specialist, which this cross-evaluation lacks; and
    # without the cross-evaluation there is no stand-in
    assert render.scale_points(view.measured, "sigmaban", rows) == {}
    assert sorted(render.scale_points(view.measured, "wolfgang")) == [6]

    # its own entry replaces the stand-in
    _submit_rates(board, tmp_path, "GetUp-Scale-Wolfgang-k1-v2", (0.1, 0.2))
    view = study.StudyView.from_entries(store.all_entries(board), "v2")
    view.cross = rows
    own = render.scale_points(view.measured, "wolfgang", rows)[1]
    assert own.source == "GetUp-Scale-Wolfgang-k1" and own.rates == (0.1, 0.2) and own.entry is not None
    table = study.scaling_table(view)
    assert not any("stand in" in line for line in table.after) and table.rows[0][5:7] == ["10 / 20", "10 / 20"]

    # every k measured: the goal's verdict follows the slope's CI
    for k, rates in ((2, (0.7, 0.75)), (3, (0.75, 0.8)), (4, (0.8, 0.85)), (5, (0.85, 0.9))):
        _submit_rates(board, tmp_path, f"GetUp-Scale-Wolfgang-k{k}-v2", rates)
    view = study.StudyView.from_entries(store.all_entries(board), "v2")
    goal = study.goals(view).before[0].splitlines()[-1]
    assert goal == "- A positive scaling trend on Wolfgang, tested: met: the CI excludes zero."


def test_study_scaling_seed_means_follow_each_seeds_own_robots():
    """A provisional entry may hold a seed that evaluated only some robots: its means cover the
    robots it has, a seed without the target is left out as it is from the zero-shot column."""
    from getup_bench.leaderboard import study

    def seed(**rates):
        return {"per_robot": {r: {"success_rate": v} for r, v in rates.items()}}

    task = {"train_robots": ["bez2", "sigmaban"], "zero_shot_robots": ["bez1", "nugus", "wolfgang"]}
    entry = {"task": task, "seeds": [seed(bez2=1.0, sigmaban=0.9, bez1=0.2, nugus=0.4, wolfgang=0.5),
                                     seed(bez1=0.3), seed(bez2=0.8, wolfgang=0.1)]}  # fmt: skip
    point = render.ScalePoint(2, "GetUp-Scale-Wolfgang-k2", (0.5, 0.1), entry, ("bez2", "sigmaban"))
    seeds, train, others = study._scale_point_robots(study.StudyView("v2", {}, {}, {}, None), point)
    assert (train, others) == (["bez2", "sigmaban"], ["bez1", "nugus"])
    assert study._seed_means(seeds, train) == "95 / 80" and study._seed_means(seeds, others) == "30 / —"
    assert study._seed_means(seeds, ["bez3"]) == "—"


def test_study_block_is_written_in_place_and_refused_without_markers(board, tmp_path, capsys):
    from getup_bench.leaderboard import cross_eval, study

    doc = tmp_path / "doc.md"
    doc.write_text(f"# Study\n\nbefore\n\n{study.BEGIN}\nstale\n{study.END}\n\nafter\n")
    argv = ["leaderboard", "study", "--leaderboards", str(board), "--write", str(doc)]
    assert main(argv) == 0 and "wrote the study tables (task v2)" in capsys.readouterr().out
    text = doc.read_text()
    assert text.startswith("# Study\n\nbefore\n\n") and text.endswith(f"{study.END}\n\nafter\n")
    fresh = study.study_markdown(store.all_entries(board), cross=cross_eval.empty("v2"))
    assert "stale" not in text and study.block_of(text) == fresh
    assert main(argv) == 0 and "up to date" in capsys.readouterr().out and doc.read_text() == text
    bare = tmp_path / "bare.md"
    bare.write_text("no block\n")
    assert main([*argv[:-1], str(bare)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "needs one study block" in err and bare.read_text() == "no block\n"


# --- the specialists' cross-evaluation ---------------------------------------------------------


def _counting_evaluator(calls: list, fail_at: int | None = None):
    """Rates that differ by call (one call per seed policy): 0.30 + 0.05 x the call's number on
    Wolfgang, 0.20 elsewhere; ``fail_at``: the call that stops the run."""

    def evaluate(policy_fn, spec, robots=None, episodes=None):
        assert spec.id == "GetUp-All-v2" and episodes is None
        assert policy_fn(np.zeros((4, 27), np.float32)).shape == (4, 5)
        calls.append(spec.id)
        if len(calls) == fail_at:
            raise KeyboardInterrupt
        out = {}
        for r in robots:
            k = round(100 * (0.3 + 0.05 * len(calls) if r == "wolfgang" else 0.2))
            out[r] = {"success_rate": k / 100, "successes": k, "episodes": 100, "bank_hash": "h"}
        return out

    return evaluate


def test_cross_eval_measures_missing_seeds_once_and_feeds_the_study(board, tmp_path, monkeypatch, capsys):
    """Every stored seed of each v2 specialist on all seven robots, written after each seed (a
    stopped run keeps what it measured), measured once, stale rows measured again; the study shows
    the matrix beside the paper's and the best other specialist against each LOO entry."""
    from scipy import stats

    from getup_bench.leaderboard import cross_eval, study

    wolf = submit(make_result(tmp_path / "w.json", rates=(0.9, 0.95, 1.0), task="GetUp-Wolfgang-v2"), board,
                  name="me", policies_dir=_policies(tmp_path / "w", 3), render=False)  # fmt: skip
    sig = submit(make_result(tmp_path / "s.json", rates=(0.8, 0.9), task="GetUp-Sigmaban-v2"), board,
                 name="me", policies_dir=_policies(tmp_path / "s", 2), render=False)  # fmt: skip
    _submit_rates(board, tmp_path, "GetUp-LOO-Wolfgang-v2", (0.6, 0.7, 0.8))
    argv = ["leaderboard", "cross-eval", "--leaderboards", str(board)]
    calls: list = []
    monkeypatch.setattr(wiring, "evaluate_policy", _counting_evaluator(calls, fail_at=2))
    with pytest.raises(KeyboardInterrupt):
        main(argv)
    kept = cross_eval.load(board, "v2")["rows"]
    assert list(kept) == ["sigmaban"] and [s["seed"] for s in kept["sigmaban"]["seeds"]] == [0]  # first seed kept

    monkeypatch.setattr(wiring, "evaluate_policy", _counting_evaluator(calls))
    assert main(argv) == 0 and len(calls) == 6  # the missing sigmaban seed and wolfgang's three
    assert main(argv) == 0 and len(calls) == 6  # nothing missing: nothing evaluated
    data = cross_eval.load(board, "v2")
    assert {r: [s["seed"] for s in row["seeds"]] for r, row in data["rows"].items()} == {
        "sigmaban": [0, 1], "wolfgang": [0, 1, 2]}  # fmt: skip
    assert data["rows"]["wolfgang"]["entry_id"] == wolf.entry_id and "mujoco" in data["versions"]

    text = study.study_markdown(store.all_entries(board), "v2", cross=data)
    cross = text[text.index("### Specialists on the other robots") : text.index("### Shared policy")]
    assert "| Sigmaban | 2 | 20 (8) | 20 (47) | 20 (29) | 20 (25) | **20** (95) | 40 (62) | 20 (35) |" in cross
    assert "| Wolfgang | 3 | 20 (14) | 20 (53) | 20 (49) | 20 (47) | 20 (39) | **55** (93) | 20 (62) |" in cross
    loo = text[text.index("### Leave-one-out") : text.index("### Scaling")]
    p = stats.ttest_ind([0.6, 0.7, 0.8], [0.35, 0.45], equal_var=False).pvalue
    assert f"| 40.0 (Sigmaban) | +30.0 (p = {p:.2g}) |" in loo  # the stopped run's Sigmaban seed counts
    assert "| Bez1 | — | — | — | — | — | 20.0 (Wolfgang) | — |" in loo  # the best of the specialists there
    # paper LOO means: Bez1 20.1, OP3Rot 35.3, Bez2 34.1, Bez3 17.3, Sigmaban 41.9, Wolfgang 72.5, Nugus 33.7
    assert "0 of 1 measured; open (6 not measured yet) (the best other specialist alone: 1 of 7, Bez3)." in text

    # a replaced specialist: its row is stale until measured again
    more = make_result(tmp_path / "s3.json", rates=(0.8, 0.9, 0.7), task="GetUp-Sigmaban-v2")
    assert main(["submit", str(more), "--replaces", sig.entry_id, "--policies", str(_policies(tmp_path / "s", 3)),
                 "--name", "me", "--leaderboards", str(board), "--no-render"]) == 0  # fmt: skip
    text = study.study_markdown(store.all_entries(board), "v2", cross=cross_eval.load(board, "v2"))
    assert "Not measured yet for Sigmaban (its entry is new)" in text and "| Sigmaban | 2 |" not in text
    capsys.readouterr()
    assert main(argv) == 0 and len(calls) == 7  # the new seed only: seeds 0 and 1 are the same files
    assert "2 of its seed policies are the same and are kept" in capsys.readouterr().out
    assert [s["seed"] for s in cross_eval.load(board, "v2")["rows"]["sigmaban"]["seeds"]] == [0, 1, 2]
    # a row of a robot without a specialist entry (say, one withdrawn) is dropped, with nothing to measure
    data = cross_eval.load(board, "v2")
    data["rows"]["bez1"] = {**data["rows"]["sigmaban"], "task": "GetUp-Bez1-v2", "entry_id": "0" * 16}
    cross_eval.path_for(board, "v2").write_text(json.dumps(data))
    assert main(argv) == 0 and len(calls) == 7 and "bez1: dropping the row" in capsys.readouterr().out
    assert set(cross_eval.load(board, "v2")["rows"]) == {"sigmaban", "wolfgang"}

    site = tmp_path / "site"
    assert main(["leaderboard", "render", "--leaderboards", str(board), "--out", str(site)]) == 0
    assert (site / "plots" / "measured-v2" / cross_eval.PLOT).stat().st_size > 10_000
    readme = (site / "README.md").read_text()
    assert f"(plots/measured-v2/{cross_eval.PLOT})" in readme and "| Sigmaban | 3 | 20 (8) |" in readme
    page = (site / "index.html").read_text()
    assert 'alt="measured_cross_eval plot"' in page and "<td><b>20</b> (95)</td>" in page


def test_cross_eval_file_problems_are_one_line(board, capsys):
    from getup_bench.leaderboard import cross_eval

    path = cross_eval.path_for(board, "v2")
    seed = {"seed": 1, "sha256": "0" * 64, "per_robot": {"bez1": {"successes": 5, "episodes": 3}}}
    row = {"task": "GetUp-Bez1-v2", "entry_id": "0" * 16, "seeds": [seed]}
    for text, problem in (("{not json", "unreadable"), (json.dumps({"format": "other"}), "format"),
                          (json.dumps({**cross_eval.empty("v2"), "rows": {"bez1": row}}), "5 successes of 3"),
                          (json.dumps({**cross_eval.empty("v2"), "rows": {"robbie": row}}), "rows: 'robbie'"),
                          (json.dumps({**cross_eval.empty("v1"), "rows": {}}), "expected 'v2'")):  # fmt: skip
        path.write_text(text)
        assert main(["leaderboard", "study", "--leaderboards", str(board)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "run `getup-bench leaderboard cross-eval`" in err and str(path) in err
        assert problem in err, err


def test_cross_eval_runs_the_real_evaluator(board, tmp_path):
    """One tiny policy on one state of every robot's evaluation bank: counts and bank hashes."""
    from getup_bench.leaderboard import cross_eval

    submit(make_result(tmp_path / "w.json", rates=(0.9,), task="GetUp-Wolfgang-v2"), board, name="me",
           policies_dir=_policies(tmp_path / "w", 1), render=False)  # fmt: skip
    data = cross_eval.measure(board, "v2", episodes=1, report=lambda line: None)
    cells = data["rows"]["wolfgang"]["seeds"][0]["per_robot"]
    spec = tasks.get_spec("GetUp-All-v2")
    assert list(cells) == list(spec.eval_robots) and all(c["episodes"] == 1 for c in cells.values())
    assert all(c["bank_hash"] == wiring.bank_hash(spec, r) for r, c in cells.items())
