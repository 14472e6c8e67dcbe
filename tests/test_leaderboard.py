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
from getup_bench.leaderboard import store
from getup_bench.leaderboard.onnx_policy import PolicyError, check_onnx
from getup_bench.leaderboard.paper import RELEASED_SUBMITTER, SUBMITTER, import_paper, paper_results
from getup_bench.leaderboard.submit import SubmissionError, submit
from getup_bench.results import wiring

PAPER = Path(__file__).resolve().parents[2] / "shared" / "reference" / "paper-results.json"
TASK = "GetUp-LOO-Wolfgang-v0"


def fake_bank_hash(spec, robot: str) -> str:
    return f"{abs(hash((spec.hash, robot))) % 16**16:016x}"


@pytest.fixture(autouse=True)
def _banks(monkeypatch):
    monkeypatch.setattr(wiring, "bank_hash", fake_bank_hash)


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


def make_result(path: Path, rates=(0.5, 0.6, 0.7), task: str = TASK, created: str | None = None) -> Path:
    spec = tasks.get_spec(task)
    res = R.new_result(spec, agent="crossq", preset="test", hyperparameters={"lr": 1e-3}, backend="mujoco",
                       device="cpu", git_commit=None, created=created)  # fmt: skip
    for i, rate in enumerate(rates):
        k = round(rate * 100)
        per = {r: {"successes": k, "episodes": 100, "time_to_stand_mean_s": 1.0} for r in spec.eval_robots}
        R.add_seed(res, i, per, env_steps=10, wall_time_s=1.0, policy_path=f"seed{i}.onnx")
    R.write_result(path, R.finalize(res))
    return path


def tiny_onnx(path: Path, in_dim: int = 27, out_dim: int = 5) -> Path:
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    w = numpy_helper.from_array(
        np.random.default_rng(0).normal(0, 0.1, (in_dim, out_dim)).astype(np.float32), "W"
    )
    graph = helper.make_graph(
        [helper.make_node("MatMul", ["obs", "W"], ["h"]), helper.make_node("Tanh", ["h"], ["actions"])],
        "policy",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["N", in_dim])],
        [helper.make_tensor_value_info("actions", TensorProto.FLOAT, ["N", out_dim])],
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
    e = next(e for e in loo["entries"] if e["task"]["id"] == "GetUp-LOO-Bez1-v0")
    assert e["task"]["spec_hash"] is None and all(v is None for v in e["banks"].values())
    assert "upstream" in e["reported"]["note"]
    cell = paper["loo"]["bez1"]["bez1"]
    assert e["score"]["mean"] == pytest.approx(cell["mean"] / 100)
    assert e["score"]["ci95"] == pytest.approx([v / 100 for v in cell["ci95_bca"]], abs=1e-5)
    scale = store.load_board(board, "scale")
    assert len(scale["entries"]) == 14
    k4 = next(e for e in scale["entries"] if e["task"]["id"] == "GetUp-Scale-Wolfgang-k4-v0")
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
        row = rows[f"GetUp-LOO-{tok}-v0"]
        assert row["p_vs_specialist"] == pytest.approx(paper["loo"][robot][robot]["welch_p_vs_specialist"])
    assert main(["leaderboard", "GetUp-LOO-Bez1-v0", "--leaderboards", str(board)]) == 0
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
    ranks = [e["rank"] for e in loo["entries"] if e["task"]["id"] == TASK]
    assert sorted(ranks) == [1, 2]
    # compare the submission with the reported LOO-Wolfgang row (entry id) and a file
    reported = next(e for e in loo["entries"] if e["task"]["id"] == TASK and e["status"] == "reported")
    assert main(["compare", str(res), reported["entry_id"], "--leaderboards", str(board)]) == 0
    out = capsys.readouterr().out
    assert "wolfgang (zero-shot A) (zero-shot B)" in out and "reported (paper) row" in out
    assert main(["compare", str(res), str(res), "--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert len(data["robots"]) == 7 and data["robots"][0]["diff"] == 0.0


def test_compare_without_common_robots_fails(tmp_path, capsys):
    a = make_result(tmp_path / "a.json", task="GetUp-Bez1-v0")
    b = make_result(tmp_path / "b.json", task="GetUp-Nugus-v0")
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
    obj["task"]["id"] = "GetUp-LOO-Robby-v0"
    bad.write_text(json.dumps(obj))
    _refused(board, [str(bad)], capsys, "unknown task id")

    bad.write_text(text + " " * (R.MAX_RESULT_BYTES + 1 - len(text)))
    _refused(board, [str(bad)], capsys, f"the limit is {R.MAX_RESULT_BYTES} bytes")

    _refused(board, [str(tmp_path / "missing.json")], capsys, "not found")

    wrong = tiny_onnx(tmp_path / "seed0.onnx", in_dim=26)
    _refused(board, [str(good), "--policy", str(wrong)], capsys, "expected [N, 27]")

    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"\x80\x04not a model")
    _refused(board, [str(good), "--policy", str(junk)], capsys, "not an ONNX model")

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
    wiring.bank_hash = fake_bank_hash  # the parent's monkeypatch, explicitly (spawn-safe)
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


def test_verify_round_trip(board, tmp_path, monkeypatch, capsys):
    res = make_result(tmp_path / "r.json", rates=(0.5, 0.62))
    policy = tiny_onnx(tmp_path / "seed1.onnx")
    sub = submit(res, board, name="me", policy_path=policy, render=False)
    _, entry = store.find_entry(board, sub.entry_id)
    assert entry["policy"]["seed"] == 1 and (board / entry["policy"]["file"]).exists()

    monkeypatch.setattr(wiring, "evaluate_policy", _fake_evaluator(lambda r: 0.05))
    assert main(["verify", sub.entry_id[:10], "--leaderboards", str(board), "--no-render"]) == 1
    assert "NOT verified" in capsys.readouterr().out
    _, entry = store.find_entry(board, sub.entry_id)
    assert entry["status"] == "submitted" and entry["verification"]["passed"] is False

    monkeypatch.setattr(wiring, "evaluate_policy", _fake_evaluator(lambda r: 0.58))  # claimed 0.62: in CI
    assert main(["verify", sub.entry_id, "--leaderboards", str(board), "--no-render"]) == 0
    _, entry = store.find_entry(board, sub.entry_id)
    assert entry["status"] == "verified" and entry["verification"]["per_robot"]["wolfgang"]["ok"]
    assert entry["entry_id"] == store.entry_id(entry)  # verification does not change the content hash


def test_verify_refusals(board, tmp_path, capsys):
    reported = store.load_board(board, "loo")["entries"][0]["entry_id"]
    assert main(["verify", reported, "--leaderboards", str(board)]) == 2
    assert "reported (paper) row" in capsys.readouterr().err
    res = make_result(tmp_path / "r.json", rates=(0.3,))
    sub = submit(res, board, name="me", render=False)
    assert main(["verify", sub.entry_id, "--leaderboards", str(board)]) == 2
    assert "without an ONNX policy" in capsys.readouterr().err
    res = make_result(tmp_path / "r2.json", rates=(0.4,))
    sub = submit(res, board, name="me", policy_path=tiny_onnx(tmp_path / "p.onnx"), render=False)
    _, entry = store.find_entry(board, sub.entry_id)
    (board / entry["policy"]["file"]).write_bytes(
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
    assert "| GetUp-LOO-Bez1-v0 | 1 |" in readme and "20.1" in readme and "12.1–34.1" in readme
    for name in ("loo_heatmap.png", "scaling.png", "specialist_vs_shared.png"):
        img = mpimg.imread(out / "plots" / name)
        assert img.shape[0] > 300 and img.shape[1] > 500
        assert img[..., :3].std() > 0.1  # not blank
    schema = json.loads((out / "schema" / "leaderboard.schema.json").read_text())
    assert schema == store.leaderboard_schema()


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


def test_import_released_policy_row(board, tmp_path, capsys):
    from getup_bench.leaderboard.paper import RELEASED_SUBMITTER
    from getup_bench.robots.assets import load_manifest

    sha = load_manifest()["files"]["crossq_live.onnx"]["sha256"]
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
